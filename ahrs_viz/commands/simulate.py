"""``ahrs-viz simulate``: a simulated flight (or board) written as plain CSV with its truth."""

from __future__ import annotations

from ..errors import UserError
from . import add_force_flag, check_output, info

ASCII = str.maketrans({"°": " deg", "±": "+/-", "µ": "u", "—": "-", "–": "-", "²": "^2", "√": "sqrt"})


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="simulate a maneuver and write the sensors and the truth as plain CSV")
    p.add_argument(
        "--maneuver",
        "-m",
        default="loop",
        metavar="NAME",
        help="a maneuver name (see --list) or a maneuver YAML file (default: loop)",
    )
    p.add_argument("--seconds", "-s", type=float, default=60.0, metavar="S", help="how long (default 60)")
    p.add_argument("--rate", "-r", type=float, default=100.0, metavar="HZ", help="sample rate (default 100)")
    p.add_argument("--output", "-o", metavar="FILE.csv", help="where to write (.csv or .csv.gz)")
    add_force_flag(p)
    p.add_argument("--ideal", action="store_true", help="ideal sensors: every error off")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="N",
        help="random seed (default: a fresh one, printed so the run can be repeated)",
    )
    p.add_argument(
        "--profile",
        default=None,
        metavar="NAME",
        help="sensor profile name or YAML file (default: seed-table1, the thesis's Table 1)",
    )
    p.add_argument("--list", action="store_true", help="list the maneuvers and sensor profiles, then stop")
    g = p.add_argument_group("GPS receiver")
    g.add_argument(
        "--gps-output",
        metavar="FILE.nmea",
        help="also write what a GPS receiver would say: NMEA RMC and GGA sentences (read them back "
        "with --gps FILE.nmea)",
    )
    g.add_argument(
        "--gps-noise",
        type=float,
        default=10.0,
        metavar="M",
        help="position noise, 1 sigma on each horizontal axis, 1.5x vertically (default 10: the "
        "seed's GPS 'with 10 m accuracy')",
    )
    g.add_argument("--gps-rate", type=float, default=5.0, metavar="HZ", help="fixes a second (default 5)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import UsageError
    from ..formats.plain_csv import write_csv
    from ..sim import load_maneuver, maneuver_names, profile_names
    from ..sim.simulator import Simulator, check_rate, check_seconds

    if args.list:
        names = maneuver_names()
        width = max(map(len, names), default=0)  # the longest name sets the column (calibration-turns: 17)
        for name in names:
            print(f"{name:<{width}}  {load_maneuver(name).description}")
        print(f"\nsensor profiles: {', '.join(profile_names())}")
        return 0
    if not args.output:
        raise UsageError("--output FILE.csv is required (or --list)")
    check_output(args.output, [args.maneuver, args.profile], args.force)
    if args.gps_output:
        check_output(args.gps_output, [args.maneuver, args.profile, args.output], args.force, flag="--gps-output")
    seconds = check_seconds(args.seconds, "--seconds")
    rate = check_rate(args.rate, "--rate")
    if args.seed is not None and args.seed < 0:
        raise UserError(f"--seed {args.seed}: must be 0 or more")
    if not (0.0 <= args.gps_noise <= 1000.0):
        raise UserError(f"--gps-noise {args.gps_noise:g}: must be between 0 and 1000 m")
    if not (0.1 <= args.gps_rate <= 100.0):
        raise UserError(f"--gps-rate {args.gps_rate:g}: must be between 0.1 and 100 Hz")
    sim = Simulator(args.maneuver, rate, ideal=args.ideal, seed=args.seed, profile=args.profile)
    data = sim.run(max(1, int(round(seconds * sim.rate))))
    m = sim.maneuver
    env = m.environment
    sensors = "ideal sensors" if args.ideal else f"sensor profile {sim.profile.name}"
    comments = [
        f"ahrs-viz simulate --maneuver {m.name} --seconds {seconds:g} --rate {sim.rate:g} --seed {sim.seed}"
        + (" --ideal" if args.ideal else "")
        + ("" if args.profile is None else f" --profile {args.profile}"),
        f"maneuver {m.name}: {m.description}; {sensors}",
        f"qw,qx,qy,qz: the true attitude, body FRD -> NED ({env.north} north); temp_c: the thermometer",
        "gx,gy,gz at row i: the constant rate that turns the attitude of row i-1 into that of row i",
        "earth field {:.2f} uT, inclination {:.2f} deg, declination {:.2f} deg: ".format(*env.field()) + env.place,
    ]
    if data.speed is not None:
        sp = sim.profile.speed
        comments.append(
            "speed_mps: forward speed as a GPS gives it ("
            + (
                f"{sp.rate_hz:g} Hz updates held in between, noise {sp.noise_mps:g} m/s"
                if sp.rate_hz > 0
                else f"every sample, noise {sp.noise_mps:g} m/s"
            )
            + "), for the centripetal correction"
        )
    from ..sim import gps

    _, _, origin = gps._frame(env)
    comments.append(
        f"north_m,east_m: the true position, metres north and east (true north) of {origin[0]:g} N "
        f"{origin[1]:g} E (compare a track with 'ahrs-viz track --origin {origin[0]:g},{origin[1]:g}')"
    )
    comments = [c.translate(ASCII) for c in comments]  # the file stays ASCII whatever the descriptions hold
    ne = gps.true_ne(data, env)
    try:
        write_csv(args.output, data, comments=comments, extra={"north_m": ne[:, 0], "east_m": ne[:, 1]})
    except OSError as e:
        raise UserError(f"{args.output}: cannot write ({e.strerror or e})") from None
    info(f"{len(data)} samples of {m.name} ({sensors}, seed {sim.seed}) written to {args.output}")
    if args.gps_output:
        lines = gps.simulated_receiver(data, env, sim.gps_rng, rate_hz=args.gps_rate, noise_m=args.gps_noise)
        try:
            with open(args.gps_output, "w", newline="\r\n", encoding="ascii") as f:
                f.write("\n".join(lines) + "\n")
        except OSError as e:
            raise UserError(f"{args.gps_output}: cannot write ({e.strerror or e})") from None
        info(
            f"{len(lines) // 2} GPS fixes ({args.gps_rate:g} Hz, {args.gps_noise:g} m noise) written to "
            f"{args.gps_output}"
        )
    return 0
