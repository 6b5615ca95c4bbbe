# A learned body: every sample its BO evaluated, in evaluation order.

# The run: the id its manager drew when it started (vsr_msgs/Run), kept when it resumes.
string run
uint32 generation
uint32 robot
# Indices (in generation - 1) of the teachers L_0 came from; empty without teachers.
uint32[] teachers
# All n_final evaluated samples; the best one is the learned brain, its q the fitness.
vsr_msgs/Sample[] samples
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
