"""The CLI's commands, one module each with ``add_parser(subparsers)``; helpers they share."""

from __future__ import annotations

import argparse
import sys

PROG = "ahrs-viz"


def warn(msg: str) -> None:
    print(f"{PROG}: warning: {msg}", file=sys.stderr)


def info(msg: str) -> None:
    print(f"{PROG}: {msg}", file=sys.stderr)


class TerminalProgress:
    """``progress(fraction, what)`` as a one-line bar on stderr, redrawn at most every 0.1 s; silent
    when stderr is not a terminal (logs and pipes get only the commands' own lines)."""

    WIDTH = 28

    def __init__(self, stream=None, enabled: bool | None = None, clock=None) -> None:
        import time

        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)()) if enabled is None else enabled
        self.clock = clock or time.monotonic
        self._last = -1.0
        self._shown = False

    def __call__(self, fraction: float, what: str) -> None:
        if not self.enabled:
            return
        now = self.clock()
        if fraction < 1.0 and now - self._last < 0.1:
            return
        self._last = now
        f = min(max(float(fraction), 0.0), 1.0)
        full = int(round(f * self.WIDTH))
        line = f"{PROG}: [{'#' * full}{'.' * (self.WIDTH - full)}] {f:4.0%} {what}"
        self.stream.write("\r" + line[:100].ljust(100))
        self.stream.flush()
        self._shown = True

    def done(self) -> None:
        """End the bar's line (before other output)."""
        if self._shown:
            self.stream.write("\r" + " " * 100 + "\r")
            self.stream.flush()
            self._shown = False


def stop_on_sigterm() -> None:
    """Make SIGTERM (kill, a service manager) stop like Ctrl-C: ports closed, recordings flushed, links removed.

    SIGINT too when it arrives ignored: a shell starts a background job (``ahrs-viz fake-device ... &``)
    with SIGINT ignored, and Python then never raises KeyboardInterrupt, so neither Ctrl-C nor a
    script's ``kill -INT`` could stop it."""
    import signal
    import threading

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, interrupt)
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            signal.signal(signal.SIGINT, signal.default_int_handler)


def load(
    path: str,
    config=None,
    calibrated: bool = True,
    gps=False,
    gps_offset: float | None = None,
    imu: int | None = None,
    notes: list | None = None,
):
    """Read any supported file, printing its warnings. ``imu``: which IMU of a flight log (``--imu``);
    ``notes``: a list that receives ("warning" | "info", text) instead of printing (a worker process).

    ``gps``: a GPS file whose speed (and course) the samples get; None: the companion recording
    ``X.gps.rec`` of a recording ``X.rec`` when there is one; False: none.
    """
    from .. import formats

    say_warn = warn if notes is None else (lambda m: notes.append(("warning", m)))
    say_info = info if notes is None else (lambda m: notes.append(("info", m)))
    data = formats.load(path, config=config, calibrated=calibrated, imu=imu)
    for w in data.meta.get("warnings", []):
        say_warn(w)
    if gps is None and data.meta.get("format") == "recording":
        from ..formats.gps import companion_path

        companion = companion_path(path)
        gps = str(companion) if companion.is_file() else False
    if gps:
        from ..batch import attach_gps
        from ..formats.gps import read_gps

        data = attach_gps(data, read_gps(gps), gps_offset)
        g = data.meta["gps"]
        src = "the position track's (and its v̇)" if g.get("speed_from") == "track" else "the receiver's"
        say_info(
            f"GPS from {gps}: {g['fixes']} fixes ({g['bad_lines']} bad lines), aligned by {g['aligned']}; "
            f"{g['with_speed']} of {len(data)} samples have a speed, {src}"
        )
    return data


def add_gps_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("GPS")
    g.add_argument(
        "--gps",
        metavar="FILE",
        help="a GPS file: an NMEA log, or the X.gps.rec 'live --gps' records (used by itself for a "
        "recording X.rec beside it); its ground speed feeds the centripetal correction",
    )
    g.add_argument(
        "--gps-offset",
        type=float,
        default=None,
        metavar="S",
        help="an NMEA log's first fix is S seconds after the file's first sample (default 0; "
        "NMEA's UTC times share no clock with the IMU's)",
    )
    g.add_argument("--no-gps", action="store_true", help="ignore a recording's companion X.gps.rec")


def gps_arg(args):
    """What ``load(..., gps=)`` takes from the GPS flags."""
    if getattr(args, "no_gps", False):
        return False
    return getattr(args, "gps", None)


def add_imu_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--imu",
        type=int,
        default=None,
        metavar="N",
        help="a flight log's IMU N (ULog: sensor_gyro/sensor_accel instance; DataFlash: IMU instance; "
        "ROS 2 bag: the N-th Imu topic, sorted); default: the one the flight controller selected",
    )


def add_config_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        metavar="NAME|FILE",
        help="device profile whose calibrations apply (a shipped one or a YAML file, e.g. what "
        "'ahrs-viz calibrate' wrote); a recording is decoded with it",
    )


def profile_arg(args):
    """The device profile ``--config`` names, or None."""
    spec = getattr(args, "config", None)
    if not spec:
        return None
    from ..sensors.profiles import load_profile

    return load_profile(spec)


