# The bodies of one generation, published by the manager when the generation starts.

uint32 generation
# Robot i's body is bodies[i].
vsr_msgs/Body[] bodies
# parents[i]: index of robot i's parent in the previous generation; -1 in generation 0.
int32[] parents
