"""The dashboard's GPS track panel as plain functions (no browser)."""

from __future__ import annotations

import re

import numpy as np

from ahrs_viz.dashboard import track_panel
from ahrs_viz.fusion import track as trk


def _gps_track(n=200, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.2
    truth = np.column_stack([30.0 * t, 5.0 * t, np.full(n, np.nan)])
    run = trk.run_filter(t, truth + np.column_stack([rng.normal(0, 10, (n, 2)), np.zeros(n)]))
    return {"t": t, "run": run, "smoothed": trk.smooth(run)[0]}


def test_the_plot_draws_the_fixes_up_to_now_and_the_tracks():
    gt = _gps_track()
    plot, step = track_panel.panel_html(gt, 10.0)  # 10 s: fixes 0..50
    assert plot.count("<circle") == 51 + 1  # the fixes so far and the marker of the current position
    assert plot.count("<polyline") == 2  # the live track and the whole file's smoothed one
    assert "fix 51 of 200" in step
    # a metric plot: the scale bar is a round number of metres
    assert re.search(r">(1|2|5)(0*) m</text>", plot)
    end, _ = track_panel.panel_html(gt, None)
    assert end.count("<circle") == 200 + 1


def test_the_kalman_step_shows_the_gain_and_the_covariance_shrinking():
    gt = _gps_track()
    run = gt["run"]
    first = track_panel.kalman_step_html(run, 0)
    assert "first fix" in first
    later = track_panel.kalman_step_html(run, 150)

    def sigma(html):
        return float(re.search(r"posterior σ: position ([0-9.]+) m", html).group(1))

    assert sigma(later) < sigma(track_panel.kalman_step_html(run, 2))
    assert "K = " in later and "dt = 0.20 s" in later and "<svg" in later


def test_without_a_gps_track_the_panel_says_how_to_get_one():
    plot, step = track_panel.panel_html(None, 1.0)
    assert "--gps" in plot and plot == step
    assert track_panel.gps_track_of(object()) is None
    assert "no GPS fixes" in track_panel.track_svg(np.zeros((0, 2)), None)


def test_a_live_gps_sources_filter_shows_its_last_fixes():
    from ahrs_viz.sensors.gps import NmeaDecoder
    from ahrs_viz.sim import gps as simgps

    t = np.arange(0, 20, 0.01)
    lines = simgps.receiver_lines(
        t,
        np.column_stack([50 * t, 0 * t]),
        -300 + 0 * t,
        np.column_stack([50 + 0 * t, 0 * t]),
        np.random.default_rng(0),
    )
    dec, live = NmeaDecoder(), trk.LiveTrack(history=50)
    for line in lines:
        f = dec.feed(line)
        if f is not None:
            live.feed(f.t, f.lat_deg, f.lon_deg, f.alt_m, f.speed_mps, f.course_deg, f.utc)

    class Source:  # what the live command builds: a GPS source holding the filter
        tracker = live

    gt = track_panel.gps_track_of(Source())
    assert gt["live"] and len(gt["t"]) == 50 and live.fixes == 100  # bounded: the last 50 of 100 fixes
    plot, step = track_panel.panel_html(gt, 1e9)  # a live sample's clock is not the fixes': the latest
    assert plot.count("<circle") == 50 + 1 and "fix 50 of 50" in step
    # the record of a fix holds both sentences: RMC's position and GGA's altitude
    assert np.all(np.isfinite(gt["run"].z))
