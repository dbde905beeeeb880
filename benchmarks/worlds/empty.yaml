# An empty 14 × 14 m room: from its middle the 4 m laser sees no wall at all.
# Not a built-in world. `bsplam run benchmarks/worlds/empty.yaml`
name: empty
description: "An empty 14 m room"
start: [2.0, 2.0, 0.8]
walls:
  - polygon: [[0, 0], [14, 0], [14, 14], [0, 14]]
