# One rail with a spraying stop halfway; needs the greenhouse_spraying plugin.
name: spray_one_rail
layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10.0, next_rail: left}
tree:
  sequence:
    name: spray one rail
    children:
      - align_yaw
      - align_y
      - enter_rail: {max_distance_m: 2.5, guide: true}
      - set_wheels: {wheels: inner}
      - pause_for_spraying: {duration_s: 3}
      - traverse_rail
      - escape_rail
      - set_wheels: {wheels: outer}
