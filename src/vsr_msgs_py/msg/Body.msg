# A 5 x 5 voxel body, the genotype the GA evolves.
# Row-major, row 0 at the top as in Evolution Gym's robot arrays. Each value is an
# Evolution Gym voxel type: 0 empty, 1 rigid, 2 soft, 3 horizontal actuator,
# 4 vertical actuator. A valid body is one 4-connected polyomino of 5..25 voxels
# with at least one actuator.
uint8[25] voxels
