# PID gains tuned by gh-bt tune for robot 'thesis'.
# Units: kp per error unit, ki per error unit per s, kd s per error unit, tf s.
robot: thesis
y:
  kp: 0.003718
  ki: 9.99e-05
  kd: 0.0008422
  tf: 0.513
  error_unit: px
  output_unit: m/s
  output_limit: 0.25
  rate_limit: 0.6
  plant:
    num: [426.866]
    den: [0.2, 1.0, 0.0]
    delay_s: 0.0883333
yaw:
  kp: 0.003294
  ki: 9.922e-05
  kd: 0.0002712
  tf: 0.1426
  error_unit: px
  output_unit: rad/s
  output_limit: 0.174533
  rate_limit: 1.0472
  plant:
    num: [491.902]
    den: [0.2, 1.0, 0.0]
    delay_s: 0.0883333
x:
  kp: 0.4981
  ki: 0.00135
  kd: 0.0801
  tf: 0.09908
  error_unit: m
  output_unit: m/s
  output_limit: 0.25
  rate_limit: 0.6
  plant:
    num: [1.0]
    den: [0.2, 1.0, 0.0]
    delay_s: 0.0883333
