"""``ahrs-viz live --serial PORT|auto``: a serial device on the dashboard (or headless), recorded."""

from __future__ import annotations

import datetime as _dt
import os
import time
from pathlib import Path

from ..errors import UserError
from . import add_filter_flag, add_server_flags, check_filter, info, profile_arg, stop_on_sigterm, warn

PROTOCOL_CHOICES = ("auto", "pololu", "razor", "raw")
RECORDINGS = "recordings"  # under the current folder


def add_parser(sub) -> None:
    p = sub.add_parser("live", help="a serial device (MinIMU-9 sketch, Razor AHRS, raw) live, recording every line")
    p.add_argument(
        "--serial",
        required=True,
        metavar="PORT|auto",
        help="the port (/dev/ttyACM0, COM3, a symlink) or 'auto' (see 'ahrs-viz devices')",
    )
    p.add_argument(
        "--protocol",
        default="auto",
        choices=PROTOCOL_CHOICES,
        help="the device's line protocol (default auto: recognised from the first lines)",
    )
    p.add_argument(
        "--baud",
        type=int,
        default=None,
        help="baud rate (default: the profile's, else the protocol's: 115200; Razor 57600)",
    )
    p.add_argument(
        "--config",
        metavar="NAME|FILE",
        help="device profile: a shipped one (minimu9-v2, minimu9-v3, minimu9-v5, razor) or a YAML "
        "file overlaying the one its 'base:' names (see docs/devices.md)",
    )
    p.add_argument(
        "--record",
        metavar="FILE",
        help=f"where to record every line (default {RECORDINGS}/<date>_<time>.rec in the current folder)",
    )
    p.add_argument("--no-record", action="store_true", help="do not record")
    p.add_argument("--force", action="store_true", help="replace an existing --record file (and its .gps.rec)")
    p.add_argument(
        "--gps",
        metavar="PORT",
        help="a GPS receiver (NMEA 0183) on a second serial port: its ground speed feeds the "
        "centripetal correction, its course the compass; recorded beside the IMU as <name>.gps.rec",
    )
    p.add_argument("--gps-baud", type=int, default=9600, help="the GPS port's baud rate (default 9600)")
    add_filter_flag(p)
    p.add_argument("--headless", action="store_true", help="no dashboard: record and print a status line every second")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="with --headless: stop after S seconds")
    add_server_flags(p)
    p.set_defaults(func=run)


def default_recording(now: _dt.datetime | None = None, folder: Path = Path(RECORDINGS)) -> Path:
    """``recordings/YYYY-MM-DD_HH-MM-SS.rec`` (local time), with ``-2``, ``-3``... if it exists."""
    stem = (now or _dt.datetime.now()).strftime("%Y-%m-%d_%H-%M-%S")
    path = folder / f"{stem}.rec"
    k = 2
    while path.exists():
        path = folder / f"{stem}-{k}.rec"
        k += 1
    return path


def check_recording(path: Path, force: bool = False) -> tuple[Path | None, str]:
    """``(path, "")`` when the recording can be made there; ``(None, why)`` when its folder cannot be
    made or written (read-only, no permission): the live view then runs without recording. An
    existing file is refused unless ``force`` (``--force``: it is then removed first, and never a
    folder)."""
    if path.is_dir():
        raise UserError(f"{path}: is a folder; give --record a file name")
    if path.exists() or path.is_symlink():
        if not force:
            raise UserError(f"{path}: exists already; choose another --record name (--force replaces it)")
        path.unlink()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return None, f"cannot create the folder {path.parent} for the recording ({e.strerror or e})"
    if not os.access(path.parent, os.W_OK):
        read_only = os.statvfs(path.parent).f_flag & os.ST_RDONLY if hasattr(os, "statvfs") else False
        why = "the file system is read-only" if read_only else "no permission to write there"
        return None, f"cannot record to {path}: {why}"
    return path, ""


