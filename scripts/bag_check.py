"""ROS 2 bag round trip against the `rosbags` package (PyPI), run by scripts/bag_check.sh.

  write DIR BAG   write a rosbag2 (MCAP storage) from a stovsg recording folder DIR, on
                  realsense-ros's topics plus stovsg's ground-truth topics
  read DIR BAG    read a bag stovsg wrote, decode every message with rosbags and check each
                  against the recording folder DIR it came from

Both end with one line saying what was checked; any mismatch exits non-zero.
"""

import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image as PilImage
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
COLOR = "/camera/camera/color/image_raw"
INFO = "/camera/camera/color/camera_info"
DEPTH = "/camera/camera/aligned_depth_to_color/image_raw"
IDS = "/stovsg/instance_ids"
TRUTH = "/stovsg/truth"
REC = "/stovsg/recording"
CAMERA = "camera_color_optical_frame"


def load(folder):
    cam = json.loads((folder / "camera.json").read_text())
    inst = json.loads((folder / "instances.json").read_text())
    truth = json.loads((folder / "truth.json").read_text())
    return cam, inst, truth


def npy_ids(path):
    return np.load(path).astype(np.uint32)


def stamp_ns(t):
    return int(round(t * 1e9))


def write(folder, bag):
    cam, inst, truth = load(folder)
    m = TS.types
    Time = m["builtin_interfaces/msg/Time"]
    Header = m["std_msgs/msg/Header"]
    Image = m["sensor_msgs/msg/Image"]
    CameraInfo = m["sensor_msgs/msg/CameraInfo"]
    Roi = m["sensor_msgs/msg/RegionOfInterest"]
    String = m["std_msgs/msg/String"]
    Tf = m["tf2_msgs/msg/TFMessage"]
    Tfs = m["geometry_msgs/msg/TransformStamped"]
    Transform = m["geometry_msgs/msg/Transform"]
    Vector3 = m["geometry_msgs/msg/Vector3"]
    Quaternion = m["geometry_msgs/msg/Quaternion"]
    k = cam["intrinsics"]
    w, h = k["width"], k["height"]
    pose = cam["world_from_camera"]
    t, q = pose["translation"], pose["rotation"]

    def header(ns):
        return Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=CAMERA)

    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as wr:
        conns = {
            name: wr.add_connection(name, ty, typestore=TS)
            for name, ty in [
                (COLOR, Image.__msgtype__),
                (INFO, CameraInfo.__msgtype__),
                (DEPTH, Image.__msgtype__),
                (IDS, Image.__msgtype__),
                (TRUTH, String.__msgtype__),
                (REC, String.__msgtype__),
                ("/tf_static", Tf.__msgtype__),
            ]
        }

        def put(topic, ns, msg):
            wr.write(conns[topic], ns, TS.serialize_cdr(msg, msg.__msgtype__))

        tf = Tf(
            transforms=[
                Tfs(
                    header=Header(stamp=Time(sec=0, nanosec=0), frame_id="world"),
                    child_frame_id=CAMERA,
                    transform=Transform(
                        translation=Vector3(x=t[0], y=t[1], z=t[2]),
                        rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
                    ),
                )
            ]
        )
        put("/tf_static", 0, tf)
        info = {
            "format": "stovsg-bag/1",
            "source": cam["source"],
            "seed": cam["seed"],
            "noise": cam["noise"],
            "depth_range": cam["depth_range"],
            "time_origin_ns": 0,
            "instances": inst,
        }
        put(REC, 0, String(data=json.dumps(info)))
        if abs(cam["depth_unit"] - 0.001) > 1e-9:
            sys.exit(f"{folder}: depth_unit {cam['depth_unit']} is not 1 mm")
        by_frame = {t["frame"]: t for t in truth}
        for f in cam["frames"]:
            ns = stamp_ns(f["capture_time"])
            rgb = np.asarray(PilImage.open(folder / f["color"]).convert("RGB"), dtype=np.uint8)
            depth = np.asarray(PilImage.open(folder / f["depth"]), dtype=np.uint16)
            ids = npy_ids(folder / f["ids"]).astype(np.int32)
            # bgr8 for colour, as realsense-ros publishes when asked to; the reader converts.
            bgr = np.ascontiguousarray(rgb[:, :, ::-1])
            put(COLOR, ns, Image(header=header(ns), height=h, width=w, encoding="bgr8",
                                 is_bigendian=0, step=3 * w, data=bgr.reshape(-1)))
            put(INFO, ns, CameraInfo(
                header=header(ns), height=h, width=w, distortion_model="plumb_bob",
                d=np.zeros(5), k=np.array([k["fx"], 0, k["cx"], 0, k["fy"], k["cy"], 0, 0, 1.0]),
                r=np.eye(3).reshape(-1),
                p=np.array([k["fx"], 0, k["cx"], 0, 0, k["fy"], k["cy"], 0, 0, 0, 1.0, 0]),
                binning_x=0, binning_y=0,
                roi=Roi(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)))
            put(DEPTH, ns, Image(header=header(ns), height=h, width=w, encoding="16UC1",
                                 is_bigendian=0, step=2 * w,
                                 data=depth.astype("<u2").reshape(-1).view(np.uint8)))
            put(IDS, ns, Image(header=header(ns), height=h, width=w, encoding="32SC1",
                               is_bigendian=0, step=4 * w,
                               data=ids.astype("<i4").reshape(-1).view(np.uint8)))
            put(TRUTH, ns, String(data=json.dumps(by_frame[f["index"]])))
    print(f"rosbags wrote {bag}: {len(cam['frames'])} frames from {folder}")


