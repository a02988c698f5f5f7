# PID gains tuned by gh-bt tune for robot 'thesis'.
# Units: kp per error unit, ki per error unit per s, kd s per error unit, tf s.
robot: thesis
y:
  kp: 0.003874
  ki: 0.0001255
  kd: 0.0003048
  tf: 0.3839
  error_unit: px
  output_unit: m/s
  output_limit: 0.25
  rate_limit: 0.6
  plant:
    num: [426.866]
    den: [0.2, 1.0, 0.0]
    delay_s: 0.0883333
yaw:
  kp: 0.004033
  ki: 0.0001437
  kd: 0.0003779
  tf: 0.1523
  error_unit: px
  output_unit: rad/s
  output_limit: 0.174533
  rate_limit: 1.0472
  plant:
    num: [491.902]
    den: [0.2, 1.0, 0.0]
    delay_s: 0.0883333
x:
  kp: 0.9936
  ki: 0.02113
  kd: 0.002863
  tf: 0.3497
  error_unit: m
  output_unit: m/s
  output_limit: 0.3
  rate_limit: 0.6
  plant:
    num: [1.0]
    den: [0.2, 1.0, 0.0]
    delay_s: 0.0883333
