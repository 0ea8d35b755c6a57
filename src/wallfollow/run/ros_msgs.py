"""ROS 2 messages of a simulated robot (``rosbags``' typed classes) and the learner's view as JSON.

Frames: ``map`` (the world's coordinates) -> ``odom`` (the same: odometry is exact) -> ``base_link``
(the robot, x along its heading) -> ``laser`` (at the config's mount, yawed ``mount_yaw_deg``: 45 deg
for the paper). Times are simulated time [ns] from 0; the messages are serialized as CDR (ROS 2).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.stores import ros2_jazzy as ros

from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec
from wallfollow.task.encoding import CLASS_NAMES
from wallfollow.task.reward import action_name

# The message classes, by their ROS names (ROS 2 Jazzy definitions, the same since Humble).
Time = ros.builtin_interfaces__msg__Time
Point = ros.geometry_msgs__msg__Point
Pose = ros.geometry_msgs__msg__Pose
PoseWithCovariance = ros.geometry_msgs__msg__PoseWithCovariance
Quaternion = ros.geometry_msgs__msg__Quaternion
Transform = ros.geometry_msgs__msg__Transform
TransformStamped = ros.geometry_msgs__msg__TransformStamped
Twist = ros.geometry_msgs__msg__Twist
TwistWithCovariance = ros.geometry_msgs__msg__TwistWithCovariance
Vector3 = ros.geometry_msgs__msg__Vector3
MapMetaData = ros.nav_msgs__msg__MapMetaData
OccupancyGridMsg = ros.nav_msgs__msg__OccupancyGrid
Odometry = ros.nav_msgs__msg__Odometry
LaserScan = ros.sensor_msgs__msg__LaserScan
Header = ros.std_msgs__msg__Header
String = ros.std_msgs__msg__String
TFMessage = ros.tf2_msgs__msg__TFMessage

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)  # the message definitions written into every bag

MAP_FRAME, ODOM_FRAME, BASE_FRAME, LASER_FRAME = "map", "odom", "base_link", "laser"
SCAN, ODOM, TF, TF_STATIC, MAP, CMD_VEL, STATE = (
    "/scan", "/odom", "/tf", "/tf_static", "/map", "/cmd_vel", "/wallfollow/state"
)  # fmt: skip
TOPIC_TYPES = {
    SCAN: LaserScan.__msgtype__,
    ODOM: Odometry.__msgtype__,
    TF: TFMessage.__msgtype__,
    TF_STATIC: TFMessage.__msgtype__,
    MAP: OccupancyGridMsg.__msgtype__,
    CMD_VEL: Twist.__msgtype__,
    STATE: String.__msgtype__,
}

_DEFAULT_TIME = QosTime(0, 0)  # "unspecified": the middleware's default (infinite)
LATCHED_QOS = Qos(
    QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, _DEFAULT_TIME,
    _DEFAULT_TIME, QosLiveliness.AUTOMATIC, _DEFAULT_TIME, False,
)  # fmt: skip
"""What a latched topic (``/map``, ``/tf_static``) offers: a late subscriber still gets the last message."""

FloatArray = NDArray[np.float64]
NS_PER_S = 1_000_000_000


def ns_of_s(t_s: float) -> int:
    """Seconds to integer nanoseconds, rounded (so that k cycles of 0.05 s are exactly k * 50 ms)."""
    return round(t_s * NS_PER_S)


def stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // NS_PER_S, nanosec=t_ns % NS_PER_S)


def header(t_ns: int, frame: str) -> Header:
    return Header(stamp=stamp(t_ns), frame_id=frame)


def yaw_quaternion(yaw_rad: float) -> Quaternion:
    """The rotation by ``yaw_rad`` about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2.0), w=math.cos(yaw_rad / 2.0))


def transform(t_ns: int, parent: str, child: str, x_m: float, y_m: float, yaw_rad: float) -> TransformStamped:
    """``child``'s pose in ``parent``: a planar translation and a yaw."""
    return TransformStamped(
        header=header(t_ns, parent),
        child_frame_id=child,
        transform=Transform(translation=Vector3(x=x_m, y=y_m, z=0.0), rotation=yaw_quaternion(yaw_rad)),
    )


