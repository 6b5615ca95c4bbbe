"""Names and QoS of the system's topics and services, shared by every node.

Everything a run decides travels on reliable, transient-local topics, so the recorder
and nodes that join late still get the recent messages: the run, the last two
generations and their figures, the last status, and up to 1000 results (more than a
generation of the paper's runs).
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

RUN = "/vsr/run"                        # vsr_msgs/Run, once when a run starts
RUN_EXTRAS = "/vsr/run_extras"          # vsr_msgs/RunExtras, with it
RUN_RULES = "/vsr/run_rules"            # vsr_msgs/RunRules, with it
GENERATION = "/vsr/generation"          # vsr_msgs/Generation, one per generation
GENERATION_STATS = "/vsr/generation_stats"  # vsr_msgs/GenerationStats, one per finished generation
RESULTS = "/vsr/results"                # vsr_msgs/LearningResult, every accepted result
UNSTABLE = "/vsr/unstable"              # vsr_msgs/UnstableEpisodes, with every result
STATUS = "/vsr/status"                  # vsr_msgs/RunStatus
CAMPAIGN = "/vsr/campaign"              # vsr_msgs/CampaignStatus, the progress of vsr-campaign
GET_TEACHERS = "/vsr/archive/get_teachers"
ARCHIVE_STATUS = "/vsr/archive/status"
LEARNERS = "/vsr/heartbeats/learners"   # vsr_msgs/Heartbeat of every learner
WORKERS = "/vsr/heartbeats/workers"     # vsr_msgs/Heartbeat of every simulation worker
CONSUMERS = "/vsr/heartbeats/consumers"  # vsr_msgs/Heartbeat of every node that sends episodes: its demand
ASSIGNERS = "/vsr/heartbeats/assigners"  # vsr_msgs/Heartbeat of every assigner (the longest running assigns)
HEARTBEAT_PERIOD = 1.0                  # seconds between heartbeats
HEARTBEAT_TIMEOUT = 10.0                # silence after which a node that beats is taken for gone


def latched(depth: int) -> QoSProfile:
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def heard(qos: QoSProfile) -> QoSProfile:
    """A reader's profile for a topic of many publishers (every run's manager): a keyless
    topic keeps one history for all of them, so a depth of 1 or 2 lets one manager's
    message overwrite another's before the reader takes it (two Runs at once lost one)."""
    return QoSProfile(depth=max(qos.depth, 1000), history=qos.history, reliability=qos.reliability,
                      durability=qos.durability)


RUN_QOS = latched(1)
GENERATION_QOS = latched(2)
GENERATION_STATS_QOS = latched(2)
RESULTS_QOS = latched(1000)
STATUS_QOS = latched(1)
CAMPAIGN_QOS = latched(1)
# Best effort: a lost heartbeat is replaced by the next. A topic without keys keeps one
# history for all its publishers, so its depth must hold a busy reader's backlog of every
# node's beats: with sensor data's 5, 32 workers' beats overwrote each other and live
# workers were taken for gone (bench/scale.py).
HEARTBEAT_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE)
# Services and the services inside actions: DDS keeps only 10 requests by default, and a
# manager that offers 40 jobs at once, or 20 learners asking one worker, would lose some.
SERVICE_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
ASSIGNMENT_QOS = latched(1)


def assignment_topic(consumer: str) -> str:
    """Where the assigner tells a consumer (a node's fully qualified name) its workers
    (vsr_msgs/WorkerAssignment): the node's ~/workers."""
    return consumer + "/workers"


# The topics a run's bag holds, with their types and QoS: nothing else is recorded.
RECORDED = {RUN: ("vsr_msgs/msg/Run", RUN_QOS), RUN_EXTRAS: ("vsr_msgs/msg/RunExtras", RUN_QOS),
            RUN_RULES: ("vsr_msgs/msg/RunRules", RUN_QOS),
            GENERATION: ("vsr_msgs/msg/Generation", GENERATION_QOS),
            GENERATION_STATS: ("vsr_msgs/msg/GenerationStats", GENERATION_STATS_QOS),
            RESULTS: ("vsr_msgs/msg/LearningResult", RESULTS_QOS),
            UNSTABLE: ("vsr_msgs/msg/UnstableEpisodes", RESULTS_QOS), STATUS: ("vsr_msgs/msg/RunStatus", STATUS_QOS),
            LEARNERS: ("vsr_msgs/msg/Heartbeat", HEARTBEAT_QOS), WORKERS: ("vsr_msgs/msg/Heartbeat", HEARTBEAT_QOS)}
ACTION_QOS = {"goal_service_qos_profile": SERVICE_QOS, "result_service_qos_profile": SERVICE_QOS,
              "cancel_service_qos_profile": SERVICE_QOS}
