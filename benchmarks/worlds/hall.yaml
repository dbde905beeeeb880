# An 18 m × 12 m hall with six pillars, a B-spline wall and a corner closet: open space where the
# laser (4 m) often sees only pillars. Not a built-in world: a check of what the built-in ones do
# not have. `bsplam run benchmarks/worlds/hall.yaml`
name: hall
description: "Open hall: six pillars, a B-spline wall, a corner closet"
start: [2.0, 2.0, 0.5]
walls:
  - polygon: [[0, 0], [18, 0], [18, 12], [0, 12]]
  - circle: {center: [5, 4], radius: 0.3}
  - circle: {center: [9, 4], radius: 0.3}
  - circle: {center: [13, 4], radius: 0.3}
  - circle: {center: [5, 8], radius: 0.3}
  - circle: {center: [9, 8], radius: 0.3}
  - circle: {center: [13, 8], radius: 0.3}
  - spline: {control_points: [[15, 1], [17, 3], [14, 6], [17, 9], [15, 11]], degree: 3}
  - polyline: [[1, 9], [3, 9], [3, 11]]
