# Progress of a run, published by the manager every second and whenever a learning job finishes.

# The run: the id its manager drew when it started (vsr_msgs/Run), kept when it resumes.
string run
# Generation in progress (0-based) and the run's number of generations.
uint32 generation
uint32 generations
# Learning jobs finished and in all of the run.
uint32 jobs_done
uint32 jobs_total
# Best and median fitness of the last finished generation; NaN before the first.
float64 best_q
float64 median_q
# Best fitness of the run so far (q*); NaN before the first generation finishes.
float64 q_star
# Episodes evaluated so far, those of jobs still learning included (as their learners'
# feedback says: a figure for progress; the bag's results are the run's count).
uint64 episodes
# Seconds since the run started, and the estimate of seconds left (the episodes left at
# this session's rate since its first job went out); NaN before the first episode.
float64 elapsed
float64 eta
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
