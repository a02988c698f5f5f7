"""The ROS 2 message definitions (``ros2msg``) of every recorded type, as rosbag2 writes them.

An MCAP file with the ROS 2 profile carries, per channel, a schema named like
``sensor_msgs/msg/Image`` whose text is the message definition followed by the definitions of
every nested type, each after a line of 80 ``=`` and a ``MSG: pkg/Type`` line. Foxglove,
``ros2 bag`` and rosbags read these; :func:`schema_text` builds them from the plain definitions
below (the standard ROS 2 Humble definitions without comments).
"""

from __future__ import annotations

__all__ = ["MESSAGE_TYPES", "schema_text"]

_SEPARATOR = "=" * 80

#: every definition used, by short name (``pkg/Type``): (definition, nested types)
_DEFINITIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "builtin_interfaces/Time": ("int32 sec\nuint32 nanosec", ()),
    "std_msgs/Header": (
        "builtin_interfaces/Time stamp\nstring frame_id",
        ("builtin_interfaces/Time",),
    ),
    "std_msgs/Bool": ("bool data", ()),
    "std_msgs/String": ("string data", ()),
    "geometry_msgs/Vector3": ("float64 x\nfloat64 y\nfloat64 z", ()),
    "geometry_msgs/Point": ("float64 x\nfloat64 y\nfloat64 z", ()),
    "geometry_msgs/Quaternion": ("float64 x\nfloat64 y\nfloat64 z\nfloat64 w", ()),
    "geometry_msgs/Twist": (
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular",
        ("geometry_msgs/Vector3",),
    ),
    "geometry_msgs/Pose": (
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
        ("geometry_msgs/Point", "geometry_msgs/Quaternion"),
    ),
    "geometry_msgs/PoseStamped": (
        "std_msgs/Header header\ngeometry_msgs/Pose pose",
        ("std_msgs/Header", "geometry_msgs/Pose"),
    ),
    "geometry_msgs/PointStamped": (
        "std_msgs/Header header\ngeometry_msgs/Point point",
        ("std_msgs/Header", "geometry_msgs/Point"),
    ),
    "geometry_msgs/Transform": (
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
        ("geometry_msgs/Vector3", "geometry_msgs/Quaternion"),
    ),
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform",
        ("std_msgs/Header", "geometry_msgs/Transform"),
    ),
    "tf2_msgs/TFMessage": (
        "geometry_msgs/TransformStamped[] transforms",
        ("geometry_msgs/TransformStamped",),
    ),
    "sensor_msgs/Image": (
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
        "uint8 is_bigendian\nuint32 step\nuint8[] data",
        ("std_msgs/Header",),
    ),
    "sensor_msgs/RegionOfInterest": (
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify",
        (),
    ),
    "sensor_msgs/CameraInfo": (
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
        "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
        "uint32 binning_y\nsensor_msgs/RegionOfInterest roi",
        ("std_msgs/Header", "sensor_msgs/RegionOfInterest"),
    ),
    "sensor_msgs/Range": (
        "uint8 ULTRASOUND=0\nuint8 INFRARED=1\nstd_msgs/Header header\nuint8 radiation_type\n"
        "float32 field_of_view\nfloat32 min_range\nfloat32 max_range\nfloat32 range",
        ("std_msgs/Header",),
    ),
    "diagnostic_msgs/KeyValue": ("string key\nstring value", ()),
    "diagnostic_msgs/DiagnosticStatus": (
        "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\n"
        "string message\nstring hardware_id\ndiagnostic_msgs/KeyValue[] values",
        ("diagnostic_msgs/KeyValue",),
    ),
    "diagnostic_msgs/DiagnosticArray": (
        "std_msgs/Header header\ndiagnostic_msgs/DiagnosticStatus[] status",
        ("std_msgs/Header", "diagnostic_msgs/DiagnosticStatus"),
    ),
}

#: the recorded message types, with ROS 2's full names
MESSAGE_TYPES: tuple[str, ...] = (
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/Range",
    "std_msgs/msg/Bool",
    "std_msgs/msg/String",
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PointStamped",
    "tf2_msgs/msg/TFMessage",
    "diagnostic_msgs/msg/DiagnosticArray",
)


def _short(name: str) -> str:
    pkg, *_, msg = name.split("/")
    return f"{pkg}/{msg}"


def _nested(short: str, out: list[str]) -> None:
    """The nested types of ``short`` in the order rosbag2 writes them (depth first, once)."""

    for dep in _DEFINITIONS[short][1]:
        if dep not in out:
            out.append(dep)
            _nested(dep, out)


def schema_text(name: str) -> str:
    """The ``ros2msg`` schema text of message type ``name`` (``pkg/msg/Type`` or ``pkg/Type``).

    Raises:
        KeyError: ``name`` is not one of :data:`MESSAGE_TYPES` or their nested types.
    """

    short = _short(name)
    parts = [_DEFINITIONS[short][0]]
    deps: list[str] = []
    _nested(short, deps)
    for dep in deps:
        parts.append(f"{_SEPARATOR}\nMSG: {dep}\n{_DEFINITIONS[dep][0]}")
    return "\n".join(parts) + "\n"
