"""Who can connect and what they can do: the dashboard binds 127.0.0.1 unless told otherwise (and warns
when told), never opens a share tunnel, and a browser (or anything speaking viser's websocket) can
only watch and use the controls as they are shown. Nothing it sends reads or writes a file, nor
breaks the session for the others."""

import logging
import os
import re
import socket
import time
from pathlib import Path

import numpy as np
import pytest
from cli_proc import Cli
from test_live import motion, wait_for
from viser import _messages
from viser_wire import WireClient

from ahrs_viz.dashboard import security
from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.dashboard.view import view_model
from ahrs_viz.pipeline import Pipeline, Snapshot
from ahrs_viz.sensors.device import Device
from ahrs_viz.sources.replay import ReplaySource

ROOT = Path(__file__).resolve().parent.parent
HOSTILE = [
    None,
    True,
    -1,
    1e308,
    -1e308,
    float("nan"),
    float("inf"),
    "x" * 5000,
    "../../../../etc/passwd",
    "/etc/passwd",
    "a\x00b",
    [1, 2, 3],
    {"a": 1},
    "default",
    "board",
    0.5,
]


def _served():
    pipeline = Pipeline(ReplaySource(motion(seconds=10.0, omega=(0.2, 0.1, 0.3))), "dcm").start()
    d = Dashboard(pipeline, host="127.0.0.1", port=0).start()
    yield d
    d.stop()
    pipeline.stop()


@pytest.fixture
def dash():
    """A dashboard of its own, for a test that changes it or connects a client."""
    yield from _served()


@pytest.fixture(scope="module")
def served():
    """One dashboard for the module's requests that are refused or only read (paths, host names,
    foreign origins): they change nothing and connect no client, and a start and stop costs half a second."""
    yield from _served()


def listening(port: int) -> list[str]:
    """Local addresses listening on ``port`` (Linux /proc/net/tcp and tcp6)."""
    out = []
    for name in ("tcp", "tcp6"):
        try:
            rows = Path(f"/proc/net/{name}").read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            addr, p = local.split(":")
            if int(p, 16) == port and state == "0A":  # LISTEN
                out.append(addr)
    return out


def test_the_dashboard_listens_on_127_0_0_1_only_by_default(served):
    addrs = listening(served.port)
    if not addrs:
        pytest.skip("no /proc/net/tcp here")
    assert addrs == ["0100007F"]  # 127.0.0.1, little-endian hex
    assert served.url.startswith("http://127.0.0.1:")


def test_binding_elsewhere_warns_admits_the_allowed_host_and_hostile_requests_print_no_traceback():
    # the README's classroom command: one process for what --host and --allow-host do through the CLI
    with Cli(
        "demo", "--host", "0.0.0.0", "--port", "0", "--no-browser", "--allow-host", "lab-pc.school.example"
    ) as proc:
        port = int(proc.url(timeout=60).rstrip("/").rsplit(":", 1)[1])
        for path in TRAVERSALS:
            assert b"root:" not in http_get(port, path)
        # not a name of this machine: answered because it is allowed; another name is refused
        assert status(raw_request(port, b"GET / HTTP/1.1\r\nHost: lab-pc.school.example\r\n\r\n")) == 200
        assert status(raw_request(port, b"GET / HTTP/1.1\r\nHost: evil.example\r\n\r\n")) == 403
        with WireClient(f"http://127.0.0.1:{port}/") as c:
            c.send(_messages.ShareUrlRequest())
            c.send(_messages.GuiUpdateMessage(uuid="no-such-control", updates={"value": "../../x"}))
            proc.wait_for_text("share-tunnel request", timeout=30, stream="err")  # (logged as it is refused)
        assert proc.stop() == 0
        err = proc.stderr
    assert "warning: binding 0.0.0.0: anyone who can reach this machine" in err
    assert f"on port {port} can watch" in err  # the port bound (asked: 0)
    assert "Traceback" not in err and "Traceback" not in proc.stdout
    assert "share-tunnel request" in err and "refused a request" in err  # logged


