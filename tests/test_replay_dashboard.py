"""The replay on the dashboard: the timeline's handlers, the recordings browser's folders (never a
file outside them), export from the GUI, the 3D HTML page, and the replay and export commands."""

import logging
import os
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
from replay_data import DISTURBED, events_data

from ahrs_viz.cli import main
from ahrs_viz.config import ConfigError, Settings, from_dict
from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.dashboard.timeline_view import error_charts_svg, fmt_time, metrics_html, nice_ticks, strip_svg
from ahrs_viz.formats.plain_csv import write_csv
from ahrs_viz.replay import Player, open_replay, session_from_data
from ahrs_viz.replay.folders import Folder, UnsafePath, list_recordings, replay_folders, resolve_in


@pytest.fixture
def folders(tmp_path):
    """An allowed folder with two recordings (one in a subfolder) and a secret file outside it."""
    allowed = tmp_path / "allowed"
    (allowed / "sub").mkdir(parents=True)
    d = events_data()
    write_csv(allowed / "a.csv", d)
    write_csv(allowed / "sub" / "b.csv.gz", d.slice(0, 600))
    (tmp_path / "secret.csv").write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,-9.81\n")
    return [Folder("mine", allowed, configured=True)], tmp_path


@pytest.fixture
def dash(folders):
    fs, _ = folders
    player = Player(session_from_data(events_data(), ["default", "mahony"]), playing=False)
    d = Dashboard(player, host="127.0.0.1", port=0, folders=fs)
    yield d
    d.stop()


def test_resolve_in_refuses_every_way_out_and_logs_it(folders, caplog):
    fs, root = folders
    allowed = fs[0].path
    assert resolve_in(allowed, "a.csv") == (allowed / "a.csv").resolve()
    assert resolve_in(allowed, "sub/b.csv.gz") == (allowed / "sub" / "b.csv.gz").resolve()
    os.symlink(root / "secret.csv", allowed / "link_out.csv")
    os.symlink(allowed / "a.csv", allowed / "link_in.csv")
    os.symlink(root, allowed / "dir_out")
    assert resolve_in(allowed, "link_in.csv") == (allowed / "a.csv").resolve()
    bad = [
        "../secret.csv",
        "sub/../../secret.csv",
        str(root / "secret.csv"),
        "/etc/passwd",
        "link_out.csv",
        "dir_out/secret.csv",
        "~/secret.csv",
        "..\\secret.csv",
        "a.csv\x00.txt",
        "",
        "  ",
        "C:/secret.csv",
        "sub",
        "nonexistent.csv",
        None,
        42,
    ]
    with caplog.at_level(logging.WARNING, logger="ahrs_viz.replay.folders"):
        for name in bad:
            with pytest.raises(UnsafePath):
                resolve_in(allowed, name)
    assert sum("refused" in r.getMessage() for r in caplog.records) == len(bad)


def test_the_browser_lists_only_what_it_may_open(folders):
    fs, root = folders
    allowed = fs[0].path
    os.symlink(root / "secret.csv", allowed / "link_out.csv")
    os.symlink(root, allowed / "dir_out")
    names = [e.name for e in list_recordings(fs)]
    assert names == ["a.csv", "sub/b.csv.gz"]
    listed = replay_folders(["~/nowhere", "rel"], cwd=root)
    assert [f.label for f in listed][:2] == ["~/nowhere", "rel"] and listed[1].path == root / "rel"
    assert {f.label for f in listed} >= {"recordings", "shipped"}


def test_the_browser_opens_a_listed_file_and_refuses_anything_else(dash, folders, caplog):
    tl = dash.timeline
    before = dash.pipeline.session
    with caplog.at_level(logging.WARNING, logger="ahrs_viz.dashboard.timeline"):
        for key in ("../secret.csv", "mine: ../secret.csv", "mine: /etc/passwd", str(folders[1] / "secret.csv")):
            assert not tl.open_entry(key)
            assert dash.pipeline.session is before
            assert "could not open" in tl.message
    assert any("refused" in r.getMessage() for r in caplog.records)
    assert tl.open_entry("mine: sub/b.csv.gz")
    s = dash.pipeline.session
    assert s is not before and len(s) == 600 and s.filters == ["decoupled", "mahony"]
    dash.refresh()
    assert tl.slider.max == pytest.approx(round(s.duration, 2))


def test_dragging_the_slider_moves_every_view_and_play_resumes_there(dash):
    player, tl = dash.pipeline, dash.timeline
    tl.scrub(9.0)
    vm = dash.refresh()
    i = player.session.index_at(9.0)
    assert vm.wxyz == pytest.approx(tuple(player.session.tracks["decoupled"].q[i]), abs=1e-9)
    assert dash.body.wxyz == pytest.approx(vm.wxyz, abs=1e-6)
    assert "0:09.00" in tl.status_html.content
    assert 'data-t="9.000"' in tl.strip_html.content
    assert dash.last_snapshot.flags["mag_disturbed"]  # 9 s is inside the disturbance
    data = dash.refresh_plots()
    assert data["attitude"][0][-1] == 0.0 and data["attitude"][0][0] == pytest.approx(-9.0, abs=0.02)  # back to 0 s
    assert len(data["error"]) == 1 + 3 + 1  # t; total, heading, inclination; the compared filter's total
    tl.press("play")
    assert player.playing and tl.player.position() >= 9.0
    time.sleep(0.3)
    assert 9.05 < player.position() < 10.0
    tl.press("pause")
    for button, expected in (("+1", 1), ("−1", -1)):
        i0 = player.index()
        tl.press(button)
        assert player.index() == i0 + expected
    t0 = player.position()
    tl.press("+1 s")
    assert player.position() == pytest.approx(t0 + 1.0)
    tl.press("marker »")
    assert player.position() == pytest.approx(next(m.start for m in player.session.markers if m.start > t0 + 1.0))
    tl.press("« marker")
    tl.set_speed(10.0)
    assert player.speed == 10.0
    tl.jump(0)
    assert player.position() == player.session.markers[0].start


