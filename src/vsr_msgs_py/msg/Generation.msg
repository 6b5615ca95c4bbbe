# The bodies of one generation, published by the manager when the generation starts.

# The run: the id its manager drew when it started (vsr_msgs/Run), kept when it resumes.
string run
# Generation number, from 0.
uint32 generation
# Robot i's body is bodies[i].
vsr_msgs/Body[] bodies
# parents[i]: index of robot i's parent in the previous generation; -1 in generation 0.
int32[] parents
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