def run(args) -> int:
    from ..sensors.profiles import load_profile
    from ..sources import Source
    from ..sources.serial import SerialSource

    if args.filter:
        check_filter(args.filter)
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration {args.duration}: must be greater than 0")
    profile = load_profile(args.config) if args.config else None
    record, not_recording = None, ""
    if not args.no_record:
        record, not_recording = check_recording(Path(args.record) if args.record else default_recording(), args.force)
    gps_record = None
    if args.gps and record is not None:
        from ..formats.gps import companion_path

        gps_record, _ = check_recording(companion_path(record), args.force)  # (its folder is the recording's)
    serial = SerialSource(args.serial, args.protocol, baud=args.baud, profile=profile, record=record)
    if record is not None:
        info(f"recording to {record}")
    elif not_recording:
        warn(f"{not_recording}; the live view goes on without recording")
        serial.recording_error = f"not recording: {not_recording}"
    source: Source = serial
    if args.gps:
        from ..sources.gps import GpsSpeedSource

        if not 300 <= args.gps_baud <= 4_000_000:
            source.close()
            raise UserError(f"--gps-baud {args.gps_baud}: not a baud rate (300 to 4000000)")
        from ..fusion.track import LiveTrack

        source = GpsSpeedSource(source, args.gps, args.gps_baud, record=gps_record, tracker=LiveTrack())
        info(f"GPS on {args.gps}" + (f", recorded to {gps_record}" if gps_record else ""))
    stop_on_sigterm()
    if args.headless:
        return headless(source, args)
    from .serve import serve

    return serve(source, args)


def status_line(snapshot, elapsed: float) -> str:
    """One line of what the headless mode prints every second."""
    import numpy as np

    src = snapshot.source or {}
    roll, pitch, yaw = np.rad2deg(snapshot.euler)
    parts = [
        f"{elapsed:6.1f} s",
        str(src.get("state", "")),
        f"{src.get('protocol', '?')} {src.get('baud', '')}",
        f"{src.get('rate_hz', 0.0):.1f} Hz ±{src.get('jitter_ms', 0.0):.1f} ms",
        f"samples {src.get('samples', 0)}",
        f"bad {src.get('bad_lines', 0)}",
    ]
    if src.get("device_rate_hz"):  # the device's own rate (its clock) and how much the host's times jitter
        parts.insert(4, f"device {src['device_rate_hz']:.2f} Hz, host ±{src.get('host_jitter_ms', 0.0):.1f} ms")
    if src.get("reconnects"):
        parts.append(f"reconnects {src['reconnects']}")
    if snapshot.samples:
        parts.append(f"roll {roll:.1f} pitch {pitch:.1f} yaw {yaw:.1f} ({snapshot.estimate_source or 'filter'})")
    if src.get("gps_state"):
        v = src.get("speed_mps")
        parts.append(f"GPS {src['gps_state']}" + ("" if v is None else f" {v:.1f} m/s"))
    if src.get("note"):
        parts.append(src["note"])
    return "  ".join(parts)


def headless(source, args) -> int:
    from ..config import load_settings
    from ..pipeline import Pipeline

    settings = load_settings(getattr(args, "settings", None))
    profile = profile_arg(args)  # --config: the device, and where its gyro clips
    pipeline = Pipeline(
        source, args.filter or settings.filter, gyro_range_dps=profile.gyro_limit_dps() if profile else None
    )
    start = time.monotonic()
    try:  # Ctrl-C (or SIGTERM) at any moment from here stops cleanly: port closed, recording flushed
        pipeline.start()
        while args.duration is None or time.monotonic() - start < args.duration:
            time.sleep(1.0 if args.duration is None else max(0.0, min(1.0, args.duration - (time.monotonic() - start))))
            print(status_line(pipeline.latest(), time.monotonic() - start), flush=True)
    except KeyboardInterrupt:
        info("stopping")
    finally:
        pipeline.stop()
    s = source.status()
    info(
        f"{s.get('samples', 0)} samples, {s.get('bad_lines', 0)} bad lines"
        + (f"; recorded to {s['recording']}" if s.get("recording") else "")
    )
    return 0
