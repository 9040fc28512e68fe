# An oval (docs/model.md): two half circles of radius 4.5/pi m joined by straights.
# Segments from the start line (origin, heading +X): [length m, curvature 1/m]. Total 13 m.
name: oval
half_width: 0.4
segments:
  - [1.0, 0.0]
  - [4.5, 0.6981317007977318]                  # 180 deg left
  - [2.0, 0.0]
  - [4.5, 0.6981317007977318]                  # 180 deg left
  - [1.0, 0.0]
