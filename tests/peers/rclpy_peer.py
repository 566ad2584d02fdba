"""ROS 2 peer for tests/node_interop.rs: a real rclpy node (PyPI ROS 2 Kilted wheels, Fast DDS)
looking at `hsfm node`.

  rclpy_peer.py listen --node /hsfm --cameras cam0,cam1 [--ns /NS] [--timeout S] [--param NAME ...]
                      [--publish-image TOPIC]

1. subscribes (reliable, keep last 10, below the namespace --ns) to /hsfm/cameras (PoseArray), /hsfm/points
   (PointCloud2), /hsfm/<cam>/camera_info (CameraInfo), /hsfm/body_meshes (MarkerArray) and
   /diagnostics (DiagnosticArray);
2. waits until the node is in the graph and every one of those topics has a publisher, then
   prints the line READY on stdout (always the first line: messages received before it are
   printed right after it);
3. reads the --param parameters through the node's parameter service;
   and, with --publish-image TOPIC, publishes a small sensor_msgs/Image into the node (five times);
4. prints `DIAG <stamp_ns>` on stdout for every /diagnostics message and, with --stream,
   `MSG <topic> <json digest>` for every /diagnostics, /hsfm/cameras and /hsfm/body_meshes
   message (mesh digests carry each marker's vertex centroid);
5. keeps receiving until its standard input closes (or a line `stop` arrives, or --timeout),
   then prints one JSON object on stdout: what arrived per topic (counts, stamps, a digest of
   the first and last message), the graph as rclpy sees it (nodes, topics and types, the
   node's publishers), and the parameters read.

Diagnostics go to stderr.
"""

import argparse
import json
import sys
import threading
import time

import rclpy
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from visualization_msgs.msg import MarkerArray


