# A 22 × 12 m hall with three rows of 0.6 m deep shelving, each row in two blocks: long parallel
# look-alike aisles (aliasing), and the laser sees only shelves and the hall's walls.
# Not a built-in world. `bsplam run benchmarks/worlds/warehouse.yaml`
name: warehouse
description: "Rows of shelving 22 x 12 m"
start: [1.0, 1.5, 0.0]
walls:
  - polygon: [[0, 0], [22, 0], [22, 12], [0, 12]]
  - polygon: [[2, 2.7], [9.5, 2.7], [9.5, 3.3], [2, 3.3]]
  - polygon: [[11.5, 2.7], [20, 2.7], [20, 3.3], [11.5, 3.3]]
  - polygon: [[2, 5.7], [9.5, 5.7], [9.5, 6.3], [2, 6.3]]
  - polygon: [[11.5, 5.7], [20, 5.7], [20, 6.3], [11.5, 6.3]]
  - polygon: [[2, 8.7], [9.5, 8.7], [9.5, 9.3], [2, 9.3]]
  - polygon: [[11.5, 8.7], [20, 8.7], [20, 9.3], [11.5, 9.3]]