def test_no_share_button_and_no_tunnel_for_a_client_that_asks(dash, monkeypatch, caplog):
    import viser._viser

    made = []
    monkeypatch.setattr(viser._viser, "ViserTunnel", lambda *a, **kw: made.append(a))
    with caplog.at_level(logging.WARNING), WireClient(dash.url) as c:
        wait_for(lambda: c.theme is not None, what="the theme")
        assert c.theme["show_share_button"] is False
        c.send(_messages.ShareUrlRequest())  # what the hidden button would send
        wait_for(lambda: dash.guard.refused, what="the refusal")
        assert dash.server.request_share_url() is None  # nor from inside the process
    assert not made
    assert any("share-tunnel request" in r.getMessage() for r in caplog.records)


def test_no_code_path_asks_for_a_share_url():
    hits = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in (ROOT / "ahrs_viz").rglob("*.py")
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if re.search(r"request_share_url\(|share\s*=\s*True|ViserTunnel|show_share_button\s*=\s*True", line)
    ]
    assert all(h.startswith("ahrs_viz/dashboard/security.py:") for h in hits), hits  # (where it is refused)


def test_hostile_control_updates_are_refused_logged_and_change_nothing(dash, caplog):
    gui = dash.server.gui
    handles = list(gui._gui_input_handle_from_uuid.values())
    before = {id(h): (h.value, h.disabled, h.label) for h in handles}
    filter_name, model = dash.pipeline.filter_name, dash.model
    with caplog.at_level(logging.WARNING), WireClient(dash.url) as c:
        wait_for(lambda: len(dash.server.get_clients()) == 1, what="the client")
        for h in handles:
            for v in HOSTILE:
                if security.Guard(dash.server).check_update(h, {"value": v}) == "":
                    continue  # a value the page itself could send: allowed
                c.set_gui(h, v)
            c.send(_messages.GuiUpdateMessage(uuid=h._impl.uuid, updates={"disabled": True}))
            c.send(_messages.GuiUpdateMessage(uuid=h._impl.uuid, updates={"value": 1, "label": "hacked"}))
        c.send(
            _messages.FileTransferStartUpload(
                source_component_uuid=dash.filter_dd._impl.uuid,
                transfer_uuid="t1",
                filename="../../x",
                mime_type="x",
                part_count=1000,
                size_bytes=10**9,
            )
        )
        n = 2 * len(handles) + 1
        wait_for(lambda: dash.guard.refused[min(dash.guard.refused)] >= n, timeout=30, what="every refusal")
        updates = dash.updates
        wait_for(lambda: dash.updates > updates + 5, what="the refresh going on")
    for h in handles:
        value, disabled, label = before[id(h)]
        assert (h.disabled, h.label) == (disabled, label)
        assert h.value == value or isinstance(value, bool), label  # (a checkbox may take True or False)
    assert dash.pipeline.filter_name == filter_name and dash.model == model
    assert dash.pipeline.running and dash._thread.is_alive()
    assert not dash.server.gui._current_file_upload_states
    logged = [r.getMessage() for r in caplog.records if r.name == security.log.name]
    assert any("is not one of its options" in m for m in logged) and any("is not finite" in m for m in logged)


def test_allowed_updates_still_work(dash):
    with WireClient(dash.url) as c:
        c.set_gui(dash.filter_dd, "mahony")
        wait_for(lambda: dash.pipeline.filter_name == "mahony", what="the filter switched")
        c.set_gui(dash.model_dd, "board")
        wait_for(lambda: dash.model == "board", what="the model switched")
    assert not dash.guard.refused