def log(*a):
    print("rclpy_peer:", *a, file=sys.stderr, flush=True)


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def digest(msg):
    """A small JSON summary of a message."""
    if isinstance(msg, PoseArray):
        return {
            "stamp_ns": stamp_ns(msg.header),
            "frame_id": msg.header.frame_id,
            "positions": [[p.position.x, p.position.y, p.position.z] for p in msg.poses],
            "orientations": [
                [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                for p in msg.poses
            ],
        }
    if isinstance(msg, PointCloud2):
        return {
            "stamp_ns": stamp_ns(msg.header),
            "frame_id": msg.header.frame_id,
            "width": msg.width,
            "height": msg.height,
            "point_step": msg.point_step,
            "fields": [f.name for f in msg.fields],
            "data_len": len(msg.data),
        }
    if isinstance(msg, CameraInfo):
        return {
            "stamp_ns": stamp_ns(msg.header),
            "frame_id": msg.header.frame_id,
            "width": msg.width,
            "height": msg.height,
            "k": list(msg.k),
        }
    if isinstance(msg, MarkerArray):
        def centroid(m):
            n = max(len(m.points), 1)
            return [
                sum(p.x for p in m.points) / n,
                sum(p.y for p in m.points) / n,
                sum(p.z for p in m.points) / n,
            ]

        d = {
            "markers": [
                {
                    "id": m.id,
                    "ns": m.ns,
                    "type": m.type,
                    "action": m.action,
                    "frame_id": m.header.frame_id,
                    "points": len(m.points),
                    "centroid": centroid(m),
                }
                for m in msg.markers
            ]
        }
        if msg.markers:
            d["stamp_ns"] = stamp_ns(msg.markers[0].header)
        return d
    if isinstance(msg, DiagnosticArray):
        return {
            "stamp_ns": stamp_ns(msg.header),
            "status": [
                {
                    "name": s.name,
                    "level": int.from_bytes(s.level, "little")
                    if isinstance(s.level, bytes)
                    else int(s.level),
                    "message": s.message,
                    "values": {kv.key: kv.value for kv in s.values},
                }
                for s in msg.status
            ],
        }
    return {}


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("listen")
    p.add_argument("--node", default="/hsfm")
    p.add_argument("--ns", default="/", help="the namespace the node's outputs are in")
    p.add_argument("--cameras", required=True)
    p.add_argument("--timeout", type=float, default=120.0)
    p.add_argument("--param", action="append", default=[])
    p.add_argument("--stream", action="store_true", help="print MSG lines (see above)")
    p.add_argument(
        "--publish-image",
        default=None,
        help="after READY, publish a 2x2 rgb8 sensor_msgs/Image (stamp 1 s) five times on this topic",
    )
    args = ap.parse_args()

    cameras = [c for c in args.cameras.split(",") if c]
    ns, _, name = args.node.rpartition("/")
    ns = ns or "/"

    rclpy.init()
    node = Node("hsfm_test_peer")
    qos = QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        history=HistoryPolicy.KEEP_LAST,
        depth=10,
        durability=DurabilityPolicy.VOLATILE,
    )
    pre = "" if args.ns == "/" else args.ns.rstrip("/")
    streams = {
        f"{pre}/hsfm/cameras": PoseArray,
        f"{pre}/hsfm/points": PointCloud2,
        f"{pre}/hsfm/body_meshes": MarkerArray,
        f"{pre}/diagnostics": DiagnosticArray,
    }
    for c in cameras:
        streams[f"{pre}/hsfm/{c}/camera_info"] = CameraInfo
    received = {t: {"count": 0, "stamps": [], "first": None, "last": None} for t in streams}

    # READY is always the first stdout line (the tests wait for it): a message that arrives
    # while the graph is still being discovered (the node's 1 Hz /diagnostics usually matches
    # first) is held and printed right after READY, not before it and not dropped.
    held = []
    ready_printed = False

    def emit(line):
        if ready_printed:
            print(line, flush=True)
        else:
            held.append(line)

    def callback(topic):
        def on(msg):
            r = received[topic]
            r["count"] += 1
            d = digest(msg)
            if "stamp_ns" in d:
                r["stamps"].append(d["stamp_ns"])
                if topic == f"{pre}/diagnostics":
                    emit(f"DIAG {d['stamp_ns']}")
            if args.stream and topic in (
                f"{pre}/diagnostics",
                f"{pre}/hsfm/cameras",
                f"{pre}/hsfm/body_meshes",
            ):
                emit(f"MSG {topic} {json.dumps(d)}")
            if r["first"] is None:
                r["first"] = d
            r["last"] = d

        return on

    subs = [node.create_subscription(t, topic, callback(topic), qos) for topic, t in streams.items()]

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

    # 1. the node and every topic in the graph.
    ready = False
    while not stop.is_set() and not expired():
        rclpy.spin_once(node, timeout_sec=0.05)
        nodes = node.get_node_names_and_namespaces()
        have_node = (name, ns) in nodes
        missing = [t for t in streams if node.count_publishers(t) == 0]
        if have_node and not missing:
            ready = True
            break
    if ready:
        log(f"graph ready after {time.monotonic() - started:.2f} s")
        print("READY", flush=True)
    else:
        log("graph not ready before timeout or stop")
    ready_printed = True
    for line in held:
        print(line, flush=True)
    held.clear()

    # 2. parameters through the parameter service.
    params = {}
    param_error = None
    if args.param and ready:
        client = AsyncParameterClient(node, args.node)
        if not client.wait_for_services(timeout_sec=10.0):
            param_error = "parameter services not available within 10 s"
        else:
            future = client.get_parameters(args.param)
            rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
            if not future.done():
                param_error = "get_parameters did not answer within 10 s"
            else:
                result = future.result()
                from rclpy.parameter import parameter_value_to_python

                for pname, value in zip(args.param, result.values):
                    params[pname] = {
                        "type": int(value.type),
                        "value": parameter_value_to_python(value),
                    }
        listed = client.list_parameters([], 10)
        rclpy.spin_until_future_complete(node, listed, timeout_sec=10.0)
        if listed.done():
            params["__list__"] = sorted(listed.result().result.names)

    # 2b. the other direction: an rclpy publisher into the node.
    image_published = False
    if args.publish_image and ready:
        pub = node.create_publisher(Image, args.publish_image, qos)
        until = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < until:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() > 0:
            img = Image()
            img.header.stamp.sec = 1
            img.header.frame_id = "cam0_optical_frame"
            img.height, img.width, img.encoding, img.step = 2, 2, "rgb8", 6
            img.data = bytes(range(12))
            # Discovery is not symmetric: our side may match before the node's reader has
            # matched us, so send a few copies (the node counts every one it receives).
            for _ in range(5):
                pub.publish(img)
                t = time.monotonic() + 0.1
                while time.monotonic() < t:
                    rclpy.spin_once(node, timeout_sec=0.02)
            image_published = True
            log(f"published an Image on {args.publish_image}")

    # 3. keep receiving until told to stop.
    while not stop.is_set() and not expired():
        rclpy.spin_once(node, timeout_sec=0.05)

    topics = {t: types for t, types in node.get_topic_names_and_types()}
    try:
        by_node = {
            t: types for t, types in node.get_publisher_names_and_types_by_node(name, ns)
        }
    except Exception as e:  # noqa: BLE001 - reported to the test
        by_node = {"__error__": [str(e)]}
    out = {
        "ready": ready,
        "timed_out": expired(),
        "received": received,
        "nodes": [[n, s] for n, s in node.get_node_names_and_namespaces()],
        "topics": topics,
        "publishers_by_node": by_node,
        "params": params,
        "param_error": param_error,
        "image_published": image_published,
    }
    print(json.dumps(out), flush=True)
    for s in subs:
        node.destroy_subscription(s)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
