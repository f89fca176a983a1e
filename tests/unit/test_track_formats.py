"""Centreline files: the racetrack-database CSV, x,y and lat,lon CSVs, GPX, bad files (#13, #14).

Each test writes its own file. Geodetic coordinates are made by an independent inverse of
the local tangent plane (ENU -> ECEF -> geodetic by Bowring's iteration on WGS84).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import needs_extra

from ga_drive_env.tracks import formats
from ga_drive_env.tracks.formats import local_tangent_plane, read_centreline
from ga_drive_env.tracks.track import Track, load_track

A, F = 6_378_137.0, 1.0 / 298.257223563
E2 = F * (2.0 - F)


def ring(radius: float, n: int) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return radius * np.column_stack((np.cos(a), np.sin(a)))


def enu_to_geodetic(xy: np.ndarray, lat0: float, lon0: float) -> tuple[np.ndarray, np.ndarray]:
    """Latitude, longitude [deg] of points (N, 2) east/north [m] on the plane at lat0, lon0."""
    p0, l0 = math.radians(lat0), math.radians(lon0)
    n0 = A / math.sqrt(1 - E2 * math.sin(p0) ** 2)
    origin = np.array([n0 * math.cos(p0) * math.cos(l0), n0 * math.cos(p0) * math.sin(l0),
                       n0 * (1 - E2) * math.sin(p0)])
    east = np.array([-math.sin(l0), math.cos(l0), 0.0])
    north = np.array([-math.sin(p0) * math.cos(l0), -math.sin(p0) * math.sin(l0), math.cos(p0)])
    ecef = origin + xy[:, :1] * east + xy[:, 1:] * north
    x, y, z = ecef.T
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1 - E2))
    for _ in range(10):
        n = A / np.sqrt(1 - E2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        lat = np.arctan2(z, p * (1 - E2 * n / (n + h)))
    return np.degrees(lat), np.degrees(lon)


def write_tum(path, xy, right, left, delimiter=",", extra=None):
    cols = ["x_m", "y_m", "w_tr_right_m", "w_tr_left_m"]
    data = [xy[:, 0], xy[:, 1], right, left]
    if extra is not None:
        cols = ["s_m", *cols]
        data = [extra, *data]
    with open(path, "w", encoding="utf-8") as f:
        f.write("# " + (delimiter + " ").join(cols) + "\n")
        np.savetxt(f, np.column_stack(data), fmt="%.5f", delimiter=delimiter)


# --- the racetrack database's centreline format -------------------------------------------------

def test_racetrack_database_csv_with_its_hash_header_and_widths(tmp_path):
    xy = ring(40.0, 500)
    a = np.linspace(0.0, 2 * np.pi, 500, endpoint=False)
    left, right = 3.0 + np.sin(a), 2.5 + 0.5 * np.cos(2 * a)
    path = tmp_path / "berlin.csv"
    write_tum(path, xy, right, left)
    track = Track.from_csv(path)
    assert track.name == "berlin"
    assert track.length == pytest.approx(2 * np.pi * 40.0, rel=1e-3)
    got_left, got_right = track.half_widths(a * 40.0)
    np.testing.assert_allclose(got_left, left, atol=0.02)
    np.testing.assert_allclose(got_right, right, atol=0.02)
    assert track.road_width == pytest.approx(np.mean(left + right), rel=1e-3)
    low, high = track.bounds(a * 40.0)
    np.testing.assert_allclose(high, got_left - 1.0, atol=1e-9)


def test_semicolon_raceline_file_with_extra_columns(tmp_path):
    xy = ring(30.0, 400)
    path = tmp_path / "raceline.csv"
    s = np.arange(400) * (2 * np.pi * 30.0 / 400)
    write_tum(path, xy, np.full(400, 3.0), np.full(400, 3.0), delimiter=";", extra=s)
    track = Track.from_csv(path)
    assert track.length == pytest.approx(2 * np.pi * 30.0, rel=1e-3)
    np.testing.assert_allclose(track.half_widths(10.0), (3.0, 3.0), atol=1e-9)


def test_total_width_column_is_split_about_the_centreline(tmp_path):
    xy = ring(25.0, 300)
    path = tmp_path / "w.csv"
    np.savetxt(path, np.column_stack((xy, np.full(300, 7.0))), delimiter=",", header="x,y,width",
               comments="", fmt="%.6f")
    track = Track.from_csv(path)
    np.testing.assert_allclose(track.half_widths([0.0, 50.0]), 3.5, atol=1e-9)


def test_one_width_column_alone_is_refused(tmp_path):
    path = tmp_path / "half.csv"
    np.savetxt(path, np.column_stack((ring(25.0, 300), np.full(300, 3.0))), delimiter=",",
               header="x,y,w_left", comments="", fmt="%.6f")
    with pytest.raises(ValueError, match="half.csv: .*w_right"):
        Track.from_csv(path)


# --- lat, lon and GPX ---------------------------------------------------------------------------

def test_lat_lon_csv_is_projected_on_the_wgs84_tangent_plane(tmp_path):
    radius = 60.0
    lat, lon = enu_to_geodetic(ring(radius, 600), 45.5027, 9.1563)  # Milan
    path = tmp_path / "gps.csv"
    np.savetxt(path, np.column_stack((lat, lon)), delimiter=",", header="lat,lon", comments="",
               fmt="%.10f")
    track = Track.from_csv(path)
    assert track.length == pytest.approx(2 * np.pi * radius, rel=1e-4)
    np.testing.assert_allclose(1.0 / track.curvature(np.linspace(0, track.length, 50)), radius,
                               rtol=0.01)


def test_tangent_plane_keeps_distances_far_from_the_equator():
    xy = ring(500.0, 360)
    for lat0, lon0 in ((0.0, 0.0), (78.2, 15.6), (-45.0, -170.0)):
        back = local_tangent_plane(*enu_to_geodetic(xy, lat0, lon0))
        np.testing.assert_allclose(back, xy, atol=1e-4)


def test_lat_lon_loop_across_the_180th_meridian_is_fitted_quickly(tmp_path):
    lat, lon = enu_to_geodetic(ring(80.0, 400), -16.8, 179.9995)  # Fiji
    lon = np.where(lon > 180.0, lon - 360.0, lon)
    assert lon.min() < -179.9 and lon.max() > 179.9
    path = tmp_path / "fiji.csv"
    np.savetxt(path, np.column_stack((lat, lon)), delimiter=",", header="latitude,longitude",
               comments="", fmt="%.10f")
    track = load_track(path)
    assert track.length == pytest.approx(2 * np.pi * 80.0, rel=1e-4)


GPX = """<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">
  <trk><name>lap</name><trkseg>
{points}
  </trkseg></trk>
