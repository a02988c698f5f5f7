# Intel RealSense D435i depth stream, 848x480 z16, as mounted on the thesis robot.
# Intrinsics are typical factory values at this resolution; replace them with your unit's own
# (rs-enumerate-devices -c). The mount is in the robot frame: x forward, y left, z up (m);
# pitch is positive looking down (deg).
width: 848
height: 480
fx: 426.0
fy: 426.0
ppx: 423.5
ppy: 239.5
model: brown_conrady
coeffs: [0.0, 0.0, 0.0, 0.0, 0.0]
depth_scale: 0.001
mount:
  x: 0.915
  y: 0.0
  z: 0.50
  pitch_deg: 30.0
  yaw_deg: 0.0
  roll_deg: 0.0
