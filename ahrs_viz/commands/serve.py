"""Serving a source on the dashboard until Ctrl-C: shared by demo, replay and live."""

from __future__ import annotations

import time

from ..errors import UserError
from . import filter_params, info, location_arg, profile_arg, stop_on_sigterm, warn

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def freeze_startup_objects() -> None:
    """Move everything made so far (modules, the dashboard's scene, the filter) out of the cyclic
    garbage collector's sight: a full collection then walks only what the session allocated since,
    instead of the ~130,000 objects of the start-up (50-130 ms measured, a visible stutter of the
    pose feed each time)."""
    import gc

    gc.collect()
    gc.freeze()


def serve(source, args) -> int:
    from ..config import load_settings
    from ..pipeline import Pipeline

    settings = load_settings(getattr(args, "settings", None))
    check_port(args)
    place = location_arg(args, settings)
    name = getattr(args, "filter", None) or settings.filter
    profile = profile_arg(args)  # live --config: the device, and where its gyro clips
    pipeline = Pipeline(
        source,
        name,
        filter_params(args, name, place[1]),
        history_seconds=settings.dashboard.history_seconds,
        gyro_range_dps=profile.gyro_limit_dps() if profile is not None else None,
    )
    pipeline.set_compare(getattr(args, "compare", None) or settings.dashboard.compare)
    return serve_feed(pipeline, args, settings, start=pipeline.start, stop=pipeline.stop, place=place)


def check_port(args) -> None:
    if not 0 <= args.port <= 65535:
        raise UserError(f"--port {args.port}: not a port number (0 to 65535)")


def serve_feed(feed, args, settings, start=None, stop=None, folders=(), started=None, place=None) -> int:
    """Serve the dashboard on ``feed`` (a Pipeline, or a replay's Player) until Ctrl-C.

    ``start``/``stop`` start and stop the feed; ``started(dash)`` runs once the dashboard serves;
    ``place``: the (Location, MagneticField) already read from --location or the settings."""
    from ..dashboard.app import Dashboard

    check_port(args)
    ds = settings.dashboard
    location, field = location_arg(args, settings) if place is None else place
    declination = getattr(args, "declination", None)
    if declination is None:
        declination = ds.declination_deg if field is None else field.declination_deg
    elif not -180.0 <= declination <= 180.0:
        raise UserError(f"--declination {declination}: must be between -180 and 180 degrees")
    stop_on_sigterm()  # demo, replay and live alike: SIGTERM says "stopping" and closes what is open
    audience = None
    if getattr(args, "audience", None):
        from ..dashboard.audience import parse_host_port

        audience = parse_host_port(args.audience)
    try:
        dash = Dashboard(
            feed,
            host=args.host,
            port=args.port,
            refresh_hz=ds.refresh_hz,
            plot_hz=ds.plot_hz,
            model=ds.model,
            declination_deg=declination,
            plot_window_s=ds.plot_window_s,
            folders=folders,
            location=location,
            profile_path=_profile_file(args),
            profile_folders=ds.profile_folders,
            pose_hz=ds.pose_hz,
            audience=audience,
            allow_hosts=getattr(args, "allow_host", None) or (),
        )
    except OSError as e:
        where = (
            f"{args.host}:{args.port}" if audience is None else f"{args.host}:{args.port} or --audience {args.audience}"
        )
        raise UserError(f"cannot serve on {where}: {e.strerror or e}") from None
    if dash.port != args.port and args.port != 0:
        info(f"port {args.port} is taken; using {dash.port}")
    if args.host not in LOCAL_HOSTS:  # the port really bound (--port 0 or a taken one: not the one asked)
        warn(
            f"binding {args.host}: anyone who can reach this machine on port {dash.port} can watch and use the controls"
        )
    freeze_startup_objects()
    try:  # Ctrl-C (or SIGTERM) at any moment from here stops cleanly: port closed, recording flushed
        if start is not None:
            start()
        dash.start()
        print(f"ahrs-viz: dashboard at {dash.url}  (Ctrl-C stops)", flush=True)
        if dash.audience is not None:
            a = dash.audience
            where = (
                ""
                if a.host in LOCAL_HOSTS
                else (f"; bound to {a.host}: the class opens http://<this machine's address>:{a.port}/")
            )
            print(f"ahrs-viz: audience page (watch only, no controls) at {a.url}{where}", flush=True)
        if started is not None:
            started(dash)
        if not args.no_browser:
            import webbrowser

            try:
                webbrowser.open(dash.url)
            except Exception:
                pass
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        info("stopping")
    finally:
        dash.stop()
        if stop is not None:
            stop()
    return 0


def _profile_file(args) -> str | None:
    """The device profile file given with --config (where the calibration tab saves by default)."""
    from pathlib import Path

    spec = getattr(args, "config", None)
    if spec and Path(spec).suffix.lower() in (".yaml", ".yml"):
        return str(spec)
    return None
