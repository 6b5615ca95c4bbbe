# A new body to learn a brain for: the unit of work the manager hands to learners.

# The run: the id its manager drew when it started (vsr_msgs/Run), kept when it resumes.
string run
# Generation (0-based) and index of the robot in its generation.
uint32 generation
uint32 robot
vsr_msgs/Body body
vsr_msgs/Task task
# Social-learning strategy: no-bo, individual, parent, best-one, best-many,
# similar-one, similar-many, random-one or random-many.
string strategy
# Index of the parent in the previous generation; -1 in generation 0.
int32 parent
# Individual learning only: the genotype's theta, evaluated first (L_0 = {theta});
# empty otherwise (social learners ask the sample archive for their L_0).
float64[] theta
# The run seed: the job's random streams are keyed by (seed, generation, robot).
uint64 seed
# BO budget: evaluated samples per body (n_final) and inherited samples (n_0).
uint32 n_final
uint32 n_0
# Catch: draw new package offsets for every episode instead of using task's.
bool catch_per_episode
# Social learning: teachers give L_0 from their first teacher_samples samples; 0: all.
uint32 teacher_samples
# Similar-*: break ties in dissimilarity by fitness or index (vsr_msgs/RunRules).
string similar_ties
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
