"""XCDR2 payloads of the ROS 2 messages wespr's bag importer reads, encoded by pycdr2 (the
Cyclone DDS project's pure-Python CDR serializer), as a DDS writer using XCDR2 would put them in
a rosbag2 MCAP bag. Prints JSON: [{"topic", "schema", "hex"}]. The values are the ones
tests/rosbag2_import.rs (xcdr2_payloads_from_pycdr2_...) expects."""

import json
from dataclasses import dataclass

from pycdr2 import Endianness, IdlStruct
from pycdr2.annotations import appendable, final
from pycdr2.types import float32, float64, int32, sequence, uint32

SEC = 1_700_000_000


def message_types(extensibility):
    """The messages' types, all of one extensibility (ROS 2 IDL leaves it unset: appendable)."""
    ext = extensibility

    @ext
    @dataclass
    class Time(IdlStruct, typename="builtin_interfaces::msg::Time"):
        sec: int32
        nanosec: uint32

    @ext
    @dataclass
    class Header(IdlStruct, typename="std_msgs::msg::Header"):
        stamp: Time
        frame_id: str

    @ext
    @dataclass
    class Point(IdlStruct, typename="geometry_msgs::msg::Point"):
        x: float64
        y: float64
        z: float64

    @ext
    @dataclass
    class Quaternion(IdlStruct, typename="geometry_msgs::msg::Quaternion"):
        x: float64
        y: float64
        z: float64
        w: float64

    @ext
    @dataclass
    class Pose(IdlStruct, typename="geometry_msgs::msg::Pose"):
        position: Point
        orientation: Quaternion

    @ext
    @dataclass
    class PoseStamped(IdlStruct, typename="geometry_msgs::msg::PoseStamped"):
        header: Header
        pose: Pose

    @ext
    @dataclass
    class Vector3(IdlStruct, typename="geometry_msgs::msg::Vector3"):
        x: float64
        y: float64
        z: float64

    @ext
    @dataclass
    class Transform(IdlStruct, typename="geometry_msgs::msg::Transform"):
        translation: Vector3
        rotation: Quaternion

    @ext
    @dataclass
    class TransformStamped(IdlStruct, typename="geometry_msgs::msg::TransformStamped"):
        header: Header
        child_frame_id: str
        transform: Transform

    @ext
    @dataclass
    class TFMessage(IdlStruct, typename="tf2_msgs::msg::TFMessage"):
        transforms: sequence[TransformStamped]

    @ext
    @dataclass
    class NamedPose(IdlStruct, typename="motion_capture_tracking_interfaces::msg::NamedPose"):
        name: str
        pose: Pose

    @ext
    @dataclass
    class NamedPoseArray(IdlStruct, typename="motion_capture_tracking_interfaces::msg::NamedPoseArray"):
        header: Header
        poses: sequence[NamedPose]

    @ext
    @dataclass
    class LogDataGeneric(IdlStruct, typename="crazyflie_interfaces::msg::LogDataGeneric"):
        header: Header
        timestamp: uint32
        values: sequence[float32]

    return locals()


def main():
    out = []
    q = lambda T: T["Quaternion"](0.0, 0.0, 0.6, 0.8)
    # Bag A: one PoseStamped per (extensibility, endianness), k = 0..3, 10 ms apart.
    variants = [(final, Endianness.Little), (final, Endianness.Big), (appendable, Endianness.Little), (appendable, Endianness.Big)]
    for k, (ext, endianness) in enumerate(variants):
        T = message_types(ext)
        m = T["PoseStamped"](T["Header"](T["Time"](SEC, 10_000_000 * k), "wor"), T["Pose"](T["Point"](float(k), -0.5 * k, 0.25), q(T)))
        out.append({"bag": "a", "topic": "/cf1/pose", "schema": "geometry_msgs/msg/PoseStamped", "hex": m.serialize(endianness=endianness, use_version_2=True).hex()})
    # Bag B, appendable little-endian: /tf with two children, motion capture with two bodies,
    # a custom log topic; k = 0..4, 10 ms apart.
    T = message_types(appendable)
    for k in range(5):
        header = T["Header"](T["Time"](SEC, 10_000_000 * k), "world")
        transforms = [
            T["TransformStamped"](header, "cf5", T["Transform"](T["Vector3"](9.0, 9.0, 9.0), q(T))),
            T["TransformStamped"](header, "cf1", T["Transform"](T["Vector3"](0.1 * k, 1.0, 0.5), q(T))),
        ]
        poses = [
            T["NamedPose"]("wand", T["Pose"](T["Point"](0.0, 0.0, 0.0), q(T))),
            T["NamedPose"]("cf1", T["Pose"](T["Point"](0.1 * k + 0.01, 1.0, 0.5), q(T))),
        ]
        log = T["LogDataGeneric"](header, 2000 + 10 * k, [0.1 * k, 1.0, 0.5])
        for topic, schema, m in [
            ("/tf", "tf2_msgs/msg/TFMessage", T["TFMessage"](transforms)),
            ("/poses", "motion_capture_tracking_interfaces/msg/NamedPoseArray", T["NamedPoseArray"](header, poses)),
            ("/cf1/targets", "crazyflie_interfaces/msg/LogDataGeneric", log),
        ]:
            out.append({"bag": "b", "topic": topic, "schema": schema, "hex": m.serialize(endianness=Endianness.Little, use_version_2=True).hex()})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
