# A round hall (an arc of radius 5 m in four pieces) with a pillar at its centre and four 1.2 m
# doors: two corridors to square rooms, two short dead-end alcoves. Curved walls everywhere.
# Not a built-in world. `bsplam run benchmarks/worlds/rotunda.yaml`
name: rotunda
description: "A round hall with four doors"
start: [6.0, 8.0, 0.0]
walls:
  - arc: {center: [8.0, 8.0], radius: 5.0, start: 0.1203, end: 1.4505}
  - arc: {center: [8.0, 8.0], radius: 5.0, start: 1.6911, end: 3.0213}
  - arc: {center: [8.0, 8.0], radius: 5.0, start: 3.2619, end: 4.5921}
  - arc: {center: [8.0, 8.0], radius: 5.0, start: 4.8327, end: 6.1629}
  - segment: [12.963869458396342, 7.4, 16, 7.4]
  - segment: [12.963869458396342, 8.6, 16, 8.6]
  - polyline: [[16, 7.4], [16, 5], [20, 5], [20, 11], [16, 11], [16, 8.6]]
  - segment: [7.4, 12.963869458396342, 7.4, 15]
  - segment: [8.6, 12.963869458396342, 8.6, 15]
  - polyline: [[7.4, 15], [5, 15], [5, 19], [11, 19], [11, 15], [8.6, 15]]
  - polyline: [[3.036130541603657, 7.4], [1.0, 7.4], [1.0, 8.6], [3.036130541603657, 8.6]]
  - polyline: [[7.4, 3.036130541603657], [7.4, 1.0], [8.6, 1.0], [8.6, 3.036130541603657]]
  - circle: {center: [8, 8], radius: 0.5}
