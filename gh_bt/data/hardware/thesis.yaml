# Hardware file of the thesis robot (docs/hardware.md describes every field).
# The thesis does not say which drives, adapters or node ids the robot uses: the values here are
# the project's example wiring (marked "project"); change them to match your robot, then check
# every device with `gh-bt probe ... --hardware this-file.yaml` (docs/commissioning.md).
robot: thesis                 # robot description: built-in name or path to a robot file

can:                          # one CAN bus for the drives (and the LiDAR/IO module in CAN mode)
  interface: socketcan        # python-can interface: socketcan, pcan, kvaser, slcan, virtual, ...
  channel: can0
  bitrate: 1000000            # bit/s; the TF-03's CAN mode runs at 1 Mbit/s

drives:                       # CiA 402 drives, profile velocity mode, one node per wheel
  units: rpm                  # unit of 0x60FF/0x606C: rpm, 0.1rpm or counts_per_s
  counts_per_rev: 4096        # encoder counts per motor revolution (for counts_per_s)
  gear_ratio: 1.0             # motor revolutions per wheel revolution (project)
  use_rpdo: true              # target velocity through RPDO1 (false: SDO writes)
  heartbeat_ms: 100           # producer heartbeat the drives are told to send
  heartbeat_timeout_s: 0.35   # a drive silent this long is a fault (stops everything)
  watchdog_s: 0.3             # no command for this long: every drive gets zero
  outer:                      # mecanum wheels (floor)
    fl: {node: 1}
    fr: {node: 2, invert: true}   # right-hand motors are mounted mirrored
    rl: {node: 3}
    rr: {node: 4, invert: true}
  inner:                      # rail wheels (on the heating pipes)
    fl: {node: 5}
    fr: {node: 6, invert: true}
    rl: {node: 7}
    rr: {node: 8, invert: true}

lidar:                        # Benewake TF-03, looking along the rail
  interface: uart             # uart (factory setting) or can
  port: /dev/ttyUSB0          # a udev rule gives stable names, see docs/hardware.md
  baud: 115200
  min_strength: 40            # below this a return is unreliable: no valid range
  over_range_cm: 18000        # what the sensor reports when nothing is in range
  max_age_s: 0.1              # an older reading counts as no reading

proximity:                    # inductive NPN-NO sensor over the left pipe
  backend: modem_line         # modem_line, can_io or serial_line
  port: /dev/ttyUSB1
  line: cts                   # cts, dsr, cd or ri
  active_level: high          # raw level that means steel present (probe it, docs/commissioning.md)
  debounce_s: 0.03

camera:                       # Intel RealSense D435i
  width: 848
  height: 480
  fps: 30
  device_intrinsics: true     # use the camera's own calibration (false: the robot file's)
