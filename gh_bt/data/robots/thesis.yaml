# The robot of the thesis (Table 2-5), with the project's choices where the thesis is silent
# (marked "project"). Units are in the field names; angles in degrees.
name: thesis
mass_kg: 312
length_m: 1.830
width_m: 0.880
height_m: 0.465

outer_wheels:            # mecanum, holonomic on the concrete floor
  diameter_m: 0.254
  track_m: 0.752         # left-right distance between wheel centres
  wheelbase_m: 1.200     # project: front-rear distance between wheel centres
  max_rpm: 110           # 1.45 m/s at r = 0.127 m is 109 rpm
inner_wheels:            # rail wheels on the heating pipes
  diameter_m: 0.141
  gauge_m: 0.550         # pipe-rail gauge
  wheelbase_m: 1.200     # project
  max_rpm: 165           # 1.20 m/s at r = 0.0705 m is 163 rpm

limits:
  floor_speed_m_s: 1.45
  rail_speed_m_s: 1.20
  accel_m_s2: 0.6        # project: gentle for 312 kg
  decel_m_s2: 1.0        # project: used for the braking distance before a rail end
  yaw_rate_deg_s: 30
  yaw_accel_deg_s2: 60

drive:
  lag_s: 0.20            # project: first-order time constant from command to wheel speed

camera: ../cameras/d435i.yaml

lidar:                   # Benewake TF-03, looking forward along the rail
  x: 0.915
  y: 0.0
  z: 0.30
  pitch_deg: 0.0
  yaw_deg: 0.0
  rate_hz: 100
proximity:               # inductive, NPN-NO, over the left pipe
  x: 0.600
  y: 0.275
  z: 0.145               # sensing face height above the floor
  range_m: 0.030
  rate_hz: 50
  hysteresis: 0.10
