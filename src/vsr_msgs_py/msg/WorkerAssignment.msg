# The simulation workers a consumer of episodes (a learner, or a manager that verifies
# results) may send episodes to, published by the assigner on the consumer's own
# ~/workers topic whenever they change (latched: the last one is its set). Each worker
# serves one consumer, so its clients, and the replies that cross the network, do not
# grow with the cluster.

# Counts the assigner's messages (to every consumer); with assigner_boot (a random number
# the assigner drew when it started) it orders those a consumer gets.
uint64 assigner_boot
uint64 version
# The workers' ~/evaluate_episode services, and the boot of each as its heartbeats say:
# a worker that starts again under its name comes with a new boot.
string[] workers
uint64[] boots
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