def check_filter(name: str) -> str:
    from .. import fusion

    return fusion.resolve(name)


def add_server_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("dashboard server")
    g.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1: this machine only; 0.0.0.0 opens it to the network)",
    )
    g.add_argument("--port", type=int, default=8080, help="port to serve on (default 8080; the next free one if taken)")
    g.add_argument("--no-browser", action="store_true", help="do not open a browser")
    g.add_argument(
        "--allow-host",
        action="append",
        default=None,
        metavar="NAME",
        help="also answer requests for this host name (repeatable; e.g. a classroom's DNS name): "
        "pages are served only for the bound address, localhost and this machine's names",
    )
    g.add_argument(
        "--audience",
        default=None,
        metavar="HOST:PORT",
        help="also serve a watch-only page for a class there (e.g. 0.0.0.0:8081): it mirrors this "
        "page and has no control; this page keeps the controls (and may stay on 127.0.0.1)",
    )
    g.add_argument(
        "--compare",
        action="append",
        default=None,
        metavar="NAME",
        help="also run this filter, shown as a translucent ghost (repeatable; see 'ahrs-viz filters')",
    )
    g.add_argument(
        "--declination",
        type=float,
        default=None,
        metavar="DEG",
        help="magnetic declination in degrees east: the compass adds the true heading "
        "(default: the World Magnetic Model's at --location)",
    )
    g.add_argument(
        "--settings",
        default=None,
        metavar="FILE.yaml",
        help="a YAML file overlaying the shipped configs/default.yaml (filter, dashboard keys)",
    )
    add_location_flags(p)


def add_location_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("where the device is (World Magnetic Model)")
    g.add_argument(
        "--location",
        metavar="LAT,LON[,ALT_M[,DATE]]",
        help="degrees (east positive), metres above the WGS-84 ellipsoid, YYYY-MM-DD (default today): "
        "the declination and the expected field (default: the settings' location)",
    )
    g.add_argument(
        "--wmm-prior",
        action="store_true",
        help="give the default filter the expected field as its magnetic reference from the start "
        "(needs a magnetometer calibrated in µT; see docs/default-filter.md)",
    )


def location_arg(args, settings=None):
    """(Location, MagneticField) from ``--location`` or the settings' ``location:``, or (None, None)."""
    from ..earth import parse_location

    text = getattr(args, "location", None)
    loc = parse_location(text) if text else getattr(settings, "location", None)
    if loc is None:
        return None, None
    field = loc.magnetic_field()
    if not field.declination_reliable:
        warn(
            f"{loc.text}: the horizontal field is {field.horizontal_uT:.1f} µT (near a magnetic pole): "
            "the compass and the declination cannot be trusted there"
        )
    return loc, field


def filter_params(args, name: str, field):
    """The filter's parameters for ``--wmm-prior`` (None: the defaults)."""
    if not getattr(args, "wmm_prior", False):
        return None
    from .. import fusion
    from ..errors import UserError

    if field is None:
        raise UserError("--wmm-prior: give --location (or a location in the settings) for the expected field")
    cls = fusion.filter_class(fusion.resolve(name))
    names = {p["name"] for p in fusion.describe_params(cls.Params)}
    if "mag_prior_norm" not in names:
        warn(f"--wmm-prior: filter {name} takes no magnetic reference prior; ignored")
        return None
    return cls.Params(mag_prior_norm=field.total_uT, mag_prior_dip=field.inclination_deg)


def add_filter_flag(p: argparse.ArgumentParser, many: bool = False) -> None:
    if many:
        p.add_argument(
            "--filter",
            action="append",
            dest="filters",
            metavar="NAME",
            help="filter to run (repeatable; default: default); see 'ahrs-viz filters'",
        )
    else:
        p.add_argument(
            "--filter",
            default=None,
            metavar="NAME",
            help="filter to run (default: the config's, normally 'default'); see 'ahrs-viz filters'",
        )


# --------------------------------------------------------------------------- the rules for every file a command writes


def add_force_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help="replace the output file if it exists (never an input)")


def same_file(a, b) -> bool:
    """Whether paths ``a`` and ``b`` name one file (through ``./``, symlinks or hard links)."""
    import os

    try:
        sa, sb = os.stat(a), os.stat(b)
    except (OSError, ValueError):
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def check_output(out, inputs=(), force: bool = False, flag: str = "--output"):
    """The :class:`~pathlib.Path` a command may write ``out`` to, checked before any work is done:
    never one of ``inputs`` (whatever the spelling: ``./``, a symlink, a hard link), never a folder,
    and an existing file only with ``--force``. Every refusal is one line."""
    from pathlib import Path

    from ..errors import UserError

    path = Path(out)
    for src in inputs:
        if src and same_file(path, src):
            raise UserError(f"{path}: is the input file {src}; choose another {flag}")
    if path.is_dir():
        raise UserError(f"{path}: is a folder; give {flag} a file name")
    if (path.exists() or path.is_symlink()) and not force:
        raise UserError(f"{path}: exists already (--force replaces it)")
    if not path.parent.is_dir():
        raise UserError(f"{path}: cannot write (the folder {path.parent} does not exist)")
    return path
