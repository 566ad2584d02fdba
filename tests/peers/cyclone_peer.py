"""Cyclone DDS peer for tests/node_interop.rs: a second DDS vendor (PyPI `cyclonedds`, which
bundles Eclipse Cyclone DDS's C library) reading `hsfm node`'s outputs with no ROS 2 at all.

  cyclone_peer.py listen --cameras cam0,cam1 [--timeout S] [--domain N]

The ROS 2 message types are defined here as Cyclone IDL dataclasses under their ROS 2 DDS names
(`geometry_msgs::msg::dds_::PoseArray_`, ...), fields in `.msg` order, on the ROS 2 wire topics
(`rt/hsfm/cameras`, `rt/tf`, ...). It

1. creates reliable readers (XCDR1, the encoding ROS 2 vendors send) for PoseArray
   (`rt/hsfm/cameras`), PointCloud2 (`rt/hsfm/points`), CameraInfo (`rt/hsfm/<cam>/camera_info`),
   MarkerArray (`rt/hsfm/body_meshes`), DiagnosticArray (`rt/diagnostics`) and TFMessage
   (`rt/tf`);
2. prints READY on stdout once every reader has matched a writer;
3. takes samples until each stream has delivered at least one, `/tf` has named every camera's
   optical frame, and at least one PoseArray with one pose per camera arrived (or --timeout,
   or a line `stop` on stdin), then prints one JSON object: per stream the count and a digest
   of the last sample; the `/tf` child frames seen.

Diagnostics go to stderr.
"""

import argparse
import json
import sys
import threading
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint32
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


def log(*a):
    print("cyclone_peer:", *a, file=sys.stderr, flush=True)


# builtin_interfaces, std_msgs


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class ColorRGBA(IdlStruct, typename="std_msgs::msg::dds_::ColorRGBA_"):
    r: float32
    g: float32
    b: float32
    a: float32


# geometry_msgs


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseArray(IdlStruct, typename="geometry_msgs::msg::dds_::PoseArray_"):
    header: Header
    poses: sequence[Pose]


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


# sensor_msgs


@dataclass
class PointField(IdlStruct, typename="sensor_msgs::msg::dds_::PointField_"):
    name: str
    offset: uint32
    datatype: uint8
    count: uint32


@dataclass
class PointCloud2(IdlStruct, typename="sensor_msgs::msg::dds_::PointCloud2_"):
    header: Header
    height: uint32
    width: uint32
    fields: sequence[PointField]
    is_bigendian: bool
    point_step: uint32
    row_step: uint32
    data: sequence[uint8]
    is_dense: bool


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: uint32
    y_offset: uint32
    height: uint32
    width: uint32
    do_rectify: bool


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header
    height: uint32
    width: uint32
    distortion_model: str
    d: sequence[float64]
    k: array[float64, 9]
    r: array[float64, 9]
    p: array[float64, 12]
    binning_x: uint32
    binning_y: uint32
    roi: RegionOfInterest


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header
    format: str
    data: sequence[uint8]


# visualization_msgs


@dataclass
class UVCoordinate(IdlStruct, typename="visualization_msgs::msg::dds_::UVCoordinate_"):
    u: float32
    v: float32


@dataclass
class MeshFile(IdlStruct, typename="visualization_msgs::msg::dds_::MeshFile_"):
    filename: str
    data: sequence[uint8]


@dataclass
class Marker(IdlStruct, typename="visualization_msgs::msg::dds_::Marker_"):
    header: Header
    ns: str
    id: int32
    type: int32
    action: int32
    pose: Pose
    scale: Vector3
    color: ColorRGBA
    lifetime: Duration
    frame_locked: bool
    points: sequence[Point]
    colors: sequence[ColorRGBA]
    texture_resource: str
    texture: CompressedImage
    uv_coordinates: sequence[UVCoordinate]
    text: str
    mesh_resource: str
    mesh_file: MeshFile
    mesh_use_embedded_materials: bool


@dataclass
class MarkerArray(IdlStruct, typename="visualization_msgs::msg::dds_::MarkerArray_"):
    markers: sequence[Marker]


# diagnostic_msgs


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: sequence[DiagnosticStatus]


