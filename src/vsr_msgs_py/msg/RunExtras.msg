# The settings of a run that vsr_msgs/Run does not hold, published (latched) with it on
# /vsr/run_extras. They came after Run and are a message of their own so that bags
# recorded before them still read: a bag without one holds a run of evolved bodies whose
# teachers give from all their samples (the defaults below).

# The run: the id its manager drew when it started (vsr_msgs/Run), kept when it resumes.
string run
# Fixed bodies, in vsr_sim.body's text (5 rows of 5 digits joined by '/'), separated by
# spaces: robot i of every generation has body i, and no GA varies them (vsr-campaign's
# potential and bo-effectiveness stages). Empty: the GA evolves the bodies.
string bodies
# Teachers give L_0 from their first teacher_samples samples only; 0: from all of them.
uint32 teacher_samples
# HMAC-SHA256 with the deployment key (vsr_msgs_py.signing); the last field, always.
uint8[] signature
