# A task as the simulator needs it (SPEC.md, Tasks): everything that decides an episode
# besides the body and the brain.

# simple, steps, carry or catch.
string name
# True when the brain has the two package-distance inputs (30 inputs, 321 parameters);
# false for 28 inputs, 301 parameters.
bool distance_inputs
# Catch only: the package and pegs are shifted by (catch_offset_x, catch_offset_y)
# voxels; x in -6..4, y in 0..5. Zero for the other tasks.
int32 catch_offset_x
int32 catch_offset_y
# go-on: make all 500 steps whatever the simulator reports; stop: end the episode at
# the first step that reports instability (vsr_msgs/RunRules).
string on_instability
# The voxel-area input: shoelace (the area of the four corners) or edges (the authors':
# |TL-TR| x |TL-BL|).
string voxel_area
