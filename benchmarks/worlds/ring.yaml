# A ring corridor (2.2 m wide) round a block of five rooms, each with a 1 m door onto the ring:
# exploring it closes an 87 m loop. Not a built-in world: a check of what the built-in ones do not
# have (the SRT's two branches round the ring meet where their drifts differ).
# `bsplam run benchmarks/worlds/ring.yaml`
name: ring
description: "Ring corridor round five rooms: one 87 m loop"
start: [3.0, 1.1, 0.0]
walls:
  - polygon: [[0, 0], [32, 0], [32, 16], [0, 16]]
  # the block's outline (y 2.2-13.8, x 2.2-29.8) with the doors
  - segment: [2.2, 2.2, 5.0, 2.2]
  - segment: [6.0, 2.2, 11.2, 2.2]
  - segment: [12.2, 2.2, 22.0, 2.2]
  - segment: [23.0, 2.2, 29.8, 2.2]
  - segment: [29.8, 2.2, 29.8, 13.8]
  - segment: [29.8, 13.8, 23.0, 13.8]
  - segment: [22.0, 13.8, 9.0, 13.8]
  - segment: [8.0, 13.8, 2.2, 13.8]
  - segment: [2.2, 13.8, 2.2, 2.2]
  # rooms: A x 2.2-10, B x 10-20, C x 20-29.8 (y 2.2-8); D x 2.2-16, E x 16-29.8 (y 8-13.8)
  - segment: [2.2, 8, 29.8, 8]
  - segment: [10, 2.2, 10, 8]
  - segment: [20, 2.2, 20, 8]
  - segment: [16, 8, 16, 13.8]
  - circle: {center: [6, 5], radius: 0.4}
  - polygon: [[24, 4], [26, 4], [26, 5], [24, 5]]
  - arc: {center: [8, 11], radius: 1.5, start: 3.1416, end: 6.2832}
  - spline: {control_points: [[18, 10], [20, 12], [23, 9], [26, 11]], degree: 3}