def http_get(port: int, path: bytes) -> bytes:
    """A raw HTTP request, the path sent exactly as given (urllib would normalise it)."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(b"GET " + path + b" HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
        data = b""
        while True:
            chunk = s.recv(65536)
            if not chunk:
                return data
            data += chunk


TRAVERSALS = [
    b"/../../../../etc/passwd",
    b"/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
    b"/..%2f..%2f..%2fetc%2fpasswd",
    b"//etc/passwd",
    b"/static/../../../etc/passwd",
    b"/..\\..\\..\\etc\\passwd",
    b"/index.html%00.png",
    b"/" + b"a" * 5000,
    b"/assets/%2e%2e/%2e%2e/pyproject.toml",
]


@pytest.mark.parametrize("path", TRAVERSALS)
def test_the_web_server_serves_no_file_outside_its_own(served, path):
    reply = http_get(served.port, path)
    assert b"root:" not in reply and b"[project]" not in reply
    status = reply.split(b"\r\n", 1)[0]
    assert re.match(rb"HTTP/1\.[01] ([45]\d\d|200)", status), status  # (viser: 500 for a name too long)
    if b" 200" in status:  # viser answers unknown paths with its page
        assert b"<html" in reply.lower()


def test_status_text_from_outside_cannot_inject_html_or_markdown():
    evil = "<img src=x onerror=alert(1)>|[click](http://evil.example)![t](http://evil.example/t.png)\n| row |"
    src = {k: evil for k in ("kind", "name", "port", "protocol", "state", "last_bad_reason", "recording", "note")}
    src.update(bad_lines=3, baud=evil)
    vm = view_model(Snapshot(source=src, filter_name="dcm"))
    md = vm.status_md
    assert "<img" not in md and not re.search(r"(?<!\\)\]\(", md) and not re.search(r"(?<!\\)!(?<!\\)\[", md)
    assert all(line.count("|") - line.count("\\|") == 3 for line in md.splitlines())  # one row per line


def test_a_device_cannot_name_a_file_as_its_profile():
    d = Device("raw", None, explicit=False)
    for board in ("../../../../etc/passwd", "/etc/passwd", "minimu9-v5/../../x", "a\x00b"):
        d.feed(b"#ahrs-viz-raw v1 board=" + board.encode(), 0.0)
        assert d.profile is None and "not a shipped profile" in d.status()["note"]
    r = d.feed(b"$RAW,1,0,0,0,0,0,-9.8,20,0,40", 0.01)
    assert r.sample is not None and np.allclose(r.sample.acc, [0, 0, -9.8])


def test_refusals_from_a_flooding_client_are_counted_not_logged_without_end(dash, caplog):
    with caplog.at_level(logging.WARNING), WireClient(dash.url) as c:
        for _ in range(300):
            c.set_gui(dash.filter_dd, "nope")
        wait_for(lambda: sum(dash.guard.refused.values()) >= 300, timeout=30, what="the refusals")
        time.sleep(0.2)
    logged = [r for r in caplog.records if r.name == security.log.name]
    assert len(logged) <= security.LOG_FIRST + 1


# --------------------------------------------------------------------------- paths (the replay's browser)

PATH_ATTEMPTS = [
    "../secret.csv",
    "mine: ../secret.csv",
    "mine: ../../../../etc/passwd",
    "mine: /etc/passwd",
    "/etc/passwd",
    "mine: link_out.csv",
    "mine: dir_out/secret.csv",
    "mine: a.csv\x00.txt",
    "mine: ..\\secret.csv",
    "mine: ~/secret.csv",
    "mine: " + "x" * 5000 + ".csv",
    "",
    None,
    7,
]


def test_a_browser_cannot_open_or_write_a_file_outside_the_recordings_folders(tmp_path, caplog):
    from replay_data import events_data

    from ahrs_viz.formats.plain_csv import write_csv
    from ahrs_viz.replay import Player, session_from_data
    from ahrs_viz.replay.folders import Folder

    allowed, outside = tmp_path / "allowed", tmp_path / "outside"
    allowed.mkdir()
    outside.mkdir()
    d = events_data()
    write_csv(allowed / "a.csv", d.slice(0, 300))
    write_csv(allowed / ("long" + "n" * 200 + ".csv"), d.slice(0, 300))  # a long but legal name
    (outside / "secret.csv").write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,-9.81\n")
    os.symlink(outside / "secret.csv", allowed / "link_out.csv")
    os.symlink(outside, allowed / "dir_out")
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")}
    player = Player(session_from_data(d, ["default"]), playing=False)
    dash = Dashboard(player, host="127.0.0.1", port=0, folders=[Folder("mine", allowed, configured=True)])
    tl = dash.timeline
    try:
        assert sorted(tl.entries) == ["mine: a.csv", f"mine: long{'n' * 200}.csv"]  # no symlink out listed
        with caplog.at_level(logging.WARNING), WireClient(dash.url) as c:
            wait_for(lambda: len(dash.server.get_clients()) == 1, what="the client")
            shown = tl.files_dd.value
            for name in PATH_ATTEMPTS:
                c.set_gui(tl.files_dd, name)
            for kind in ("../../evil.csv", "/tmp/evil", "CSV\x00", "recording/../x"):
                c.set_gui(tl.export_bg, kind)
            wait_for(lambda: sum(dash.guard.refused.values()) >= len(PATH_ATTEMPTS) + 4, what="every refusal")
            assert tl.files_dd.value == shown
            c.set_gui(tl.files_dd, "mine: a.csv")  # a listed file: opened
            wait_for(lambda: tl.files_dd.value == "mine: a.csv", what="the choice")
            c.set_gui(tl.open_btn, True)
            wait_for(lambda: "opened" in tl.message, what="the file opened")
            c.set_gui(tl.export_bg, "CSV")  # an export: into the folder, under a safe new name
            wait_for(lambda: "wrote" in tl.message, timeout=30, what="the export")
    finally:
        dash.stop()
    for name in PATH_ATTEMPTS:  # the timeline's own check, had a value got past the controls' guard
        assert not tl.open_entry(name)
    new = [p for p in tmp_path.rglob("*") if p not in before]
    assert new and all(p.parent == allowed for p in new), new
    assert all(p.stat().st_mtime_ns == t for p, t in before.items() if p.is_file() and not p.is_symlink())
    logged = [r.getMessage() for r in caplog.records]
    assert sum("refused from browser client" in m for m in logged) >= len(PATH_ATTEMPTS)


# --------------------------------------------------------------------------- paths (the calibration's save)


def test_the_save_calibration_button_writes_only_device_profiles_inside_the_allowed_folders(
    tmp_path, monkeypatch, caplog
):
    work, outside = tmp_path / "work", tmp_path / "outside"
    (work / ".ci").mkdir(parents=True)
    outside.mkdir()
    monkeypatch.chdir(work)
    (work / "settings.yaml").write_text("dashboard:\n  refresh_hz: 30\n")  # YAML, but no device profile
    (work / ".ci" / "build.yaml").write_text("steps: []\n")
    (outside / "x.yaml").write_text("name: keep\n")
    os.symlink(outside, work / "link")
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    dash = Dashboard(Pipeline(ReplaySource(motion(seconds=2.0)), "dcm"), host="127.0.0.1", port=0)
    panel = dash.calib
    rng = np.random.default_rng(0)
    u = rng.normal(size=(3000, 3))
    panel.model.set_mode("magnetometer")
    panel.model.mag.feed(40.0 * u / np.linalg.norm(u, axis=1, keepdims=True) + [5.0, -3.0, 2.0])
    assert panel.model.mag.try_fit(now=1e9) is not None
    panel.save_mag_btn.disabled = False
    attempts = [
        "../outside/x.yaml",
        str(outside / "x.yaml"),
        "/etc/ahrs.yaml",
        "link/x.yaml",
        "settings.yaml",
        ".ci/build.yaml",
        "sub/../../outside/x.yaml",
        "a\x00b.yaml",
        "board.txt",
        "x" * 5000 + ".yaml",
    ]
    try:
        with caplog.at_level(logging.WARNING), WireClient(dash.url) as c:
            wait_for(lambda: len(dash.server.get_clients()) == 1, what="the client")
            for text in attempts:
                c.set_gui(panel.path_txt, text)
                c.set_gui(panel.save_mag_btn, True)
                time.sleep(0.05)
            c.set_gui(panel.path_txt, "<img src=x onerror=alert(1)>.yaml")  # inside: allowed, shown as text
            c.set_gui(panel.save_mag_btn, True)
            wait_for(lambda: (work / "<img src=x onerror=alert(1)>.yaml").exists(), what="the odd but inner name")
            wait_for(lambda: "written to" in panel.save_md.content, what="the message")
            assert "<img" not in panel.save_md.content
            c.set_gui(panel.path_txt, "board.yaml")
            c.set_gui(panel.save_mag_btn, True)
            wait_for(lambda: (work / "board.yaml").exists(), what="the profile")
    finally:
        dash.stop()
    for p, content in before.items():
        assert p.read_bytes() == content, p  # nothing that was there changed
    new = sorted(p.name for p in tmp_path.rglob("*") if p.is_file() and p not in before)
    assert new == ["<img src=x onerror=alert(1)>.yaml", "board.yaml"]
    logged = " ".join(r.getMessage() for r in caplog.records)
    for why in ("outside the folders", "not a device profile", "a hidden file", "not a file name", ".yaml file"):
        assert why in logged, why
    assert "refused from browser client" in logged  # (the 5000 characters, by the controls' guard)


# --------------------------------------------------------------------------- who may connect: Host and Origin


def raw_request(port: int, head: bytes) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(head)
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
        return data


def upgrade(port: int, host: bytes, origin: bytes | None) -> bytes:
    import viser

    return raw_request(
        port,
        b"GET / HTTP/1.1\r\nHost: " + host + b"\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
        b"Sec-WebSocket-Protocol: viser-v"
        + viser.__version__.encode()
        + b"\r\n"
        + (b"" if origin is None else b"Origin: " + origin + b"\r\n")
        + b"\r\n",
    )


def status(reply: bytes) -> int:
    return int(reply.split(b" ", 2)[1])


@pytest.mark.parametrize(
    "host",
    [b"evil.example", b"evil.example:8080", b"127.0.0.1.evil.example", b"localhost.evil", b"10.0.0.1", b"", b"x" * 400],
)
def test_a_request_for_another_host_name_gets_no_page(served, host):
    reply = raw_request(served.port, b"GET / HTTP/1.1\r\nHost: " + host + b"\r\nConnection: close\r\n\r\n")
    assert status(reply) == 403 and b"<html" not in reply.lower()
    assert status(upgrade(served.port, host, None)) == 403


@pytest.mark.parametrize("host", [b"127.0.0.1", b"localhost", b"LOCALHOST.", b"[::1]"])
def test_the_page_is_served_for_the_names_of_this_machine(dash, host):
    host += b":%d" % dash.port
    reply = raw_request(dash.port, b"GET / HTTP/1.1\r\nHost: " + host + b"\r\nConnection: close\r\n\r\n")
    assert status(reply) == 200
    assert status(upgrade(dash.port, host, b"http://" + host)) == 101


@pytest.mark.parametrize(
    "origin",
    [
        b"http://evil.example",
        b"https://127.0.0.1.evil.example",
        b"null",
        b"http://127.0.0.1:1",
        b"file://",
        b"http://localhost:%d",
    ],
)
def test_a_websocket_from_another_sites_page_is_refused(served, origin):
    if b"%d" in origin:
        origin = origin % served.port  # localhost is this machine, but not the page's own origin (127.0.0.1)
    reply = upgrade(served.port, b"127.0.0.1:%d" % served.port, origin)
    assert status(reply) == 403
    assert not served.server.get_clients()


def test_allow_host_admits_a_classroom_name():
    pipeline = Pipeline(ReplaySource(motion(seconds=2.0)), "dcm")
    d = Dashboard(pipeline, host="127.0.0.1", port=0, allow_hosts=["Lab-PC.school.example"])
    try:
        host = b"lab-pc.school.example:%d" % d.port
        assert status(raw_request(d.port, b"GET / HTTP/1.1\r\nHost: " + host + b"\r\n\r\n")) == 200
        assert status(upgrade(d.port, host, b"http://" + host)) == 101
        assert status(raw_request(d.port, b"GET / HTTP/1.1\r\nHost: evil.example\r\n\r\n")) == 403
    finally:
        d.stop()


def test_the_host_rules_by_bound_address():
    names = security.allowed_hosts("0.0.0.0")
    assert socket.gethostname().lower() in names and "localhost" in names
    assert security.host_ok("192.168.7.9:8080", "0.0.0.0", names)  # an address it answers on: no rebinding
    assert not security.host_ok("evil.example", "0.0.0.0", names)
    local = security.allowed_hosts("127.0.0.1")
    assert socket.gethostname().lower() not in local or socket.gethostname().lower() == "localhost"
    assert not security.host_ok("192.168.7.9", "127.0.0.1", local)
    assert security.host_ok("[::1]:80", "127.0.0.1", local)
