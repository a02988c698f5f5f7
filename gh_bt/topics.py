"""The names on the wire: ROS 2 topics and coordinate frames, shared by the ROS 2 nodes and the
recordings (MCAP), so that a recording and a live graph carry the same names.

The sensor and command topics keep the thesis's names (its Fig. 2-21), which are also the
mission blackboard's keys (:data:`gh_bt.behaviours.base.BLACKBOARD_KEYS`). Frames follow ROS
REP-103 and RealSense's naming.
"""

from __future__ import annotations

__all__ = [
    "BASE_LINK",
    "BASE_LINK_TRUE",
    "CAMERA_INFO",
    "CAMERA_OPTICAL_FRAME",
    "CLOCK",
    "DEPTH_IMAGE",
    "DIAGNOSTICS",
    "FRONT_RANGE",
    "GOVERNED_COMMAND",
    "GROUND_BOUNDARY",
    "GROUND_TRUTH_POSE",
    "ODOM",
    "ON_RAIL",
    "PERCEPTION_OVERLAY",
    "PERCEPTION_STATUS",
    "RAIL_POSE",
    "REALSENSE_DEPTH_IMAGE",
    "TF",
    "TF_STATIC",
    "TREE",
    "TREE_EVENTS",
    "TREE_GOVERNOR",
    "TREE_STATUS",
    "VELOCITY_COMMAND",
    "WHEEL_SET",
    "WORLD",
]

# -- sensors and commands (the thesis's topics) --------------------------------------------------
DEPTH_IMAGE = "/depth_image"  # sensor_msgs/Image, 16UC1 mm (32FC1 m accepted)
CAMERA_INFO = "/camera_info"  # sensor_msgs/CameraInfo
FRONT_RANGE = "/front_range"  # sensor_msgs/Range, m
ON_RAIL = "/on_rail"  # std_msgs/Bool
VELOCITY_COMMAND = "/velocity_command"  # geometry_msgs/Twist, robot frame (as the tree asks)
GOVERNED_COMMAND = "/velocity_command/governed"  # geometry_msgs/Twist, as sent to the wheels
WHEEL_SET = "/wheel_set"  # std_msgs/String, "inner" or "outer"
CLOCK = "/clock"  # rosgraph_msgs/Clock

# -- what gh-bt publishes ------------------------------------------------------------------------
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray
RAIL_POSE = "/rail_pose"  # geometry_msgs/PoseStamped, base_link
GROUND_BOUNDARY = "/ground_boundary"  # geometry_msgs/PointStamped, base_link
TREE = "/gh_bt/tree"  # std_msgs/String: the tree as text at each status change
TREE_EVENTS = "/gh_bt/events"  # std_msgs/String: one JSON object per mission event
TREE_GOVERNOR = "/gh_bt/governor"  # std_msgs/String: one JSON object per intervention
PERCEPTION_OVERLAY = "/perception/overlay"  # sensor_msgs/Image rgb8
GROUND_TRUTH_POSE = "/ground_truth/pose"  # geometry_msgs/PoseStamped, world (simulator only)
TF = "/tf"  # tf2_msgs/TFMessage
TF_STATIC = "/tf_static"  # tf2_msgs/TFMessage

#: the diagnostic status names
PERCEPTION_STATUS = "gh_bt/perception"
TREE_STATUS = "gh_bt/tree"

#: realsense2_camera's depth topic (the default of bag readers when the bag has no /depth_image)
REALSENSE_DEPTH_IMAGE = "/camera/camera/depth/image_rect_raw"

# -- frames --------------------------------------------------------------------------------------
BASE_LINK = "base_link"
CAMERA_OPTICAL_FRAME = "camera_depth_optical_frame"
ODOM = "odom"
WORLD = "world"
BASE_LINK_TRUE = "base_link_true"
