"""Tiny writers of flight logs from known motion (the simulator), for the readers' tests.

Each follows its format's documentation, not the reader under test: PX4 ULog ("ULog File Format",
PX4 docs: a 16-byte header, then messages ``uint16 size, uint8 type, payload``: F formats, P
parameters, A subscriptions, D data, little-endian, fields packed); ArduPilot DataFlash (messages
``0xA3 0x95 type payload``, described by FMT messages of 89 bytes; the text form one message a
line, ``NAME, v1, v2``); ROS 2 bags through rosbags' own writer, in REP-103's FLU/ENU frames.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from ahrs_viz import rotation as rot

# --------------------------------------------------------------------------- PX4 ULog

ULOG_TOPICS = {
    "sensor_combined": "uint64_t timestamp;float[3] gyro_rad;uint32_t gyro_integral_dt;"
    "int32_t accelerometer_timestamp_relative;float[3] accelerometer_m_s2;"
    "uint32_t accelerometer_integral_dt;",
    "vehicle_magnetometer": "uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float[3] magnetometer_ga;",
    "vehicle_attitude": "uint64_t timestamp;uint64_t timestamp_sample;float[4] q;",
    "vehicle_gps_position": "uint64_t timestamp;double latitude_deg;double longitude_deg;"
    "double altitude_ellipsoid_m;float vel_m_s;uint8_t fix_type;",
}


def _ulog_msg(kind: str, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), ord(kind)) + payload


def _key_value(key: str, value: bytes) -> bytes:
    k = key.encode()
    return struct.pack("<B", len(k)) + k + value


def write_ulog(
    path, data, *, params=None, truth_declination_deg=0.0, gps=None, swap_rows=True, attitude=True, magnetometer=True
):
    """``data`` (ImuData, body FRD) as a ULog. ``truth_declination_deg``: the reference is written in
    a true-north frame that far west of magnetic north (as PX4's is); ``gps``: (lat, lon, alt)
    written at 5 Hz with the data's speed; ``swap_rows``: some sensor rows written out of time order
    (the reader must sort by timestamp)."""
    t_us = np.round(np.asarray(data.t) * 1e6).astype(np.int64) + 1_000_000
    out = [b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", int(t_us[0]))]
    out.append(_ulog_msg("B", bytes(16) + bytes(24)))  # flag bits: none set
    topics = [
        n
        for n in ULOG_TOPICS
        if (attitude or n != "vehicle_attitude")
        and (magnetometer or n != "vehicle_magnetometer")
        and (gps is not None or n != "vehicle_gps_position")
    ]
    for name in topics:
        out.append(_ulog_msg("F", f"{name}:{ULOG_TOPICS[name]}".encode()))
    out.append(_ulog_msg("I", _key_value("char[3] sys_name", b"PX4")))
    for key, value in (params or {}).items():
        typ, fmt = ("int32_t", "<i") if isinstance(value, int) else ("float", "<f")
        out.append(_ulog_msg("P", _key_value(f"{typ} {key}", struct.pack(fmt, value))))
    ids = {}
    for k, name in enumerate(topics):
        ids[name] = k
        out.append(_ulog_msg("A", struct.pack("<BH", 0, k) + name.encode()))

    def data_msg(name, payload):
        return _ulog_msg("D", struct.pack("<H", ids[name]) + payload)

    half = -math.radians(truth_declination_deg) / 2
    q_true = rot.quat_multiply(np.array([math.cos(half), 0, 0, -math.sin(half)]), data.ref_q)  # magnetic -> true
    rows = []
    for i, ts in enumerate(t_us):
        ts = int(ts)
        rows.append(
            data_msg("sensor_combined", struct.pack("<Q3fIi3fI", ts, *data.gyr[i], 4000, 0, *data.acc[i], 4000))
        )
        if magnetometer:
            rows.append(data_msg("vehicle_magnetometer", struct.pack("<QQI3f", ts, ts, 1, *(data.mag[i] / 100.0))))
        if attitude and i % 2 == 0:  # the FC's estimate at half the rate: the reader interpolates
            rows.append(data_msg("vehicle_attitude", struct.pack("<QQ4f", ts, ts, *q_true[i])))
        if gps is not None and i % 20 == 0:
            v = float(data.speed[i]) if data.speed is not None and np.isfinite(data.speed[i]) else 0.0
            rows.append(data_msg("vehicle_gps_position", struct.pack("<Q3dfB", ts, *gps, v, 3)))
    if swap_rows:  # a few neighbouring messages out of order, as a log written by several threads has them
        for k in range(10, len(rows) - 10, 97):
            rows[k], rows[k + 3] = rows[k + 3], rows[k]
    out += rows
    with open(path, "wb") as f:
        f.write(b"".join(out))


def write_ulog_per_sensor(path, data, *, selected=1, instances=2):
    """``data`` as a ULog with no ``sensor_combined``: ``sensor_gyro``/``sensor_accel`` instances
    0..instances-1 (instance k's gyro offset by k × 0.01 rad/s, to tell them apart), device ids
    100 + k, and ``sensor_selection`` naming instance ``selected``."""
    fmts = {
        "sensor_gyro": "uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;float y;float z;",
        "sensor_accel": "uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;float y;float z;",
        "sensor_selection": "uint64_t timestamp;uint32_t accel_device_id;uint32_t gyro_device_id;",
    }
    t_us = np.round(np.asarray(data.t) * 1e6).astype(np.int64) + 1_000_000
    out = [b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", int(t_us[0])), _ulog_msg("B", bytes(40))]
    out += [_ulog_msg("F", f"{n}:{f}".encode()) for n, f in fmts.items()]
    subs = [("sensor_selection", 0)] + [(n, k) for k in range(instances) for n in ("sensor_gyro", "sensor_accel")]
    for msg_id, (name, k) in enumerate(subs):
        out.append(_ulog_msg("A", struct.pack("<BH", k, msg_id) + name.encode()))
    ids = {s: i for i, s in enumerate(subs)}
    out.append(_ulog_msg("D", struct.pack("<HQII", 0, int(t_us[0]), 100 + selected, 100 + selected)))
    for i, ts in enumerate(t_us):
        for k in range(instances):
            g = data.gyr[i] + 0.01 * k
            out.append(_ulog_msg("D", struct.pack("<HQQI3f", ids[("sensor_gyro", k)], int(ts), int(ts), 100 + k, *g)))
            out.append(
                _ulog_msg(
                    "D", struct.pack("<HQQI3f", ids[("sensor_accel", k)], int(ts), int(ts), 100 + k, *data.acc[i])
                )
            )
    with open(path, "wb") as f:
        f.write(b"".join(out))


# --------------------------------------------------------------------------- ArduPilot DataFlash

DF_FORMATS = {  # ArduPilot's own formats for these messages (LogStructure.h)
    "PARM": (130, "QNf", "TimeUS,Name,Value"),
    "IMU": (131, "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"),
    "MAG": (132, "QBhhh", "TimeUS,I,MagX,MagY,MagZ"),
    "ATT": (133, "QccccCCCC", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw"),
    "GPS": (134, "QBBIHBcLLeffffB", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U"),
}
DF_STRUCT = {
    "Q": "Q",
    "B": "B",
    "f": "f",
    "h": "h",
    "c": "h",
    "C": "H",
    "I": "I",
    "H": "H",
    "L": "i",
    "e": "i",
    "N": "16s",
}


def _df_records(data, params, truth_declination_deg, gps, imus=1):
    """(name, values as logged: scaled integers where the format says) in time order."""
    t_us = np.round(np.asarray(data.t) * 1e6).astype(np.int64) + 1_000_000
    half = -math.radians(truth_declination_deg) / 2
    q_true = rot.quat_multiply(np.array([math.cos(half), 0, 0, -math.sin(half)]), data.ref_q)
    euler = np.rad2deg(rot.quat_to_euler(q_true))
    recs = [("PARM", (int(t_us[0]), k, float(v))) for k, v in (params or {}).items()]
    for i, ts in enumerate(t_us):
        ts = int(ts)
        for k in range(imus):  # instance k's gyro offset by k × 0.01 rad/s, to tell them apart
            recs.append(("IMU", (ts, k, *map(float, data.gyr[i] + 0.01 * k), *map(float, data.acc[i]))))
        recs.append(("MAG", (ts, 0, *(int(round(x * 10.0)) for x in data.mag[i]))))  # µT -> milligauss
        if i % 2 == 0:
            r, p, y = euler[i]
            recs.append(
                ("ATT", (ts, 0, int(round(r * 100)), 0, int(round(p * 100)), 0, int(round((y % 360) * 100)), 0, 0))
            )
        if gps is not None and i % 20 == 0:
            v = float(data.speed[i]) if data.speed is not None and np.isfinite(data.speed[i]) else 0.0
            recs.append(
                (
                    "GPS",
                    (
                        ts,
                        0,
                        3,
                        0,
                        0,
                        10,
                        100,
                        int(round(gps[0] * 1e7)),
                        int(round(gps[1] * 1e7)),
                        int(round(gps[2] * 100)),
                        v,
                        0.0,
                        0.0,
                        0.0,
                        1,
                    ),
                )
            )
    return recs


def write_dataflash_bin(path, data, *, params=None, truth_declination_deg=0.0, gps=None, imus=1):
    fmt_struct = "<BB4s16s64s"
    out = [b"\xa3\x95\x80" + struct.pack(fmt_struct, 128, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns")]
    packers = {}
    for name, (typ, fmt, cols) in DF_FORMATS.items():
        st = struct.Struct("<" + "".join(DF_STRUCT[c] for c in fmt))
        packers[name] = (typ, st)
        out.append(
            b"\xa3\x95\x80" + struct.pack(fmt_struct, typ, st.size + 3, name.encode(), fmt.encode(), cols.encode())
        )
    for name, values in _df_records(data, params, truth_declination_deg, gps, imus):
        typ, st = packers[name]
        values = tuple(v.encode() if isinstance(v, str) else v for v in values)
        out.append(bytes([0xA3, 0x95, typ]) + st.pack(*values))
    with open(path, "wb") as f:
        f.write(b"".join(out))


def write_dataflash_text(path, data, *, params=None, truth_declination_deg=0.0, gps=None):
    """The text form (what Mission Planner writes as .log): values as the FC means them (degrees, not
    centidegrees: the text carries the scaled value)."""
    lines = ["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns"]
    for name, (typ, fmt, cols) in DF_FORMATS.items():
        size = struct.calcsize("<" + "".join(DF_STRUCT[c] for c in fmt)) + 3
        lines.append(f"FMT, {typ}, {size}, {name}, {fmt}, {cols}")
    scale = {"c": 0.01, "C": 0.01, "e": 0.01, "L": 1e-7}
    for name, values in _df_records(data, params, truth_declination_deg, gps):
        fmt = DF_FORMATS[name][1]
        text = [
            v
            if isinstance(v, str)
            else (f"{v * scale[c]:.9g}" if c in scale else f"{v:.9g}" if isinstance(v, float) else str(v))
            for v, c in zip(values, fmt, strict=True)
        ]
        lines.append(", ".join([name] + text))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


# --------------------------------------------------------------------------- ROS 2 bags

FLU = rot.axis_remap_matrix("+x-y-z")  # FRD <-> FLU (its own inverse)


def write_bag(path, data, *, mcap=False, orientation=True, magnetometer=True, topic="/imu/data"):
    """``data`` as a ROS 2 bag (a folder; ``mcap``: MCAP storage, else SQLite) in REP-103's frames:
    body FLU, world ENU, the field in tesla."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Imu, Mag = T["sensor_msgs/msg/Imu"], T["sensor_msgs/msg/MagneticField"]
    Header, Time, V3, Q = (
        T["std_msgs/msg/Header"],
        T["builtin_interfaces/msg/Time"],
        T["geometry_msgs/msg/Vector3"],
        T["geometry_msgs/msg/Quaternion"],
    )
    q_enu_flu = rot.ned_to_earth_frame(rot.quat_multiply(data.ref_q, rot.dcm_to_quat(FLU)), "ENU")
    cov = np.zeros(9)
    nocov = np.array([-1.0] + [0.0] * 8)
    plugin = StoragePlugin.MCAP if mcap else StoragePlugin.SQLITE3
    with Writer(path, version=8, storage_plugin=plugin) as w:
        ci = w.add_connection(topic, Imu.__msgtype__, typestore=ts)
        cm = w.add_connection("/imu/mag", Mag.__msgtype__, typestore=ts) if magnetometer else None
        for i, t in enumerate(np.asarray(data.t) + 100.0):
            ns = int(round(t * 1e9))
            h = Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="imu_link")
            g, a = FLU @ data.gyr[i], FLU @ data.acc[i]
            q = q_enu_flu[i]
            msg = Imu(
                header=h,
                orientation=Q(x=q[1], y=q[2], z=q[3], w=q[0]) if orientation else Q(x=0, y=0, z=0, w=0),
                orientation_covariance=cov if orientation else nocov,
                angular_velocity=V3(x=g[0], y=g[1], z=g[2]),
                angular_velocity_covariance=cov,
                linear_acceleration=V3(x=a[0], y=a[1], z=a[2]),
                linear_acceleration_covariance=cov,
            )
            w.write(ci, ns, ts.serialize_cdr(msg, Imu.__msgtype__))
            if cm is not None:
                m = FLU @ data.mag[i] * 1e-6
                w.write(
                    cm,
                    ns,
                    ts.serialize_cdr(
                        Mag(header=h, magnetic_field=V3(x=m[0], y=m[1], z=m[2]), magnetic_field_covariance=cov),
                        Mag.__msgtype__,
                    ),
                )
