"""ROS 2 bags (a bag folder with ``metadata.yaml``, a ``.db3`` or an ``.mcap`` file), read with rosbags.

Messages read:

- ``sensor_msgs/msg/Imu``: ``angular_velocity`` (rad/s), ``linear_acceleration`` (m/s², specific
  force: REP-145's +9.81 up at rest), and ``orientation`` as the reference where the message sets
  it (``orientation_covariance[0]`` is not −1 and the quaternion is not zero), named after its topic;
  a bag with several Imu topics: the one with the most messages, or ``imu=N`` (the topics sorted);
- ``sensor_msgs/msg/MagneticField``: ``magnetic_field`` in tesla × 1e6 = µT (the topic with the most
  messages), held at each IMU sample.

Frames (REP-103): the body is FLU and the world ENU; both are turned here into FRD and NED
(``y`` and ``z`` negated in the body; the world's x/y swapped and z flipped). A ``frame_id``
ending in ``_ned`` (REP-103's suffix for the aerospace convention) is taken as FRD/NED already.
Times are the messages' ``header.stamp`` (the sensor's clock), else the bag's receive time.
A ROS orientation is taken as relative to magnetic north (as an IMU's own fusion gives it).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

from .. import rotation as rot
from ..errors import FormatError, UserError
from ..samples import ImuData
from . import streams

MCAP_MAGIC = b"\x89MCAP"
SQLITE_MAGIC = b"SQLite format 3\x00"
IMU, MAG = "sensor_msgs/msg/Imu", "sensor_msgs/msg/MagneticField"
FLU_TO_FRD = rot.axis_remap_matrix("+x-y-z")


def looks_like_bag(path: Path) -> bool:
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    with open(path, "rb") as f:
        head = f.read(16)
    return head.startswith(MCAP_MAGIC) or (head == SQLITE_MAGIC and path.suffix.lower() == ".db3")


def _cdr(raw: bytes | memoryview, count: int) -> tuple[float, str, tuple[float, ...]] | None:
    """(stamp s, frame_id, values) of a ROS 2 CDR message laid out as a ``std_msgs/Header`` then
    ``count`` float64 (Imu: 37, MagneticField: 12), or None when ``raw`` is not that. Read in place:
    30 times faster than building the message objects, the same numbers (the tests hold both)."""
    if len(raw) < 16 or raw[0] != 0 or raw[1] not in (0, 1):
        return None
    e = "<" if raw[1] == 1 else ">"
    sec, nsec, n = struct.unpack_from(e + "iII", raw, 4)
    off = 12 + n
    off += -off % 8  # float64 aligned to 8 from the start of the body (after the 4-byte encapsulation)
    if n > len(raw) or 4 + off + 8 * count != len(raw):
        return None
    frame = bytes(raw[16 : 16 + n]).rstrip(b"\0").decode("utf-8", "replace")
    return sec + nsec * 1e-9, frame, struct.unpack_from(f"{e}{count}d", raw, 4 + off)


def _fields(msg: Any, is_imu: bool) -> tuple[float, str, tuple[float, ...]]:
    """What :func:`_cdr` gives, from a deserialised message."""
    s = msg.header.stamp
    t = float(s.sec) + float(s.nanosec) * 1e-9
    if is_imu:
        o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        v = (
            o.x,
            o.y,
            o.z,
            o.w,
            *msg.orientation_covariance,
            w.x,
            w.y,
            w.z,
            *msg.angular_velocity_covariance,
            a.x,
            a.y,
            a.z,
            *msg.linear_acceleration_covariance,
        )
    else:
        f = msg.magnetic_field
        v = (f.x, f.y, f.z, *msg.magnetic_field_covariance)
    return t, str(msg.header.frame_id), v


def read_bag(path: str | Path, imu: int | None = None) -> ImuData:
    path = Path(path)
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise UserError(f"{path}: reading ROS 2 bags needs rosbags: pip install rosbags") from None
    warnings: list[str] = []
    imu_rows, mag_rows = [], []
    ned = False
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            counts: dict[tuple[str, str], int] = {}
            for c in reader.connections:
                if c.msgtype in (IMU, MAG):
                    counts[(c.msgtype, c.topic)] = counts.get((c.msgtype, c.topic), 0) + int(c.msgcount or 0)
            imu_topics = sorted(t for (k, t) in counts if k == IMU)
            if not imu_topics:
                raise FormatError(f"{path}: no {IMU} topic in the bag")
            if imu is None:
                topic = max(imu_topics, key=lambda t: counts[(IMU, t)])
            elif 0 <= imu < len(imu_topics):
                topic = imu_topics[imu]
            else:
                raise UserError(
                    f"{path}: no IMU {imu}: the bag's Imu topics are "
                    + ", ".join(f"{k}: {t}" for k, t in enumerate(imu_topics))
                )
            mag_topics = sorted((t for (k, t) in counts if k == MAG), key=lambda t: -counts[(MAG, t)])
            wanted = {topic} | set(mag_topics[:1])
            conns = [c for c in reader.connections if c.topic in wanted and c.msgtype in (IMU, MAG)]
            bad = 0
            for conn, bag_ns, raw in reader.messages(connections=conns):
                is_imu = conn.msgtype == IMU
                got = _cdr(raw, 37 if is_imu else 12)
                if got is None:  # not the plain layout: the general decoder
                    try:
                        got = _fields(reader.deserialize(raw, conn.msgtype), is_imu)
                    except Exception:  # a message whose bytes do not decode: counted, skipped
                        bad += 1
                        continue
                t, frame, v = got
                t = t if t > 0 else bag_ns * 1e-9
                if is_imu:
                    ned = ned or frame.endswith("_ned")
                    has_q = v[4] != -1 and any(v[0:4])
                    imu_rows.append((t, *v[13:16], *v[25:28], *((v[3], v[0], v[1], v[2]) if has_q else (np.nan,) * 4)))
                    if len(imu_rows) > streams.MAX_ROWS:
                        warnings.append(f"{path}: more than {streams.MAX_ROWS} IMU messages; the first are read")
                        break
                else:
                    mag_rows.append((t, *v[0:3]))
            if bad:
                warnings.append(f"{path}: {bad} messages could not be decoded and were skipped")
    except (FormatError, UserError):
        raise
    except Exception as e:  # rosbags' reader errors, sqlite3 / mcap damage, a bad metadata.yaml ...
        if not imu_rows:
            raise FormatError(f"{path}: not a readable ROS 2 bag ({e or type(e).__name__})") from None
        warnings.append(f"{path}: reading stopped at damage ({e or type(e).__name__}); the part before it is used")
    if not imu_rows:
        raise FormatError(f"{path}: no messages on the Imu topic")
    a = np.array(imu_rows, dtype=float)
    t, v, dropped = streams.ordered(a[:, 0], a[:, 1:])
    if dropped:
        warnings.append(f"{path}: {dropped} Imu messages without a usable or with a repeated stamp dropped")
    M = np.eye(3) if ned else FLU_TO_FRD
    gyr, acc, q = v[:, 0:3] @ M.T, v[:, 3:6] @ M.T, v[:, 6:10]
    ref = None
    good = np.all(np.isfinite(q), axis=1)
    if good.any():
        with np.errstate(all="ignore"):
            q = q / np.linalg.norm(q, axis=1, keepdims=True)
            ref = q if ned else rot.remap_attitude(rot.earth_frame_to_ned(q, "ENU"), M)
    mag = None
    if mag_rows:
        m = np.array(mag_rows, dtype=float)
        tm, mv, _ = streams.ordered(m[:, 0], m[:, 1:])
        mag = streams.hold(tm, mv * 1e6 @ M.T, t, max_age=1.0)
    meta = {
        "imu": topic,
        "imu_topics": imu_topics,
        "magnetometer": mag_topics[0] if mag_topics else None,
        "frames": "FRD/NED (frame_id *_ned)" if ned else "FLU/ENU (REP-103), turned into FRD/NED",
    }
    data = streams.assemble(
        path, "rosbag", t, gyr, acc, mag=mag, ref=ref, ref_name=f"{topic} orientation", warnings=warnings, meta=meta
    )
    data.meta["sample_rate"] = data.sample_rate
    return data