</gpx>
"""


def write_gpx_ring(path, radius=50.0):
    """A GPX track of a ring in Berlin (with elevations, which are ignored)."""
    lat, lon = enu_to_geodetic(ring(radius, 500), 52.52, 13.40)
    points = "\n".join(f'    <trkpt lat="{a:.9f}" lon="{b:.9f}"><ele>34.0</ele></trkpt>'
                       for a, b in zip(lat, lon, strict=True))
    path.write_text(GPX.format(points=points), encoding="utf-8")
    return path


@needs_extra("tracks")
def test_gpx_track_is_read_and_fitted(tmp_path):
    track = load_track(write_gpx_ring(tmp_path / "ride.gpx"))
    assert track.name == "ride"
    assert track.length == pytest.approx(2 * np.pi * 50.0, rel=1e-4)


@needs_extra("tracks")
def test_broken_gpx_names_the_file(tmp_path):
    path = tmp_path / "bad.gpx"
    path.write_text("<gpx><trk><trkseg><trkpt lat=", encoding="utf-8")
    with pytest.raises(ValueError, match="bad.gpx: not a readable GPX"):
        Track.from_file(path)
    empty = tmp_path / "empty.gpx"
    empty.write_text(GPX.format(points=""), encoding="utf-8")
    with pytest.raises(ValueError, match="empty.gpx: no track"):
        Track.from_file(empty)


@needs_extra("tracks")
def test_from_csv_reads_csv_only_and_from_file_dispatches_by_suffix(tmp_path):
    gpx = write_gpx_ring(tmp_path / "ride.gpx")
    with pytest.raises(ValueError, match="ride.gpx: line 2: non-numeric"):
        Track.from_csv(gpx)  # read as CSV, never as GPX
    assert Track.from_file(gpx).length == pytest.approx(2 * np.pi * 50.0, rel=1e-4)
    text = tmp_path / "ring.txt"  # a CSV under another name: from_csv reads it
    np.savetxt(text, ring(20.0, 400), delimiter=",", header="x,y", comments="")
    assert Track.from_csv(text).length == pytest.approx(2 * np.pi * 20.0, rel=1e-3)
    with pytest.raises(ValueError, match=r"ring.txt: .* \.csv or \.gpx, got suffix '\.txt'"):
        Track.from_file(text)


def test_suffixes_and_error_texts_come_from_the_registry(tmp_path, monkeypatch):
    assert formats.suffixes() == (".csv", ".gpx")
    assert [f.name for f in formats.FORMATS] == ["CSV", "GPX"]
    ring_xy = ring(20.0, 400)
    read_ring = formats.TrackFormat("ring", (".ring",), lambda path: formats.Centreline(
        ring_xy, None, None, None, {}))
    monkeypatch.setattr(formats, "FORMATS", (*formats.FORMATS, read_ring))
    path = tmp_path / "made.ring"
    path.write_text("anything")
    assert load_track(path).length == pytest.approx(2 * np.pi * 20.0, rel=1e-3)
    with pytest.raises(ValueError, match=r"\.csv, \.gpx or \.ring file"):
        load_track(tmp_path / "missing.ring")
    bad = tmp_path / "bad.csv"
    bad.write_text("u,v\n1,2\n")
    with pytest.raises(ValueError, match=r"needs columns x,y \[m\] or lat,lon \[deg\]"):
        Track.from_csv(bad)


# --- headerless x,y (#22) ------------------------------------------------------------------------

@pytest.mark.parametrize("savetxt", [
    {},  # what np.savetxt(path, xy, delimiter=",") writes: numbers from the first line
    {"header": "surveyed 2024", "fmt": "%.4f"},  # a comment line that names no columns
])
def test_headerless_xy_csv_is_read_as_x_y_metres(tmp_path, savetxt):
    xy = ring(20.0, 400)
    headed, bare = tmp_path / "headed.csv", tmp_path / "bare.csv"
    np.savetxt(headed, xy, delimiter=",", header="x,y", comments="",
               fmt=savetxt.get("fmt", "%.18e"))
    np.savetxt(bare, xy, delimiter=",", **savetxt)
    assert not bare.read_text().startswith("x")
    line = read_centreline(bare)
    np.testing.assert_array_equal(line.xy, read_centreline(headed).xy)
    assert line.width_left is None and line.knots is None
    assert Track.from_csv(bare).length == pytest.approx(Track.from_csv(headed).length, abs=0.0)


# --- bad files: a ValueError that names the file (#13) -----------------------------------------

def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.csv"
    lines = "x,y\n" + "\n".join(f"{x:.6f},{y:.6f}" for x, y in ring(20.0, 400))
    path.write_bytes(b"\xef\xbb\xbf" + lines.encode("utf-8"))
    assert Track.from_csv(path).length == pytest.approx(2 * np.pi * 20.0, rel=1e-3)


@pytest.mark.parametrize(("content", "problem"), [
    (b"x,y\n", "no data rows"),
    (b"# x_m,y_m\n", "no header"),
    (b"", "empty"),
    (b"x,y\n1,2\n\xff\xfe,3\n", "not UTF-8"),
    ("lat,lon\n45.0,9.0\n".encode("utf-16"), "not UTF-8"),
    (b"1,2,3\n4,5,6\n", "line 1: a CSV without a header line must have 2 columns, x,y"),
])
def test_bad_files_raise_value_error_naming_the_file(tmp_path, content, problem):
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=problem) as info:
        Track.from_csv(path)
    assert "bad.csv" in str(info.value)


def test_missing_file_names_it(tmp_path):
    with pytest.raises(ValueError, match="nope.csv: cannot be read"):
        read_centreline(tmp_path / "nope.csv")


def test_gate_errors_name_the_file(tmp_path):
    path = tmp_path / "open.csv"
    np.savetxt(path, ring(30.0, 400)[:300], delimiter=",", header="x,y", comments="")
    with pytest.raises(ValueError, match="open.csv: the path does not close"):
        Track.from_csv(path)


# --- ga-drive-track -----------------------------------------------------------------------------

def test_ga_drive_track_fits_prints_and_draws(tmp_path, capsys):
    from planners.cli.track import main

    a = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    path = tmp_path / "ring.csv"
    write_tum(path, ring(35.0, 400), 2.5 + 0.5 * np.cos(a), np.full(400, 3.0))
    png, knots = tmp_path / "ring.png", tmp_path / "knots.csv"
    assert main([str(path), "--png", str(png), "--knots", str(knots)]) == 0
    out = capsys.readouterr().out
    assert "lap 219.9" in out and "residual rms" in out
    radius = float(out.split("smallest radius ")[1].split()[0])
    assert radius == pytest.approx(35.0, rel=0.02)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    back = Track.from_csv(knots)
    assert back.length == pytest.approx(2 * np.pi * 35.0, rel=1e-3)
    assert back.road_width == pytest.approx(5.5 + np.mean(0.5 * np.cos(a)), abs=0.01)
    assert main([str(knots), "--png", str(tmp_path / "k.png")]) == 0


def test_ga_drive_track_reports_a_bad_track(tmp_path, capsys):
    from planners.cli.track import main

    path = tmp_path / "open.csv"
    np.savetxt(path, ring(30.0, 400)[:370], delimiter=",", header="x,y", comments="")  # 14 m gap
    assert main([str(path), "--png", str(tmp_path / "x.png")]) == 2
    assert "does not close" in capsys.readouterr().err
    assert main([str(path), "--png", str(tmp_path / "x.png"), "--max-closing-gap", "20"]) == 0
