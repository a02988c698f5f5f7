# One rail there and back: line up, climb on, run to the end, come off, stop at the aisle edge,
# square up. The quickest full check of the robot (and of the simulator).
name: single_rail
description: One rail, the thesis's steps 1-6.

layout:
  rails: 1
  rail_pitch_m: 1.6
  rail_length_m: 10.0
  next_rail: left

params:
  controller: pid
  speed_x_m_s: 0.8
  edge_distance_m: 1.5
  pid:                       # what the PID can do that the bang-bang cannot (see thesis.yaml)
    y_tolerance_px: 2
    x_tolerance_m: 0.003
    entry_speed_m_s: 0.25
    x_speed_m_s: 0.3

tree:
  sequence:
    name: one rail
    children:
      - align_yaw            # square up first: CX is measured ~1.8 m ahead, so a yawed robot
      - align_y              # lined up there would reach the pipe ends off-centre
      - enter_rail: {max_distance_m: 2.5, guide: true}
      - set_wheels: {wheels: inner}
      - traverse_rail
      - escape_rail
      - set_wheels: {wheels: outer}
      - approach_edge: {expect: after_escape}
      - align_yaw
