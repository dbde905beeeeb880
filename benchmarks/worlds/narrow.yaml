# Four rooms in a row joined by doors of 0.80, 0.90 and 0.75 m (the robot is 0.50 m wide and the
# SRT keeps 0.35 m from any wall: 0.70 m is the narrowest it can pass), with a pillar, an arc and a
# B-spline wall. Not a built-in world. `bsplam run benchmarks/worlds/narrow.yaml`
name: narrow
description: "Four rooms joined by 0.75-0.9 m doors"
start: [2.0, 2.0, 0.0]
walls:
  - polygon: [[0, 0], [16, 0], [16, 8], [0, 8]]
  - segment: [4, 0, 4, 3.6]      # door 0.80 m (y 3.6-4.4)
  - segment: [4, 4.4, 4, 8]
  - segment: [8, 0, 8, 5.55]     # door 0.90 m (y 5.55-6.45)
  - segment: [8, 6.45, 8, 8]
  - segment: [12, 0, 12, 1.6]    # door 0.75 m (y 1.6-2.35)
  - segment: [12, 2.35, 12, 8]
  - circle: {center: [6, 2], radius: 0.3}
  - arc: {center: [10, 6], radius: 1.0, start: 3.14, end: 6.28}
  - spline: {control_points: [[13, 7], [14, 5], [15, 6], [15.5, 3]], degree: 3}
