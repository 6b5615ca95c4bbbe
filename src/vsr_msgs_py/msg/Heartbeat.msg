# Sent about every second by every learner, simulation worker, consumer of episodes
# (learners and verifying managers) and assigner: it is alive and serving. One not heard
# from for a few seconds is taken for gone (a killed process never says goodbye), and the
# work it held is handed out again.

# The fully qualified name of what it serves: a learner's ~/learn action, a worker's
# ~/evaluate_episode service, or the node itself (a consumer, an assigner).
string server
# Learning jobs (learner), episodes (worker), episodes held or waiting (consumer), or whole
# seconds since it started (assigner).
uint32 load
# A random number the node drew when it started, and the count of its heartbeats: a
# heartbeat heard before (a replay) does not keep a dead node alive.
uint64 boot
uint64 sequence
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
