# A 1.6 m corridor, ~36 m of centre line, with two half-circle bends (inner radius 1.0 m, outer
# 2.6 m): long straight stretches where the odometry alone sets the position along the corridor,
# and no loop to close.
# Not a built-in world. `bsplam run benchmarks/worlds/serpentine.yaml`
name: serpentine
description: "A winding 1.6 m corridor of arcs"
start: [1.0, 0.0, 0.0]
walls:
  - segment: [0, -0.8, 12, -0.8]
  - segment: [0, 0.8, 12, 0.8]
  - segment: [0, -0.8, 0, 0.8]
  - arc: {center: [12, 1.8], radius: 2.6, start: -1.5708, end: 1.5708}
  - arc: {center: [12, 1.8], radius: 1.0, start: -1.5708, end: 1.5708}
  - segment: [2, 2.8, 12, 2.8]
  - segment: [2, 4.4, 12, 4.4]
  - arc: {center: [2, 5.4], radius: 1.0, start: 1.5708, end: 4.7124}
  - arc: {center: [2, 5.4], radius: 2.6, start: 1.5708, end: 4.7124}
  - segment: [2, 6.4, 14, 6.4]
  - segment: [2, 8.0, 14, 8.0]
  - segment: [14, 6.4, 14, 8.0]
