# An L-shaped office of two rooms and a corridor, its walls at 35° to the world axes and the robot
# starting at 2.2 rad, with a pillar: nothing in the pipeline may assume walls along x and y.
# Not a built-in world. `bsplam run benchmarks/worlds/slanted.yaml`
name: slanted
description: "An L-shaped office rotated 35 deg"
start: [5.082, 3.499, 2.2]
walls:
  - polygon: [[5.0, 1.0], [14.83, 7.883], [12.536, 11.16], [6.801, 7.144], [3.36, 12.059], [-0.736, 9.192]]
  - segment: [1.559, 5.915, 3.197, 7.062]
  - segment: [4.016, 7.636, 5.654, 8.783]
  - segment: [9.915, 4.441, 8.997, 5.752]
  - segment: [8.424, 6.571, 7.621, 7.718]
  - segment: [11.963, 5.875, 11.102, 7.104]
  - segment: [10.529, 7.923, 9.668, 9.152]
  - circle: {center: [2.172, 9.397], radius: 0.35}
