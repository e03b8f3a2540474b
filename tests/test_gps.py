"""NMEA 0183 decoding: GGA, RMC and VTG into position, ground speed and course; quirks counted, never raised."""

import datetime as dt
import functools
import operator
import threading
from pathlib import Path

import numpy as np
import pytest

from ahrs_viz.formats import gps as gpsfiles
from ahrs_viz.sensors import gps
from ahrs_viz.sources.gps import GpsSource

QUIRKS = Path(__file__).parent / "data" / "gps_quirks.nmea"


def sentence(body, lower=False):
    check = functools.reduce(operator.xor, body.encode(), 0)
    return f"${body}*{check:02x}" if lower else f"${body}*{check:02X}"


@pytest.fixture(scope="module")
def track():
    return gpsfiles.read_nmea(QUIRKS)


def test_a_log_with_real_world_quirks_is_parsed_or_counted(track):
    c = track.counters
    # 23 lines, one blank: 8 fixes; 6 damaged; 3 no-fix sentences from the start-up; 5 other types
    assert (c["lines"], c["fixes"], c["bad"], c["no_fix"], c["ignored"]) == (22, 8, 6, 3, 5)
    assert track.reasons == {
        "bad checksum": 1,
        "no checksum": 1,
        "RMC: spd_over_grnd '2x.6' is not a number": 1,
        "RMC: fix claimed but the position is empty": 1,
        "GGA: position '4717.1x900','00833.92100' is not ddmm.mmm": 1,
        "not an NMEA sentence (no '$')": 1,
    }
    assert track.sentence == ["RMC", "VTG", "GGA", "RMC", "VTG", "GGA", "RMC", "RMC"]


def test_speed_course_and_position_in_si_units(track):
    # GNRMC 22.4 kn, course 84.4° true; GNVTG 41.5 km/h (the km/h field wins over knots)
    assert track.speed_mps[3] == pytest.approx(22.4 * 1852 / 3600)
    assert track.speed_mps[4] == pytest.approx(41.5 / 3.6)
    assert track.course_deg[3] == pytest.approx(84.4) and track.course_deg[4] == pytest.approx(84.4)
    assert track.lat_deg[0] == pytest.approx(47 + 17.11437 / 60) and track.lon_deg[0] == pytest.approx(
        8 + 33.91522 / 60
    )
    assert track.alt_m[2] == pytest.approx(499.6)
    assert track.speed_mps[6] == 0.0 and np.isnan(track.course_deg[6])  # empty course stays unknown


def test_timestamps_are_utc_with_the_rmc_date_across_midnight(track):
    t0 = dt.datetime(2024, 12, 9, 23, 59, 58, tzinfo=dt.timezone.utc).timestamp()
    assert track.t[0] == pytest.approx(t0)
    assert track.t[1] == track.t[0]  # VTG carries no time: that of the sentence before it
    assert track.t[5] == pytest.approx(t0 + 2.0)  # the GGA at 00:00:00 still carried 9 December's date
    assert np.all(np.diff(track.t) >= 0)
    # 22.4 kn at 23:59:59, 0 kn at 00:00:01
    assert track.speed_at(t0 + 2.0) == pytest.approx(track.speed_mps[3] / 2, rel=0.01)
    assert np.isnan(track.speed_at(t0 - 10.0))


def test_live_lines_take_the_host_time_and_merge_into_the_state():
    d = gps.NmeaDecoder()
    assert d.feed(sentence("GPGGA,,,,,,0,00,99.99,,,,,,"), 10.0) is None and not d.state.fix
    fix = d.feed(sentence("GNGGA,120000.00,5230.000,N,01320.000,E,1,09,0.9,40.0,M,40.0,M,,").encode(), 11.0)
    assert fix.t == 11.0 and fix.talker == "GN" and fix.satellites == 9 and fix.hdop == pytest.approx(0.9)
    assert isinstance(fix.utc, dt.time)  # no RMC date yet
    d.feed(sentence("GPVTG,270.0,T,,M,10.0,N,18.52,K,A"), 11.1)
    s = d.state
    assert s.fix and s.lat_deg == pytest.approx(52.5) and s.speed_mps == pytest.approx(18.52 / 3.6)
    assert s.course_deg == 270.0 and (s.t_position, s.t_velocity) == (11.0, 11.1)
    for bad in (
        b"\xff\xfe\x00\x01",
        "$GPGGA,1*00",
        "$" + "A" * 300,
        sentence("GPRMC,120001,A,5230.000,Q,01320.000,E,1,1,010101,,"),
    ):
        assert d.feed(bad, 12.0) is None
    assert d.bad == 4 and d.fixes == 2 and d.no_fix == 1
    assert "hemisphere" in d.last_reason


def test_gps_source_reads_a_second_serial_port_and_reconnects():
    import serial

    port = serial.serial_for_url("loop://", timeout=0.02)
    port.write(
        (
            sentence("GPRMC,120000,A,5230.000,N,01320.000,E,10.0,90.0,010125,,")
            + "\r\n"
            + sentence("GPGSV,1,1,00")
            + "\r\n$GPRMC,broken\r\n"
            + sentence("GPVTG,90.0,T,,M,10.0,N,18.52,K,A")
            + "\r\n"
        ).encode()
    )
    opened = []

    def open_port():
        opened.append(1)
        if len(opened) == 1:
            raise serial.SerialException("could not open port /dev/ttyUSB1")
        return port

    src = GpsSource("/dev/ttyUSB1", 4800, clock=iter(range(100)).__next__, reconnect_s=0.01, open_port=open_port)
    assert src.status()["state"].startswith("waiting")
    stop = threading.Event()
    fixes = []
    for fix in src.fixes(stop):
        fixes.append(fix)
        if len(fixes) == 2:
            stop.set()
    assert [f.sentence for f in fixes] == ["RMC", "VTG"] and fixes[0].t < fixes[1].t
    st = src.status()
    assert st["kind"] == "gps" and st["reconnects"] == 1 and st["bad_lines"] == 1 and st["fixes"] == 2
    assert st["speed_mps"] == pytest.approx(18.52 / 3.6) and st["course_deg"] == 90.0
    src.close()
    assert not port.is_open


def test_a_missing_file_is_a_user_error(tmp_path):
    from ahrs_viz.errors import UserError

    with pytest.raises(UserError, match="no such file"):
        gpsfiles.read_nmea(tmp_path / "none.nmea")
