# A run and its settings, published (latched) by the manager when the run starts, so a
# recorded bag says what it holds and a crashed run can be resumed from it.

# The run's id: a random UUID (hex) drawn at the start, kept when the run resumes.
string run
# The settings of vsr-evolve / vsr-launch (SPEC.md; the defaults are the paper's).
# Task: simple, steps, carry or catch.
string task
# no-bo, individual, parent, best-one, best-many, similar-one, similar-many, random-one
# or random-many.
string strategy
# Population size, generations, evaluated samples per body (n_final), inherited samples (n_0).
uint32 pop
uint32 gens
uint32 evals
uint32 n0
# The run seed: every random stream of the run derives from it.
uint64 seed
# Tournament size of the GA's parent selection.
uint32 tournament
# Standard deviation of the mutation of individual learning's theta.
float64 il_sigma
# True: the 321-parameter brain with package-distance inputs on every task.
bool distance_inputs_always
# True: Catch draws package offsets per episode instead of per generation.
bool catch_per_episode
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
