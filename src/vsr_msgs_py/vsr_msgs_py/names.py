"""ROS names of the system's nodes and servers. Node names stay distinct on any number of
hosts: servers of one service name would all receive every request, so each learner and
worker needs its own name. A server name from the wire is checked before a client is made."""
import uuid

from rclpy.exceptions import InvalidServiceNameException, InvalidTopicNameException
from rclpy.validate_full_topic_name import validate_full_topic_name

MAX_NAME = 200               # characters of a server name: actions add up to 33 to it, DDS allows 255


def unique_name(kind: str) -> str:
    return f"{kind}_{uuid.uuid4().hex[:8]}"


def server_name(name: str) -> str:
    """A fully qualified ROS name that a client can be made for (a heartbeat's server)."""
    if len(name) > MAX_NAME:
        raise ValueError(f"server name of {len(name)} characters (at most {MAX_NAME})")
    try:
        validate_full_topic_name(name, is_service=True)
    except (InvalidServiceNameException, InvalidTopicNameException) as error:
        raise ValueError(f"server name {name[:60]!r} is not a fully qualified ROS name") from error
    return name
