# A cave bounded by four B-spline walls joined end to end, with a B-spline rock in the middle:
# no straight wall anywhere.
# Not a built-in world. `bsplam run benchmarks/worlds/cave.yaml`
name: cave
description: "A cave of spline walls"
start: [2.0, 4.0, 0.0]
walls:
  - spline: {control_points: [[0, 0], [3, -1], [6, 0.5], [9, -0.5], [12, 0]], degree: 3}
  - spline: {control_points: [[12, 0], [13, 2], [11.5, 4], [13, 6], [12, 8]], degree: 3}
  - spline: {control_points: [[12, 8], [9, 9], [6, 7.5], [3, 9], [0, 8]], degree: 3}
  - spline: {control_points: [[0, 8], [-1, 6], [0.5, 4], [-1, 2], [0, 0]], degree: 3}
  - spline: {control_points: [[5, 3], [7, 2.5], [8, 4.5], [6, 5.5], [4.5, 4.5], [5, 3]], degree: 3}
