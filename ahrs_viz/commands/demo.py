"""``ahrs-viz demo``: the dashboard on the built-in demo (the default command).

By default an aircraft flies the ``airshow`` maneuver (a loop first, then an aileron roll, a climb
and descent and a figure eight, over and over) with the seed's Table 1 sensors; its samples carry
the true attitude, which the dashboard shows beside the estimate. ``--recording`` plays the shipped
BROAD recording instead (real sensors, optical truth).
"""

from __future__ import annotations

from . import add_filter_flag, add_server_flags, check_filter, load

DEMO_RECORDING = "broad_02_undisturbed_slow_rotation.csv.gz"
DEMO_MANEUVER = "airshow"


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="the dashboard on the built-in demo: a simulated flight (the default command)")
    add_filter_flag(p)
    g = p.add_argument_group("what to show")
    g.add_argument(
        "--maneuver",
        default=DEMO_MANEUVER,
        metavar="NAME",
        help=f"the simulated maneuver (default {DEMO_MANEUVER}; see 'ahrs-viz simulate --list')",
    )
    g.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="simulated sample rate (default 100)")
    g.add_argument("--ideal", action="store_true", help="ideal simulated sensors: every error off")
    g.add_argument("--seed", type=int, default=None, metavar="N", help="random seed of the simulated sensors")
    g.add_argument("--profile", default=None, metavar="NAME", help="sensor profile name or YAML file")
    g.add_argument(
        "--recording",
        action="store_true",
        help=f"play the shipped BROAD recording ({DEMO_RECORDING}) instead of the simulator",
    )
    add_server_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from .serve import serve

    if args.filter:
        check_filter(args.filter)
    if args.recording:
        from ..resources import data_file
        from ..sources.replay import ReplaySource

        path = data_file("recordings", DEMO_RECORDING)
        data = load(str(path))
        return serve(ReplaySource(data, name=f"demo: {path.name}"), args)
    from ..errors import UserError
    from ..sim.simulator import check_rate
    from ..sources.simulator import SimulatorSource

    rate = check_rate(args.rate, "--rate")
    if args.seed is not None and args.seed < 0:
        raise UserError(f"--seed {args.seed}: must be 0 or more")
    source = SimulatorSource(args.maneuver, rate, ideal=args.ideal, seed=args.seed, profile=args.profile)
    return serve(source, args)
