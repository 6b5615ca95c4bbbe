# The rules of a run where the paper is silent or differs from its authors' code
# (docs/method.md), published (latched) with vsr_msgs/Run on /vsr/run_rules. They came
# after RunExtras and are a message of their own so that older bags still read: a bag
# without one holds a run of the paper profile that ended an episode at the first
# unstable step and broke Similar-* ties by index (the rules before 2026-12-20).

# The run: the id its manager drew when it started (vsr_msgs/Run), kept when it resumes.
string run
# paper or authors: the method profile (generation 0, mutation, random bodies,
# tournaments, the voxel-area input; docs/method.md says each row).
string profile
# go-on: an episode makes all 500 steps whatever the simulator reports (the authors');
# stop: it ends at the first step that reports instability.
string on_instability
# fitness: Similar-* breaks ties in dissimilarity by fitness, best first (the authors');
# index: by the lower index.
string similar_ties
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
