"""The World Magnetic Model: published WMM2025 test values, and the location/date edges."""

import datetime as dt

import numpy as np
import pytest

from ahrs_viz import earth

# From the WMM2025 test-value table (NOAA NCEI / BGS, distributed with the WMM2025 coefficients):
# year, height above the WGS-84 ellipsoid (km), latitude, longitude, X, Y, Z, F (nT), I, D (deg).
WMM2025_TEST_VALUES = [
    (2025.0, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5, 55178.5, 83.21, 1.28),
    (2025.0, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2, 41064.3, -14.93, -0.16),
    (2025.0, 0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5, 54698.2, -72.00, 68.78),
    (2025.0, 100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8, 52964.9, 83.26, 0.85),
    (2027.5, 0.0, 0.0, 120.0, 39701.6, -167.4, -10381.8, 41036.9, -14.65, -0.24),
    (2027.5, 100.0, -80.0, 240.0, 5984.0, 14760.1, -49317.7, 51825.7, -72.10, 67.93),
]


@pytest.mark.parametrize("year,h_km,lat,lon,x,y,z,f,incl,decl", WMM2025_TEST_VALUES)
def test_wmm2025_test_values(year, h_km, lat, lon, x, y, z, f, incl, decl):
    m = earth.magnetic_field(lat, lon, h_km * 1000.0, year)
    assert m.model == "WMM-2025"
    assert abs(m.declination_deg - decl) < 0.1 and abs(m.inclination_deg - incl) < 0.1
    # the table's field components are given to 0.1 nT
    assert np.allclose(m.ned, np.array([x, y, z]) / 1000.0, atol=0.001)
    assert m.total_uT == pytest.approx(f / 1000.0, abs=0.001)


def test_dates_pick_their_model_and_outside_ones_are_refused():
    berlin = (52.52, 13.40, 34.0)
    assert earth.magnetic_field(*berlin, dt.date(2026, 7, 1)).model == "WMM-2025"
    assert earth.magnetic_field(*berlin, "2022-03-01").model == "WMM-2020"
    assert earth.decimal_year(dt.date(2026, 7, 2)) == pytest.approx(2026.5, abs=0.003)
    for bad in ("2031-01-01", 2014.9, "yesterday"):
        with pytest.raises(earth.EarthFieldError, match="date"):
            earth.magnetic_field(*berlin, bad)
    for lat, lon, alt in ((91, 0, 0), (0, 400, 0), (0, 0, -5000), (float("nan"), 0, 0)):
        with pytest.raises(earth.EarthFieldError):
            earth.magnetic_field(lat, lon, alt, 2026.0)


def test_true_heading_adds_the_declination_and_a_location_reads_from_config():
    from ahrs_viz.config import from_dict

    assert earth.true_heading(np.radians(350.0), 15.0) == pytest.approx(np.radians(5.0))
    loc = from_dict(earth.Location, {"lat_deg": 47.62, "lon_deg": -122.35, "alt_m": 50, "date": "2026-01-01"})
    m = loc.magnetic_field()
    assert 14.0 < m.declination_deg < 16.0  # Seattle: about 15° east
    assert m.declination_reliable and 45 < m.total_uT < 60
    with pytest.raises(Exception, match="lat_deg"):
        from_dict(earth.Location, {"lat_deg": 123.0}, "cfg.yaml")


def test_a_location_from_the_command_line_or_the_settings_gives_declination_field_and_prior(tmp_path):
    import argparse

    from ahrs_viz.commands import filter_params, location_arg
    from ahrs_viz.config import load_settings
    from ahrs_viz.dashboard.view import Display, status_rows, view_model
    from ahrs_viz.errors import UserError
    from ahrs_viz.pipeline import Snapshot

    loc = earth.parse_location("47.62,-122.35,50,2026-01-01")
    assert (loc.lat_deg, loc.lon_deg, loc.alt_m, loc.date) == (47.62, -122.35, 50.0, "2026-01-01")
    assert loc.text == "47.620° N, 122.350° W, 50 m, 2026-01-01"
    for bad in ("47.6", "north,0", "95,0", "0,0,0,1999-01-01"):
        with pytest.raises(UserError, match="--location"):
            earth.parse_location(bad)
    args = argparse.Namespace(location="47.62,-122.35,50,2026-01-01", wmm_prior=True)
    got, field = location_arg(args)
    assert got == loc and 14.0 < field.declination_deg < 16.0
    p = filter_params(args, "default", field)
    assert p.mag_prior_norm == pytest.approx(field.total_uT) and p.mag_prior_dip == pytest.approx(field.inclination_deg)
    assert filter_params(argparse.Namespace(wmm_prior=False), "default", field) is None
    with pytest.raises(UserError, match="--location"):
        filter_params(args, "default", None)
    assert filter_params(args, "dcm", field) is None  # a filter without a prior: a warning, the defaults
    # the settings file's location: section, when no --location is given
    cfg = tmp_path / "s.yaml"
    cfg.write_text("location: {lat_deg: 37.98, lon_deg: 23.73}\n")
    settings = load_settings(cfg)
    loc2, field2 = location_arg(argparse.Namespace(location=None), settings)
    assert loc2.lat_deg == 37.98 and field2.total_uT == pytest.approx(46.5, abs=0.5)
    assert location_arg(argparse.Namespace(location=None), load_settings()) == (None, None)
    # the dashboard lists the expected field beside the source's status
    vm = view_model(
        Snapshot(source={"kind": "replay"}), Display(declination_deg=field.declination_deg, expected_field=field)
    )
    row = dict(vm.status_rows)["earth field"]
    assert row.startswith(f"{field.total_uT:.1f} µT, dip {field.inclination_deg:.1f}°, declination +")
    assert vm.true_heading_deg == pytest.approx((vm.heading_deg + field.declination_deg) % 360)
    assert "earth field" not in dict(status_rows(Snapshot()))