def stamp_ns(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def digest(msg):
    if isinstance(msg, PoseArray):
        return {
            "stamp_ns": stamp_ns(msg.header),
            "frame_id": msg.header.frame_id,
            "positions": [[p.position.x, p.position.y, p.position.z] for p in msg.poses],
        }
    if isinstance(msg, PointCloud2):
        return {
            "frame_id": msg.header.frame_id,
            "width": msg.width,
            "height": msg.height,
            "point_step": msg.point_step,
            "fields": [f.name for f in msg.fields],
            "data_len": len(msg.data),
        }
    if isinstance(msg, CameraInfo):
        return {"frame_id": msg.header.frame_id, "k": list(msg.k), "width": msg.width}
    if isinstance(msg, MarkerArray):
        return {
            "markers": [
                {"id": m.id, "type": m.type, "action": m.action, "points": len(m.points)}
                for m in msg.markers
            ]
        }
    if isinstance(msg, DiagnosticArray):
        return {
            "stamp_ns": stamp_ns(msg.header),
            "status": [
                {
                    "name": s.name,
                    "level": int(s.level),
                    "message": s.message,
                    "values": {kv.key: kv.value for kv in s.values},
                }
                for s in msg.status
            ],
        }
    if isinstance(msg, TFMessage):
        return {
            "transforms": [
                {
                    "parent": t.header.frame_id,
                    "child": t.child_frame_id,
                    "translation": [
                        t.transform.translation.x,
                        t.transform.translation.y,
                        t.transform.translation.z,
                    ],
                }
                for t in msg.transforms
            ]
        }
    return {}


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("listen")
    p.add_argument("--cameras", required=True)
    p.add_argument("--timeout", type=float, default=120.0)
    p.add_argument("--domain", type=int, default=0)
    args = ap.parse_args()
    cameras = [c for c in args.cameras.split(",") if c]

    dp = DomainParticipant(args.domain)
    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(100),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
    streams = {
        "/hsfm/cameras": PoseArray,
        "/hsfm/points": PointCloud2,
        "/hsfm/body_meshes": MarkerArray,
        "/diagnostics": DiagnosticArray,
        "/tf": TFMessage,
    }
    for c in cameras:
        streams[f"/hsfm/{c}/camera_info"] = CameraInfo
    readers = {}
    for topic, ty in streams.items():
        t = Topic(dp, "rt" + topic, ty, qos=qos)
        readers[topic] = DataReader(dp, t, qos=qos)
    received = {t: {"count": 0, "last": None} for t in streams}
    tf_children = set()
    tf_parents = set()

    stop = threading.Event()

    def watch_stdin():
        for line in sys.stdin:
            if line.strip() == "stop":
                break
        stop.set()

    threading.Thread(target=watch_stdin, daemon=True).start()
    started = time.monotonic()

    def expired():
        return time.monotonic() - started > args.timeout

    ready = False
    while not stop.is_set() and not expired():
        if all(len(r.get_matched_publications()) > 0 for r in readers.values()):
            ready = True
            break
        time.sleep(0.05)
    if ready:
        log(f"every reader matched after {time.monotonic() - started:.2f} s")
        print("READY", flush=True)
    else:
        log("readers not matched before timeout or stop")

    errors = []
    want_frames = {f"{c}_optical_frame" for c in cameras}

    def complete():
        if any(r["count"] == 0 for r in received.values()):
            return False
        if not want_frames <= tf_children:
            return False
        last = received["/hsfm/cameras"]["last"]
        return last is not None and len(last["positions"]) == len(cameras)

    done = False
    while ready and not stop.is_set() and not expired():
        for topic, reader in readers.items():
            try:
                samples = reader.take(N=100)
            except Exception as e:  # noqa: BLE001 - reported to the test
                if len(errors) < 10:
                    errors.append(f"{topic}: {e!r}")
                continue
            for s in samples:
                r = received[topic]
                r["count"] += 1
                r["last"] = digest(s)
                if topic == "/tf":
                    for tr in s.transforms:
                        tf_children.add(tr.child_frame_id)
                        tf_parents.add(tr.header.frame_id)
        if complete():
            done = True
            break
        time.sleep(0.02)

    out = {
        "ready": ready,
        "complete": done,
        "timed_out": expired(),
        "received": received,
        "tf_children": sorted(tf_children),
        "tf_parents": sorted(tf_parents),
        "errors": errors,
    }
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
