"""Bag peers for tests/peer_bags.rs: PyPI `rosbags` and `mcap` + `mcap-ros2-support`.

  bag_peer.py rosbags BAG.mcap     decode every message with rosbags (types from the bag's own
                                   schemas), re-serialize it with rosbags' CDR serializer, and
                                   print JSON: per message topic, type, times, the decoded
                                   message, the re-serialized bytes (hex), and for PointCloud2
                                   the points unpacked with NumPy from the decoded fields
  bag_peer.py mcap BAG.mcap        decode every message with mcap-ros2-support, print JSON
  bag_peer.py check-std BAG.mcap   compare each standard type in the bag's schemas with the
                                   rosbags ROS 2 Kilted type store; print the mismatches
  bag_peer.py write DIR MSGDIR     write a rosbag2 MCAP bag with rosbags (our .msg files from
                                   MSGDIR registered with its type system) holding
                                   HumanObservations and PairPointmap messages; print as JSON
                                   what was written
  bag_peer.py rewrite SRC DIR MSGDIR
                                   re-record every message of the bag SRC with rosbags into a
                                   rosbag2 MCAP bag in DIR: each message deserialized by rosbags
                                   (our hsfm_msgs .msg files from MSGDIR registered, the standard
                                   types from its Kilted store), serialized again by it and
                                   written by its rosbag2 writer; print the bag and the messages
                                   per topic as JSON
"""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np


def plain(v):
    """A decoded message as JSON-able data: objects to dicts, arrays and bytes to lists."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (bytes, bytearray, memoryview)):
        return list(bytes(v))
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, (bool, int, float, str)) or v is None:
        return v
    if isinstance(v, np.generic):
        return v.item()
    if dataclasses.is_dataclass(v):
        # rosbags' classes also carry the constants (UPPER_CASE; ROS 2 field names are lower
        # case) and __msgtype__.
        return {
            f.name: plain(getattr(v, f.name))
            for f in dataclasses.fields(v)
            if f.name != "__msgtype__" and not f.name.isupper()
        }
    if hasattr(v, "__slots__"):
        return {k: plain(getattr(v, k)) for k in v.__slots__}
    raise TypeError(f"cannot convert {type(v)}")


DTYPES = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}


def cloud_points(msg):
    """Unpacks a PointCloud2 with NumPy from its own field descriptions."""
    names = [f.name for f in msg.fields]
    dtype = np.dtype(
        {
            "names": names,
            "formats": [DTYPES[f.datatype] for f in msg.fields],
            "offsets": [f.offset for f in msg.fields],
            "itemsize": msg.point_step,
        }
    )
    data = np.frombuffer(bytes(msg.data), dtype=dtype, count=msg.width * msg.height)
    return {n: data[n].tolist() for n in names}


def read_rosbags(path):
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([Path(path)]) as reader:
        for conn, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            again = reader.typestore.serialize_cdr(msg, conn.msgtype)
            item = {
                "topic": conn.topic,
                "type": conn.msgtype,
                "log_time": timestamp,
                "msg": plain(msg),
                "cdr": bytes(again).hex(),
            }
            if conn.topic == "/hsfm/points":
                item["points"] = cloud_points(msg)
            out.append(item)
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    return {
        "messages": out,
        "qos": {t: [str(q.reliability.name) + "/" + str(q.durability.name) + "/" + str(q.depth) for q in v] for t, v in qos.items()},
    }


def read_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            item = {
                "topic": channel.topic,
                "type": schema.name,
                "log_time": message.log_time,
                "publish_time": message.publish_time,
                "msg": plain(decoded),
            }
            if channel.topic == "/hsfm/points":
                item["points"] = cloud_points(decoded)
            out.append(item)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return {"profile": header.profile, "messages": out, "metadata": metadata}


def check_std(path):
    """Our standard .msg copies against rosbags' Kilted store: fields, types and order."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    problems = []
    checked = set()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    sep = "=" * 80 + "\n"
    for schema in summary.schemas.values():
        text = schema.data.decode()
        sections = text.split(sep)
        named = [(schema.name, sections[0])]
        for sec in sections[1:]:
            hdr, body = sec.split("\n", 1)
            pkg, name = hdr.removeprefix("MSG: ").strip().split("/")
            named.append((f"{pkg}/msg/{name}", body))
        for name, body in named:
            if name.startswith("hsfm_msgs/") or name in checked:
                continue
            checked.add(name)
            ours = get_types_from_msg(body, name)[name]
            theirs = store.fielddefs.get(name)
            if theirs is None:
                problems.append(f"{name}: not in the rosbags Kilted store")
            elif ours[1] != theirs[1]:
                problems.append(f"{name}: fields {ours[1]} != Kilted {theirs[1]}")
            elif [(c[0], c[1], c[2]) for c in ours[0]] != [(c[0], c[1], c[2]) for c in theirs[0]]:
                problems.append(f"{name}: constants {ours[0]} != Kilted {theirs[0]}")
    return {"checked": sorted(checked), "problems": problems}


