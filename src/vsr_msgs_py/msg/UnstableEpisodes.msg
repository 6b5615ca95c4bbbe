# Which episodes of one learned robot the simulator reported unstable at some step,
# published on /vsr/unstable with every accepted result. A message of its own, after
# LearningResult, so that older bags still read: a bag without the topic does not say.

# The run: the id its manager drew when it started (vsr_msgs/Run), kept when it resumes.
string run
# Generation (0-based) and index of the robot in its generation.
uint32 generation
uint32 robot
# Indices of the robot's samples (vsr_msgs/LearningResult's order) whose episode
# reported instability; empty if none did.
uint32[] samples
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
