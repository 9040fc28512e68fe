name: path_lane_change_curve
description: >
  A lateral-position path on a curved road: a 0.5 m lane change to the left in the middle of a left-hand bend
  of radius 3 m, at 1.2 m/s, followed by the PI controller through the racing planner's path-following law.
tags: [manoeuvre, path, lane-change, pi]
duration: 10.0
seed: 3
plant:
  initial: {vx: 1.2}
noise: paper
reference:
  type: path
  road: {segments: [[2.0, 0.0], [6.0, 0.333333333333], [4.0, 0.0]]}   # straight, 6 m of a 3 m radius, straight
  lateral: [[0.0, 0.0], [3.5, 0.0], [5.5, 0.5], [12.0, 0.5]]          # [progress m, position left of the centre line m]
  speed: 1.2
controller: {type: pi}
criteria:
  max_lateral_error: {max: 0.03}
  rmse_vx: {max: 0.02}
  rate_violations: {max: 0}
