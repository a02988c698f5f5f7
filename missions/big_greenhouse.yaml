# A larger house: 8 rails, 1.8 m apart, 40 m long, and the next rail on the RIGHT.
# The tree is the thesis's path; only the layout (and a timeout per rail) differs.
name: big_greenhouse
description: 8 rails x 40 m, pitch 1.8 m, next rail to the right.

layout:
  rails: 8
  rail_pitch_m: 1.8
  rail_length_m: 40.0
  next_rail: right

params:
  controller: pid
  speed_x_m_s: 1.0
  speed_y_m_s: 0.25
  edge_distance_m: 1.5
  rail_end_distance_m: 0.7
  x_speed_m_s: 0.15
  pid:                       # what the PID can do that the bang-bang cannot (see thesis.yaml)
    y_tolerance_px: 2
    x_tolerance_m: 0.003
    entry_speed_m_s: 0.25
    x_speed_m_s: 0.3

subtrees:
  drive_rail:
    tree:
      sequence:
        name: drive the rail
        children:
          - recovery:
              name: line up with the rail
              retries: 2
              child: align_y
              recover:
                sequence:
                  - move: {axis: x, distance_m: -0.3}
                  - rail_detected
          - recovery:
              name: climb onto the rail
              retries: 2
              child:
                enter_rail: {max_distance_m: 2.5, guide: true}
              recover:
                sequence:
                  - move: {axis: x, distance_m: -1.0, speed_m_s: 0.2}
                  - align_y
          - set_wheels: {wheels: inner}
          - recovery:
              retries: 2
              child: traverse_rail
              recover:
                wait: {seconds: 2.0}
          - escape_rail
          - set_wheels: {wheels: outer}
          - recovery:
              retries: 2
              child:
                approach_edge: {frame_rate_hz: 5, expect: after_escape}
              recover:
                wait: {seconds: 1.0}
          - recovery:
              name: square up
              retries: 2
              child: align_yaw
              recover:
                wait: {seconds: 1.0}

tree:
  for_each_rail:
    child:
      timeout:
        name: rail time limit
        seconds: 400
        child:
          sequence:
            children:
              - subtree: drive_rail
              - selector:
                  name: next rail?
                  children:
                    - is_last_rail
                    - shift_to_next_rail