def static_transforms(laser: LaserSpec) -> TFMessage:
    """``map`` -> ``odom`` (identity: odometry is exact) and ``base_link`` -> ``laser`` (the mount)."""
    return TFMessage(
        transforms=[
            transform(0, MAP_FRAME, ODOM_FRAME, 0.0, 0.0, 0.0),
            transform(
                0,
                BASE_FRAME,
                LASER_FRAME,
                laser.mount_x_m,
                laser.mount_y_m,
                math.radians(laser.mount_yaw_deg),
            ),
        ]
    )


def robot_transform(t_ns: int, pose: FloatArray) -> TFMessage:
    """``odom`` -> ``base_link`` at ``pose`` (x [m], y [m], theta [rad])."""
    x, y, theta = (float(v) for v in pose)
    return TFMessage(transforms=[transform(t_ns, ODOM_FRAME, BASE_FRAME, x, y, theta)])


def twist(v_mps: float, w_radps: float) -> Twist:
    return Twist(linear=Vector3(x=v_mps, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=w_radps))


def odometry(t_ns: int, pose: FloatArray, v_mps: float, w_radps: float) -> Odometry:
    """The robot's pose in ``odom`` and its velocity in ``base_link``; exact, so zero covariance."""
    x, y, theta = (float(v) for v in pose)
    zeros = np.zeros(36)
    return Odometry(
        header=header(t_ns, ODOM_FRAME),
        child_frame_id=BASE_FRAME,
        pose=PoseWithCovariance(
            pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=yaw_quaternion(theta)), covariance=zeros
        ),
        twist=TwistWithCovariance(twist=twist(v_mps, w_radps), covariance=zeros),
    )


def laser_scan(t_ns: int, ranges_m: FloatArray, laser: LaserSpec, scan_time_s: float) -> LaserScan:
    """One scan in the ``laser`` frame: beam 0 at -fov/2, counter-clockwise, the centre beam along x.

    A beam that hits nothing reads ``max_range_m`` (= ``range_max``), as the simulator returns it.
    """
    half = math.radians(laser.fov_deg) / 2.0
    step = math.radians(laser.fov_deg) / (laser.beams - 1) if laser.beams > 1 else 0.0
    return LaserScan(
        header=header(t_ns, LASER_FRAME),
        angle_min=-half if laser.beams > 1 else 0.0,
        angle_max=half if laser.beams > 1 else 0.0,
        angle_increment=step,
        time_increment=0.0,
        scan_time=scan_time_s,
        range_min=0.0,
        range_max=laser.max_range_m,
        ranges=np.asarray(ranges_m, dtype=np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )


def occupancy_grid(grid: OccupancyGrid) -> OccupancyGridMsg:
    """The map in the ``map`` frame: 100 for an obstacle cell, 0 for a free one, row 0 at the lowest y."""
    ny, nx = grid.shape
    return OccupancyGridMsg(
        header=header(0, MAP_FRAME),
        info=MapMetaData(
            map_load_time=stamp(0),
            resolution=grid.resolution_m,
            width=nx,
            height=ny,
            origin=Pose(
                position=Point(x=grid.origin_m[0], y=grid.origin_m[1], z=0.0), orientation=yaw_quaternion(0.0)
            ),
        ),
        data=np.where(grid.occupied, 100, 0).astype(np.int8).reshape(-1),
    )


def state_message(
    classes: tuple[int, ...],
    state: int,
    action: int | None,
    reward: float | None,
    episode: int | None,
    step: int,
    time_s: float,
    end: str = "",
) -> String:
    """The learner's view as ``std_msgs/msg/String`` JSON (README, "The state message")."""
    record: dict[str, Any] = {
        "episode": episode,
        "step": step,
        "time_s": round(time_s, 9),
        "regions": [CLASS_NAMES[c] for c in classes],
        "state": state,
        "action": None if action is None else action_name(action),
        "reward": reward,
        "end": end,
    }
    return String(data=json.dumps(record))


def serialize(message: Any) -> bytes:
    """CDR bytes of a message from this module."""
    return bytes(TYPESTORE.serialize_cdr(message, message.__msgtype__))
