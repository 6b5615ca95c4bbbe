"""rosbag2 bags (ROS 2 Jazzy: metadata version 9, mcap storage): write, check, read, recover.

metadata: what a bag records about its topics and files; writer: BagWriter; reader: check(),
messages(); recovery: recover().
"""

from vsr_msgs_py.bag.metadata import EmptyFile, IncompleteBag, message_definition, qos_dict, type_hash
from vsr_msgs_py.bag.reader import BagInfo, check, messages
from vsr_msgs_py.bag.recovery import recover
from vsr_msgs_py.bag.writer import BagWriter

__all__ = ["BagInfo", "BagWriter", "EmptyFile", "IncompleteBag", "check", "message_definition", "messages", "qos_dict",
           "recover", "type_hash"]
