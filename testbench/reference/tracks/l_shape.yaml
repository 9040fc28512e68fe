# The L-shaped track of the public BARC racing code (docs/model.md).
# Segments from the start line (origin, heading +X): [length m, curvature 1/m]; curvature 0 is a straight.
# kappa = pi/4.5 (radius 4.5/pi = 1.4324 m); the closing straights are 9/pi and 9/pi - 1 m. Total 13.5 + 18/pi m.
name: l_shape
half_width: 0.4
segments:
  - [1.0, 0.0]
  - [4.5, 0.6981317007977318]                  # 180 deg left
  - [2.25, -0.6981317007977318]                # 90 deg right
  - [4.5, 0.6981317007977318]                  # 180 deg left
  - [2.864788975654116, 0.0]                   # 9/pi
  - [2.25, 0.6981317007977318]                 # 90 deg left
  - [1.864788975654116, 0.0]                   # 9/pi - 1, closes the loop
