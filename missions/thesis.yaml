# The thesis's full path (Fig. 2-22) through a default greenhouse: 4 rails, 1.6 m apart, 20 m
# long, the next rail always on the left. README's main command:  gh-bt run missions/thesis.yaml
#
# First square up to the rails. Then per rail: line up (Y-correction), climb on, change to the rail wheels, run to the rail end,
# come back off, change to the mecanum wheels, stop at the aisle edge (X-correction), square up
# (Yaw-correction), and move over to the next rail unless this was the last one.
# What can be retried is retried, each as an explicit recovery (try, recover, try again):
# re-detect a lost rail, back off and re-enter a missed rail, wait out a LiDAR dropout on the
# rail, look again for a lost aisle edge, re-square. When a step cannot be
# recovered the mission fails and the robot stops; the summary says where and why.
name: thesis
description: The thesis's full path, PID + Kalman corrections, with recoveries.

layout:
  rails: 4
  rail_pitch_m: 1.6
  rail_length_m: 20.0
  next_rail: left

robot: thesis

params:
  controller: pid            # pid (Kalman-filtered PID) or bangbang (the thesis's eq. 2.9)
  gains: thesis              # tuned gains (gh-bt tune), packaged name or a path
  tick_rate_hz: 20
  speed_x_m_s: 0.8           # along the rail (the thesis's speed_x)
  speed_y_m_s: 0.2           # sideways on the mecanum wheels (speed_y)
  speed_yaw_deg_s: 8         # turning on the mecanum wheels (speed_yaw)
  slow_factor: 0.1           # rail entry at 0.1 x speed_x; the bang-bang's slow zone
  x_speed_m_s: 0.15          # X-correction speed cap
  y_tolerance_px: 6          # T for CXerror
  yaw_tolerance_px: 6        # T for VXerror
  x_tolerance_m: 0.02
  pid:                       # while the PID runs (gh-bt run --controller, gh-bt eval switch both)
    y_tolerance_px: 2        # it settles inside 2 px (5 mm at the reference row), not just 6
    x_tolerance_m: 0.003     # and stops within 3 mm of the X target
    entry_speed_m_s: 0.25    # lined up that well, it can climb on faster
    x_speed_m_s: 0.3         # it slows down near the target by itself
  edge_distance_m: 1.5       # stop with the aisle edge this far ahead of the robot origin
  rail_end_distance_m: 0.6   # LiDAR range at which the rail end counts as reached
  hold_s: 0.4
  lost_timeout_s: 1.5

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
          enter_rail: {max_distance_m: 2.5, guide: true}   # guide: the PID keeps lining up on the way in
        recover:
          sequence:
            name: back off and line up again
            children:
              - move: {name: back off, axis: x, distance_m: -1.0, speed_m_s: 0.2}
              - align_y

  stop_at_edge:
    description: X-correction; when the boundary is lost, stand still a moment and look again.
    tree:
      recovery:
        name: stop at the aisle edge
        retries: 2
        child:
          approach_edge: {frame_rate_hz: 5, expect: after_escape}
        recover:
          wait: {name: settle before looking again, seconds: 1.0}

  square_up:
    description: Yaw-correction; if it fails, stand still a moment and square up again.
    tree:
      recovery:
        name: square up
        retries: 2
        child: align_yaw
        recover:
          wait: {name: settle before re-squaring, seconds: 1.0}

  drive_rail:
    description: One rail, from lined up in front of it to standing square at the aisle edge.
    tree:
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
          - subtree: stop_at_edge
          - subtree: square_up

  change_rail:
    description: Move over to the next rail unless this was the last one.
    params:
      speed_m_s: 0.2
    tree:
      selector:
        name: next rail?
        children:
          - is_last_rail
          - shift_to_next_rail: {speed_m_s: $speed_m_s}

tree:
  sequence:
    name: greenhouse
    children:
      - subtree: square_up      # start square to the rails, so the first entry is straight
      - for_each_rail:
          name: every rail
          child:
            sequence:
              name: rail
              children:
                - subtree: drive_rail
                - subtree: {name: change_rail, params: {speed_m_s: 0.25}}