def write(out_dir, msg_dir):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    types = {}
    for name in ("PersonObservation", "HumanObservations", "PairPointmap"):
        text = (Path(msg_dir) / f"{name}.msg").read_text()
        types.update(get_types_from_msg(text, f"hsfm_msgs/msg/{name}"))
    store.register(types)
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Person = store.types["hsfm_msgs/msg/PersonObservation"]
    Human = store.types["hsfm_msgs/msg/HumanObservations"]
    Pair = store.types["hsfm_msgs/msg/PairPointmap"]

    rng = np.random.default_rng(7)
    written = []
    writer = Writer(out_dir, version=9, storage_plugin=StoragePlugin.MCAP)
    # Storage compression: zstd chunks inside the MCAP file.
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        c_kp = writer.add_connection("/cam1/keypoints", Human.__msgtype__, typestore=store)
        c_pm = writer.add_connection("/cam1/pointmaps", Pair.__msgtype__, typestore=store)
        for i in range(3):
            stamp = 1_700_000_000 * 10**9 + i * 100_000_000
            header = Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="cam1_optical")
            people = []
            for pid, k, fmt in ((4, 133, "coco_wholebody_133"), (9, 17, "coco_17")):
                kps = rng.uniform(0, 300, size=(k, 3)).astype(np.float32)
                kps[:, 2] = rng.uniform(0, 1, size=k)
                has = pid == 4
                people.append(
                    Person(
                        person_id=pid + i,
                        bbox=np.array([10, 20, 110, 290], dtype=np.float32) + i,
                        score=np.float32(0.5 + 0.1 * i),
                        keypoint_format=fmt,
                        keypoints=kps.reshape(-1),
                        has_body_init=has,
                        global_orient=np.array([0.1, -0.2, 0.3], dtype=np.float32),
                        body_pose=(rng.normal(size=63).astype(np.float32) if has else np.zeros(0, np.float32)),
                        hand_pose=np.zeros(0, np.float32),
                        betas=(rng.normal(size=10).astype(np.float32) if has else np.zeros(0, np.float32)),
                    )
                )
            kp = Human(header=header, camera_id="cam1", width=640, height=360, people=people)
            writer.write(c_kp, stamp + 1000, store.serialize_cdr(kp, Human.__msgtype__))
            written.append({"topic": "/cam1/keypoints", "log_time": stamp + 1000, "msg": plain(kp)})
            w, h = 6, 4
            pm = Pair(
                header=header,
                camera_i="cam1",
                camera_j="cam2",
                width=w,
                height=h,
                crop=np.array([0.8, 0.8, 0.0, 16.0], dtype=np.float32),
                pts_i=rng.normal(size=w * h * 3).astype(np.float32),
                pts_j=rng.normal(size=w * h * 3).astype(np.float32),
                conf_i=rng.uniform(1, 5, size=w * h).astype(np.float32),
                conf_j=rng.uniform(1, 5, size=w * h).astype(np.float32),
            )
            writer.write(c_pm, stamp + 2000, store.serialize_cdr(pm, Pair.__msgtype__))
            written.append({"topic": "/cam1/pointmaps", "log_time": stamp + 2000, "msg": plain(pm)})
    return {"bag": str(Path(out_dir) / (Path(out_dir).name + ".mcap")), "messages": written}


def hsfm_typestore(msg_dir):
    """The rosbags Kilted type store with every hsfm_msgs .msg file of MSGDIR registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    types = {}
    for path in sorted(Path(msg_dir).glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"hsfm_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def rewrite(src, out_dir, msg_dir):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    store = hsfm_typestore(msg_dir)
    counts = {}
    writer = Writer(out_dir, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with AnyReader([Path(src)]) as reader, writer:
        out = {}
        for conn in sorted(reader.connections, key=lambda c: c.topic):
            out[conn.id] = writer.add_connection(conn.topic, conn.msgtype, typestore=store)
        for conn, timestamp, raw in reader.messages():
            # Decoded and encoded by rosbags' own CDR code, with the type store built from
            # our .msg files (not the bag's schemas).
            msg = store.deserialize_cdr(raw, conn.msgtype)
            writer.write(out[conn.id], timestamp, store.serialize_cdr(msg, conn.msgtype))
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return {"bag": str(Path(out_dir) / (Path(out_dir).name + ".mcap")), "counts": counts}


def main():
    cmd = sys.argv[1]
    if cmd == "rosbags":
        result = read_rosbags(sys.argv[2])
    elif cmd == "mcap":
        result = read_mcap(sys.argv[2])
    elif cmd == "check-std":
        result = check_std(sys.argv[2])
    elif cmd == "write":
        result = write(sys.argv[2], sys.argv[3])
    elif cmd == "rewrite":
        result = rewrite(sys.argv[2], sys.argv[3], sys.argv[4])
    else:
        raise SystemExit(f"unknown command {cmd}")
    json.dump(result, sys.stdout)


if __name__ == "__main__":
    main()
