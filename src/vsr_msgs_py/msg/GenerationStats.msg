# What a finished generation reached, published by the manager (the rows of generations.csv).

# The run: the id its manager drew when it started (vsr_msgs/Run).
string run
# Generation number, from 0.
uint32 generation
# Best and median fitness of its robots, in voxel units.
float64 best_q
float64 median_q
# Mean pairwise dissimilarity of its bodies (SPEC.md, Diversity).
float64 diversity
# Episodes of the run up to and including this generation.
uint64 episodes
# Index of the robot with the best fitness (the first, if tied).
uint32 best_robot
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
