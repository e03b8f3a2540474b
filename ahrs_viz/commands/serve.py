"""Serving a source on the dashboard until Ctrl-C: shared by demo, replay and live."""

from __future__ import annotations

import time

from ..errors import UserError
from . import info, warn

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
    from ..dashboard.app import Dashboard
    from ..pipeline import Pipeline

    if not 0 <= args.port <= 65535:
        raise UserError(f"--port {args.port}: not a port number (0 to 65535)")
    settings = load_settings()
    ds = settings.dashboard
    declination = getattr(args, "declination", None)
    if declination is None:
        declination = ds.declination_deg
    elif not -180.0 <= declination <= 180.0:
        raise UserError(f"--declination {declination}: must be between -180 and 180 degrees")
    pipeline = Pipeline(source, getattr(args, "filter", None) or settings.filter,
                        history_seconds=ds.history_seconds)
    pipeline.set_compare(getattr(args, "compare", None) or ds.compare)
    if args.host not in LOCAL_HOSTS:
        warn(f"binding {args.host}: anyone who can reach this machine on port {args.port} can watch "
             "and use the controls")
    try:
        dash = Dashboard(pipeline, host=args.host, port=args.port, refresh_hz=ds.refresh_hz, plot_hz=ds.plot_hz,
                         model=ds.model, declination_deg=declination, plot_window_s=ds.plot_window_s,
                         pose_hz=ds.pose_hz)
    except OSError as e:
        raise UserError(f"cannot serve on {args.host}:{args.port}: {e.strerror or e}") from None
    if dash.port != args.port and args.port != 0:
        info(f"port {args.port} is taken; using {dash.port}")
    freeze_startup_objects()
    pipeline.start()
    dash.start()
    print(f"ahrs-viz: dashboard at {dash.url}  (Ctrl-C stops)", flush=True)
    if not args.no_browser:
        import webbrowser

        try:
            webbrowser.open(dash.url)
        except Exception:
            pass
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        info("stopping")
    finally:
        dash.stop()
        pipeline.stop()
    return 0
