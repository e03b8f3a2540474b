"""``ahrs-viz fake-device``: a pseudo-terminal at PATH that speaks a device's protocol in real time."""

from __future__ import annotations

import time

import numpy as np

from ..errors import UserError
from . import info, load, stop_on_sigterm

SIM_SECONDS = 120.0  # simulated, then looped
SIM_RATE = 100.0


def add_parser(sub) -> None:
    p = sub.add_parser(
        "fake-device", help="a fake serial device (a pseudo-terminal) for trying 'live' without hardware"
    )
    p.add_argument("--protocol", required=True, choices=("pololu", "razor", "raw"))
    p.add_argument(
        "--source",
        required=True,
        metavar="sim|FILE",
        help="'sim': the flight simulator; or a file in any format ahrs-viz reads",
    )
    p.add_argument("--link", required=True, metavar="PATH", help="where to put the symlink to the pseudo-terminal")
    p.add_argument("--rate", type=float, default=None, help="lines per second (default: the profile's rate)")
    p.add_argument(
        "--config",
        metavar="NAME|FILE",
        help="device profile to encode with (default: minimu9-v2, razor; raw: minimu9-v5 counts)",
    )
    p.add_argument("--si", action="store_true", help="raw: send SI values (no profile) instead of a board's counts")
    p.add_argument("--maneuver", default="loop", help="with --source sim: the maneuver (default loop)")
    p.add_argument("--seed", type=int, default=None, help="with --source sim: the random seed")
    p.add_argument("--no-analogs", action="store_true", help="pololu: print !ANG: only (PRINT_ANALOGS=0)")
    p.add_argument("--dcm", action="store_true", help="pololu: append ,DCM: (PRINT_DCM=1)")
    p.add_argument("--no-euler", action="store_true", help="pololu: no ANG: (PRINT_EULER=0: lines '!,AN:...')")
    p.add_argument(
        "--burst",
        type=float,
        default=0.0,
        metavar="MS",
        help="deliver the lines in chunks every MS milliseconds (an FTDI adapter: 16)",
    )
    p.add_argument(
        "--stall",
        type=float,
        default=0.0,
        metavar="S",
        help="hold the lines back for S seconds every --stall-every, then deliver them at once",
    )
    p.add_argument("--stall-every", type=float, default=2.0, metavar="S", help="with --stall (default 2)")
    p.add_argument(
        "--razor-mode",
        default="ypr",
        choices=("ypr", "yprag", "sensors"),
        help="razor: the output mode it starts in (default ypr, as firmware v1.4.2; #ot, #ox, #osct); "
        "commands switch it",
    )
    p.add_argument(
        "--garbage",
        type=float,
        default=0.0,
        metavar="P",
        help="the fraction of lines followed by random bytes (0 to 1)",
    )
    p.add_argument("--unplug-every", type=float, default=None, metavar="S", help="unplug every S seconds")
    p.add_argument("--unplug-for", type=float, default=1.0, metavar="S", help="stay unplugged S seconds (default 1)")
    p.set_defaults(func=run)


def source_data(spec: str, maneuver: str = "loop", seed: int | None = None):
    if spec != "sim":
        return load(spec)
    try:
        from ..sim import simulate
    except ImportError:
        raise UserError(
            "--source sim needs the flight simulator (ahrs_viz.sim), which this installation "
            "does not have; give a FILE (plain CSV, recording, BROAD HDF5) instead"
        ) from None
    return simulate(maneuver, seconds=SIM_SECONDS, rate=SIM_RATE, seed=seed)


def make_encoder(protocol: str, profile, data, args):
    from ..sensors.protocols import ENCODERS

    field = float(np.nanmedian(np.linalg.norm(data.mag, axis=1))) if data.mag is not None else 50.0
    if not np.isfinite(field) or field <= 0:
        field = 50.0
    cls = ENCODERS[protocol]
    if protocol == "pololu":
        return cls(profile, analogs=not args.no_analogs, dcm=args.dcm, euler=not args.no_euler, field_ut=field)
    if protocol == "razor":
        return cls(profile, mode=args.razor_mode, field_ut=field)
    return cls(profile, field_ut=field)


def run(args) -> int:
    from ..sensors import profiles
    from ..sources.fake_device import FakeDevice

    if not 0.0 <= args.garbage <= 1.0:
        raise UserError(f"--garbage {args.garbage}: must be between 0 and 1")
    if args.rate is not None and not 0 < args.rate <= 5000:
        raise UserError(f"--rate {args.rate}: must be between 0 and 5000 Hz")
    if not 0.0 <= args.burst <= 1000.0:
        raise UserError(f"--burst {args.burst}: must be between 0 and 1000 ms")
    if not 0.0 <= args.stall < args.stall_every:
        raise UserError(f"--stall {args.stall}: must be at least 0 and shorter than --stall-every {args.stall_every}")
    for flag, v in (("--unplug-every", args.unplug_every), ("--unplug-for", args.unplug_for)):
        if v is not None and not v > 0:
            raise UserError(f"{flag} {v}: must be greater than 0")
    profile: profiles.DeviceProfile | None
    if args.config:
        profile = profiles.load_profile(args.config)
    elif args.protocol == "raw":
        profile = None if args.si else profiles.shipped_profile("minimu9-v5")
    else:
        profile = profiles.default_profile(args.protocol)
    data = source_data(args.source, args.maneuver, args.seed)
    rate = args.rate or (profile.rate_hz if profile is not None and profile.protocol == args.protocol else None)
    if rate is None:
        from ..sensors.protocols import DECODERS

        rate = DECODERS[args.protocol].nominal_rate_hz
    encoder = make_encoder(args.protocol, profile, data, args)
    fake = FakeDevice(
        encoder,
        data,
        args.link,
        rate=rate,
        garbage=args.garbage,
        burst=args.burst / 1000.0,
        stall=args.stall,
        stall_every=args.stall_every,
    )
    stop_on_sigterm()  # before the link appears: whoever sees it may stop us at once
    try:
        try:
            fake.start()
        except OSError as e:
            raise UserError(f"{args.link}: cannot make the fake device there ({e.strerror or e})") from None
        info(
            f"fake {args.protocol} device at {args.link} ({rate:g} lines/s"
            + (f", profile {profile.name}" if profile is not None else "")
            + "); Ctrl-C stops"
        )
        next_unplug = time.monotonic() + args.unplug_every if args.unplug_every else None
        while True:
            time.sleep(0.1)
            if next_unplug is not None and time.monotonic() >= next_unplug:
                fake.unplug()
                info(f"unplugged for {args.unplug_for:g} s")
                time.sleep(args.unplug_for)
                fake.replug()
                info("plugged in again")
                next_unplug = time.monotonic() + args.unplug_every
    except KeyboardInterrupt:
        info("stopping")
    finally:
        fake.stop()
    return 0