def read(folder, bag):
    cam, inst, truth = load(folder)
    frames = {stamp_ns(f["capture_time"]): f for f in cam["frames"]}
    by_frame = {t["frame"]: t for t in truth}
    counts = {}
    with AnyReader([Path(bag)], default_typestore=TS) as r:
        for conn, ns, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            f = frames.get(ns)
            if conn.topic in (COLOR, DEPTH, IDS, INFO, TRUTH):
                if f is None:
                    sys.exit(f"{conn.topic}: a message at {ns} ns matches no frame of {folder}")
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec if conn.topic != TRUTH else ns
                if stamp != ns:
                    sys.exit(f"{conn.topic}: header stamp {stamp} != log time {ns}")
            if conn.topic == COLOR:
                want = np.asarray(PilImage.open(folder / f["color"]).convert("RGB"))
                got = msg.data.reshape(msg.height, msg.width, 3)
                assert msg.encoding == "rgb8" and np.array_equal(got, want), f"colour {f['index']}"
            elif conn.topic == DEPTH:
                want = np.asarray(PilImage.open(folder / f["depth"]), dtype=np.uint16)
                got = msg.data.view("<u2").reshape(msg.height, msg.width)
                assert msg.encoding == "16UC1" and np.array_equal(got, want), f"depth {f['index']}"
            elif conn.topic == IDS:
                want = npy_ids(folder / f["ids"])
                got = msg.data.view("<i4").reshape(msg.height, msg.width).astype(np.uint32)
                assert msg.encoding == "32SC1" and np.array_equal(got, want), f"ids {f['index']}"
            elif conn.topic == INFO:
                k = cam["intrinsics"]
                assert np.allclose(msg.k[[0, 4, 2, 5]], [k["fx"], k["fy"], k["cx"], k["cy"]])
                assert (msg.width, msg.height) == (k["width"], k["height"])
            elif conn.topic == TRUTH:
                t = json.loads(msg.data)
                assert t == by_frame[t["frame"]], f"truth {t['frame']}"
            elif conn.topic == REC:
                info = json.loads(msg.data)
                assert info["seed"] == cam["seed"] and info["instances"] == inst
            elif conn.topic == "/tf_static":
                (tr,) = msg.transforms
                p = cam["world_from_camera"]
                v, q = tr.transform.translation, tr.transform.rotation
                assert tr.child_frame_id == CAMERA and tr.header.frame_id == "world"
                assert np.allclose([v.x, v.y, v.z], p["translation"], atol=1e-6)
                assert np.allclose([q.x, q.y, q.z, q.w], p["rotation"], atol=1e-6)
    n = len(cam["frames"])
    for topic in (COLOR, DEPTH, IDS, INFO, TRUTH):
        if counts.get(topic) != n:
            sys.exit(f"{bag}: {counts.get(topic, 0)} messages on {topic}, expected {n}")
    for topic in (REC, "/tf_static"):
        if counts.get(topic) != 1:
            sys.exit(f"{bag}: {counts.get(topic, 0)} messages on {topic}, expected 1")
    total = sum(counts.values())
    print(f"rosbags decoded all {total} messages of {bag} ({len(counts)} topics), equal to {folder}")


if __name__ == "__main__":
    if len(sys.argv) != 4 or sys.argv[1] not in ("write", "read"):
        sys.exit(__doc__)
    {"write": write, "read": read}[sys.argv[1]](Path(sys.argv[2]), Path(sys.argv[3]))
