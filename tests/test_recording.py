import numpy as np
import pytest

from ahrs_viz import formats
from ahrs_viz.errors import FormatError
from ahrs_viz.formats import recording
from ahrs_viz.sensors.protocols import raw


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_escape_is_lossless_for_every_byte():
    data = bytes(range(256)) + b"\\x41\\\\"
    text = recording.escape(data)
    assert text.isascii() and "\n" not in text and "\r" not in text
    assert recording.unescape(text.encode()) == data


def test_round_trip_keeps_every_line_and_decodes_the_same(tmp_path):
    path = tmp_path / "r.rec"
    rng = np.random.default_rng(0)
    lines = []
    clock = FakeClock()
    with recording.RecordingWriter(path, protocol="raw", port="/dev/ttyACM0", baud=115200, clock=clock) as w:
        w.write_event(clock.now, "connected")
        for i in range(200):
            clock.now += 0.01
            line = raw.encode(
                i * 0.01, rng.normal(size=3), [0, 0, -9.81] + rng.normal(size=3) * 0.01, [20, 0, 40], 25.0
            )
            lines.append(line)
            w.write_line(clock.now, line)
        clock.now += 0.01
        w.write_line(clock.now, b"\x00\xffgarbage\\", bad=True)
    rec = recording.read_recording(path)
    assert rec.header["protocol"] == "raw" and rec.header["port"] == "/dev/ttyACM0" and rec.header["baud"] == "115200"
    assert "start" in rec.header
    assert [e.payload for e in rec.device_lines()] == lines + [b"\x00\xffgarbage\\"]
    assert rec.entries[0].kind == "E" and rec.entries[-1].kind == "B"
    assert rec.entries[1].t == pytest.approx(0.01, abs=1e-6)
    data = formats.load(path)
    assert data.meta["format"] == "recording"
    assert len(data) == 200 and data.meta["bad_lines"] == 1
    assert np.allclose(data.t, np.arange(200) * 0.01)
    assert np.allclose(data.acc[:, 2], -9.81, atol=0.1)
    assert np.allclose(data.temp, 25.0)


def test_file_cut_mid_line_opens_up_to_the_last_whole_line(tmp_path):
    path = tmp_path / "r.rec"
    clock = FakeClock()
    with recording.RecordingWriter(path, protocol="raw", clock=clock) as w:
        for i in range(10):
            clock.now += 0.01
            w.write_line(clock.now, raw.encode(i * 0.01, [0, 0, 0], [0, 0, -9.81], [20, 0, 40]))
    whole = path.read_bytes()
    path.write_bytes(whole[:-7])  # the writer died mid-line
    rec = recording.read_recording(path)
    assert len(list(rec.device_lines())) == 9
    assert len(rec.warnings) == 1 and "mid-line" in rec.warnings[0]
    nlines = whole.count(b"\n")
    assert f":{nlines}:" in rec.warnings[0]
    assert len(formats.load(path)) == 9


def test_writer_flushes_at_least_every_half_second(tmp_path):
    path = tmp_path / "r.rec"
    clock = FakeClock()
    w = recording.RecordingWriter(path, protocol="raw", clock=clock)
    header_size = path.stat().st_size
    w.write_line(clock.now, b"$RAW,0,0,0,0,0,0,-9.8,1,0,0")
    assert path.stat().st_size == header_size  # buffered: appending is cheap
    clock.now += 0.5
    w.maybe_flush()  # called by the source even when no line arrives
    assert path.stat().st_size > header_size
    w.close()


def test_refuses_to_overwrite_and_unknown_version(tmp_path):
    path = tmp_path / "r.rec"
    recording.RecordingWriter(path, protocol="raw").close()
    with pytest.raises(Exception, match="exists"):
        recording.RecordingWriter(path, protocol="raw")
    path.write_text("# ahrs-viz recording v9\n")
    with pytest.raises(FormatError, match="v9"):
        recording.read_recording(path)


def test_raw_decoder_counts_bad_lines_and_never_raises():
    d = raw.RawDecoder()
    for line in [b"$RAW,1,2", b"junk", b"$RAW,a,b,c,d,e,f,g,h,i,j", b"\xff" * 1000, b"$RAW,10,0,0,0,0,0,-9.8,nan,0,0"]:
        d.feed(line, 0.0)
    assert d.bad == 4 and d.samples == 1
    assert d.last_reason
