# Six offices off a 2 m corridor, each with a 1.2-1.5 m door, seen with a SICK-like laser
# (181 beams over 180°, 8 m): through a door the beams hit the room's far wall, and the robot's
# side is at the edge of the field of view.
# Not a built-in world. `bsplam run benchmarks/worlds/longrange.yaml`
name: longrange
description: "Offices with a 180-degree 8 m laser"
start: [2.0, 5.0, 0.0]
walls:
  - polygon: [[0, 0], [24, 0], [24, 10], [0, 10]]
  - segment: [0, 4, 3, 4]
  - segment: [4.2, 4, 10, 4]
  - segment: [11.5, 4, 18, 4]
  - segment: [19.5, 4, 24, 4]
  - segment: [0, 6, 4, 6]
  - segment: [5.2, 6, 12, 6]
  - segment: [13.2, 6, 19.5, 6]
  - segment: [21, 6, 24, 6]
  - segment: [6, 0, 6, 4]
  - segment: [14, 0, 14, 4]
  - segment: [8, 6, 8, 10]
  - segment: [16, 6, 16, 10]
laser: {beams: 181, fov: 3.1415927, range_max: 8.0}
