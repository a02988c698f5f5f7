# One short rail with every recovery of the default mission: the mission `gh-bt eval --faults`
# runs by default (docs/faults.md). Line up, climb on, run to the rail end, come back off, stop
# at the aisle edge and square up; each step that can be retried is an explicit recovery (try,
# recover, try again). When a step cannot be recovered the mission fails, the robot stops and
# the summary names the rail, the step and the reason.
name: fault_trial
description: One 8 m rail; square up, then the thesis's steps 1-6, with the default mission's recoveries.

layout:
  rails: 1
  rail_pitch_m: 1.6
  rail_length_m: 8.0
  next_rail: left

robot: thesis

params:
  controller: pid
  speed_x_m_s: 0.8
  edge_distance_m: 1.5
  rail_end_distance_m: 0.6
  hold_s: 0.4
  lost_timeout_s: 1.5
  time_limit_s: 300

subtrees:
  line_up:
    description: >-
      Y-correction; when the rail is lost, back off a little and look again. Then check the
      robot is still square (a slipping wheel turns it while it moves sideways): if not,
      re-square and line up again.
    tree:
      sequence:
        name: line up
        children:
          - recovery:
              name: line up with the rail
              retries: 2
              child: align_y
              recover:
                sequence:
                  name: re-detect the rail
                  children:
                    - move: {name: back off to look again, axis: x, distance_m: -0.3}
                    - rail_detected
          - selector:
              name: still square?
              children:
                - aligned_within: {name: square enough to enter, correction: yaw, tolerance: 12}
                - sequence:
                    name: re-square and line up again
                    children:
                      - align_yaw
                      - align_y

  climb_on:
    description: Rail entry; when no rail comes under the sensor, back off and re-enter.
    tree:
      recovery:
        name: climb onto the rail
        retries: 2
        child:
          enter_rail: {max_distance_m: 2.5}
        recover:
          sequence:
            name: back off and line up again
            children:
              - move: {name: back off, axis: x, distance_m: -1.0, speed_m_s: 0.2}
              - align_y

  square_up:
    description: Yaw-correction; if it fails, stand still a moment and square up again.
    tree:
      recovery:
        name: square up
        retries: 2
        child: align_yaw
        recover:
          wait: {name: settle before re-squaring, seconds: 1.0}

tree:
  sequence:
    name: one rail
    children:
      - subtree: square_up      # start square to the rail, so the entry is straight
      - for_each_rail:
          name: every rail
          child:
            sequence:
              name: drive the rail
              children:
                - subtree: line_up
                - subtree: climb_on
                - set_wheels: {name: rail wheels, wheels: inner}
                - recovery:
                    name: run to the rail end
                    retries: 2
                    child: traverse_rail
                    recover:
                      wait: {name: wait for the LiDAR, seconds: 2.0}
                - escape_rail
                - set_wheels: {name: mecanum wheels, wheels: outer}
                - recovery:
                    name: stop at the aisle edge
                    retries: 2
                    child:
                      approach_edge: {speed_m_s: 0.15, frame_rate_hz: 5}
                    recover:
                      wait: {name: settle before looking again, seconds: 1.0}
                - subtree: square_up

