# The same path as thesis.yaml with the thesis's own control law: bang-bang (eq. 2.9) at
# speed_y / speed_yaw, slowed to 0.1 x near alignment, stop inside -T..T.
#   gh-bt run missions/thesis_bangbang.yaml      (or: gh-bt run missions/thesis.yaml --controller bangbang)
name: thesis_bangbang
description: The thesis's full path with the thesis's bang-bang corrections.

layout:
  rails: 4
  rail_pitch_m: 1.6
  rail_length_m: 20.0
  next_rail: left

params:
  controller: bangbang
  speed_x_m_s: 0.8
  speed_y_m_s: 0.1
  speed_yaw_deg_s: 5
  slow_factor: 0.1
  y_tolerance_px: 6
  yaw_tolerance_px: 6
  x_tolerance_m: 0.02
  edge_distance_m: 1.5
  rail_end_distance_m: 0.6
  hold_s: 0.3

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
                enter_rail: {max_distance_m: 2.5}
              recover:
                sequence:
                  - move: {axis: x, distance_m: -1.0, speed_m_s: 0.2}
                  - align_y
          - set_wheels: {wheels: inner}
          - traverse_rail
          - escape_rail
          - set_wheels: {wheels: outer}
          - approach_edge
          - retry:
              attempts: 3
              child: align_yaw

tree:
  for_each_rail:
    child:
      sequence:
        children:
          - subtree: drive_rail
          - selector:
              name: next rail?
              children:
                - is_last_rail
                - shift_to_next_rail
