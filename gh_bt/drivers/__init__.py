"""Real hardware drivers: TF-03 LiDAR, proximity input, CANopen wheel drives, RealSense camera.

Every driver talks its device's wire protocol through the field's libraries (pyserial,
python-can, canopen, pyrealsense2) and reports trouble as :class:`gh_bt.errors.DriverError`.
:mod:`gh_bt.drivers.fakes` holds byte-exact fake devices for tests and for trying the
``gh-bt probe`` commissioning tool without a robot.
"""
