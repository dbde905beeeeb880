# A 12 m maze of 3 m cells, corridors 1.5-3 m wide, dead ends and U-turns.
# Not a built-in world. `bsplam run benchmarks/worlds/maze.yaml`
name: maze
description: "A 12 m maze of 3 m cells"
start: [1.5, 1.5, 1.5708]
walls:
  - polygon: [[0, 0], [12, 0], [12, 12], [0, 12]]
  - segment: [3, 0, 3, 7.5]
  - segment: [6, 4.5, 6, 12]
  - segment: [9, 0, 9, 4.5]
  - segment: [9, 6, 9, 10.5]
  - segment: [3, 9, 6, 9]
  - segment: [0, 10.5, 1.5, 10.5]
  - segment: [6, 4.5, 7.5, 4.5]
  - segment: [9, 7.5, 10.5, 7.5]
