# One evaluated brain: a point of the BO box and the quality it reached.

# Brain parameters in [0, 1]^d (d = 301 or 321).
float64[] parameters
# Quality q of the episode, in voxel units.
float64 q