def test_the_controls_show_the_filters_the_replay_runs(dash):
    player = dash.pipeline
    assert dash.compare_boxes["mahony"].value  # compared from the start (as --compare does)
    player.set_compare(["dcm"])  # from elsewhere than the checkboxes: they follow
    dash.refresh()
    assert dash.compare_boxes["dcm"].value and not dash.compare_boxes["mahony"].value
    assert player.compare_names == ["dcm"]  # and following did not change what is compared


def test_the_range_sets_the_charts_and_the_metrics_column(dash):
    tl, s = dash.timeline, dash.pipeline.session
    tl.set_range(*DISTURBED)
    m = s.metrics("mahony", *DISTURBED)
    assert f"{m['total_rmse_deg']:.2f}" in tl.metrics.content
    assert f"{s.metrics('mahony')['total_rmse_deg']:.2f}" in tl.metrics.content
    tl.refresh_slow()
    assert "0:08.0 to 0:10.0" in tl.charts_html.content and 'id="charts-now"' not in tl.charts_html.content
    tl.scrub(9.0)
    time.sleep(0.7)
    tl.refresh_slow()
    assert 'id="charts-now"' in tl.charts_html.content


def test_export_from_the_gui_writes_the_range_into_the_first_configured_folder(dash, folders):
    tl = dash.timeline
    tl.set_range(2.0, 4.0)
    out = tl.export("CSV")
    assert out is not None and out.parent == folders[0][0].path and out.name == "events_2-4s.csv"
    assert len(open_replay(out)) == 201
    assert tl.export("CSV").name == "events_2-4s-2.csv"  # never overwrites
    assert tl.export("recording") is None and "only a recording" in tl.message
    page = tl.export("3D HTML")
    assert page.stat().st_size > 100_000 and "__VISER_EMBED_DATA__" in page.read_text()
    assert "mine: events_2-4s.csv" in tl.entries


def test_timeline_drawing_functions():
    assert fmt_time(83.456) == "1:23.46" and fmt_time(3725) == "1:02:05" and fmt_time(59.999) == "1:00.00"
    assert nice_ticks(0, 169, 6) == [0, 30, 60, 90, 120, 150]
    s = session_from_data(events_data(), ["default"])
    strip = strip_svg(s.markers, s.duration, 5.0, (0.0, s.duration))
    assert strip.count("<rect") == 2 + len(s.markers) and "magnetic disturbance" in strip
    svg = error_charts_svg(s, 0.0, s.duration, now=3.0)
    assert svg.count("<path") == 3 and 'id="charts-now"' in svg
    nodata = session_from_data(
        events_data().__class__(t=np.arange(10) / 10, gyr=np.zeros((10, 3)), acc=np.tile([0, 0, -9.81], (10, 1))),
        ["default"],
    )
    assert error_charts_svg(nodata, 0, 1) == "" and "No reference" in metrics_html(nodata, 0, 1)


def test_replay_settings_are_validated():
    with pytest.raises(ConfigError, match=r"x.yaml: replay: folders\[1\]"):
        from_dict(Settings, {"replay": {"folders": ["ok", ""]}}, "x.yaml")
    with pytest.raises(ConfigError, match="replay.speed"):
        from_dict(Settings, {"replay": {"speed": 50}}, "x.yaml")
    assert from_dict(Settings, {"replay": {"folders": ["~/flights"]}}, "x.yaml").replay.folders == ("~/flights",)


def test_export_command_and_its_errors(tmp_path, capsys):
    src = tmp_path / "e.csv"
    write_csv(src, events_data())
    out = tmp_path / "part.csv"
    assert main(["export", str(src), "--from", "5", "--to", "6", "-o", str(out)]) == 0
    assert len(open_replay(out)) == 101
    assert main(["export", str(src), "--from", "5", "--to", "6", "-o", str(out)]) == 1
    assert "exists already" in capsys.readouterr().err
    assert main(["export", str(src), "-o", str(tmp_path / "x.rec")]) == 1
    assert "only a recording" in capsys.readouterr().err
    assert main(["export", str(src), "--from", "9", "--to", "2", "-o", str(tmp_path / "y.csv")]) == 1
    assert main(["export", str(src), "-o", str(tmp_path / "y.txt")]) == 1
    html_out = tmp_path / "p.html"
    assert main(["export", str(src), "--from", "5", "--to", "7", "--compare", "mahony", "-o", str(html_out)]) == 0
    assert html_out.read_text().count("__VISER_EMBED_DATA__") == 1


def test_replay_command_serves_the_timeline(tmp_path):
    import threading

    src = tmp_path / "e.csv"
    write_csv(src, events_data())
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "ahrs_viz", "replay", str(src), "--no-browser", "--port", "0", "--compare", "mahony"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(proc.stderr), daemon=True)
    reader.start()
    try:
        url = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and url is None:
            line = proc.stdout.readline()
            if "dashboard at http" in line:
                url = line.split("dashboard at ")[1].split()[0]
        assert url, "".join(err)
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        while time.monotonic() < deadline and not any("compared with" in e for e in err):
            time.sleep(0.1)
    finally:
        proc.terminate()
        proc.wait(timeout=20)
        reader.join(5)
    text = "".join(err)
    assert "1950 samples, 20.0 s, read in" in text  # served before the filters ran, then their estimates
    assert "estimates ready" in text and "4 markers" in text
    assert "compared with mahony" in text and "stopping" in text  # SIGTERM stops it cleanly
