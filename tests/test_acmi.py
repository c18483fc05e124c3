"""Tacview ACMI 2.2 export: header, reference point, frames decimated to <= 10 Hz, and a
parse-back that recovers positions within 1 m and angles within 1e-3 deg."""
from __future__ import annotations

import math

import numpy as np
import pytest

from aircraft.state import S
from assembly.acmi import MAX_RATE_HZ, decimate_indices, write_acmi

LAT0, LON0 = 34.9, -117.9
WGS84_A, WGS84_F = 6378137.0, 1 / 298.257223563


def flight(T=301, n=3, dt=0.05, seed=0):
    """Seeded curved flight: positions within 20 km, angles across the wrap points."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * dt
    X = np.zeros((T, n, 12))
    for i in range(n):
        X[:, i, S.x] = -10000 + 150 * t * np.cos(0.2 * t + i) + 1000 * i
        X[:, i, S.y] = 5000 + 150 * t * np.sin(0.3 * t + i)
        X[:, i, S.h] = 3000 + 20 * np.sin(t + i)
        X[:, i, S.phi] = 0.9 * np.sin(0.7 * t + i)
        X[:, i, S.theta] = 0.2 * np.cos(0.5 * t + i)
        X[:, i, S.psi] = np.angle(np.exp(1j * (0.6 * t + 2 * i)))  # wraps through ±pi
    X[:, :, S.V] = 150 + rng.normal(size=(T, n))
    return t, X


def parse_acmi(text):
    """Minimal independent ACMI reader: header, globals, {id: [(t, fields...)]}, first props."""
    lines = text.splitlines()
    header = lines[:2]
    glob, objs, props, t = {}, {}, {}, None
    frames = []
    for line in lines[2:]:
        if line.startswith("#"):
            t = float(line[1:])
            frames.append(t)
            continue
        oid, *kv = line.split(",")
        d = dict(item.split("=", 1) for item in kv)
        if oid == "0":
            glob.update(d)
            continue
        f = [float(v) for v in d.pop("T").split("|")]
        objs.setdefault(oid, []).append((t, *f))
        if d:
            props.setdefault(oid, {}).update(d)
    return header, glob, {k: np.array(v) for k, v in objs.items()}, props, np.array(frames)


def test_header_reference_and_first_appearance_properties(tmp_path):
    t, X = flight()
    path = write_acmi(tmp_path / "assembly.acmi", t, X, LAT0, LON0, ["U1", "U2", "U3"])
    text = path.read_text(encoding="utf-8")
    header, glob, objs, props, frames = parse_acmi(text)
    assert header == ["FileType=text/acmi/tacview", "FileVersion=2.2"]
    assert glob["ReferenceTime"] == "2026-01-01T00:00:00Z"
    assert float(glob["ReferenceLongitude"]) == LON0 and float(glob["ReferenceLatitude"]) == LAT0
    assert len(objs) == 3
    for k, oid in enumerate(objs):
        assert int(oid, 16) > 0  # ACMI object ids are hexadecimal, 0 is the global object
        assert props[oid]["Name"] == "A-4"
        assert props[oid]["Type"] == "Air+FixedWing"
        assert props[oid]["Pilot"] == f"U{k + 1}"
        assert "Color" in props[oid]
    # properties only on the first appearance
    assert text.count("Pilot=") == 3
    assert text.startswith("FileType=text/acmi/tacview\nFileVersion=2.2\n0,ReferenceTime=")


def test_frames_are_decimated_to_at_most_10_hz_and_keep_the_last_sample(tmp_path):
    t, X = flight(T=301, dt=0.05)  # 20 Hz input
    _, _, objs, _, frames = parse_acmi(write_acmi(tmp_path / "a.acmi", t, X, LAT0, LON0).read_text())
    assert frames[0] == 0.0 and frames[-1] == pytest.approx(t[-1])
    assert np.all(np.diff(frames) >= 1 / MAX_RATE_HZ - 1e-6)
    assert frames.size == 151  # 0, 0.1, ..., 15.0
    for arr in objs.values():
        np.testing.assert_array_equal(arr[:, 0], frames)  # every aircraft in every frame
    # irregular input: greedy keeps spacing >= 0.1 s except possibly before the last sample
    ti = np.cumsum(np.random.default_rng(1).uniform(0.01, 0.07, size=200))
    k = decimate_indices(ti)
    assert np.all(np.diff(ti[k[:-1]]) >= 0.1 - 1e-9) and k[-1] == ti.size - 1 and k[0] == 0


def test_parse_back_recovers_positions_within_1_m_and_angles_within_1e_3_deg(tmp_path):
    t, X = flight(T=101, dt=0.1)
    text = write_acmi(tmp_path / "a.acmi", t, X, LAT0, LON0).read_text()
    _, glob, objs, _, frames = parse_acmi(text)
    np.testing.assert_allclose(frames, t, atol=1e-3)
    lat0 = math.radians(float(glob["ReferenceLatitude"]))
    # Independent conversion (WGS84 meridian and normal radii at the origin, written here
    # from the textbook formulas, not imported).
    e2 = WGS84_F * (2 - WGS84_F)
    r_m = WGS84_A * (1 - e2) / (1 - e2 * math.sin(lat0) ** 2) ** 1.5
    r_n = WGS84_A / math.sqrt(1 - e2 * math.sin(lat0) ** 2)
    for i, arr in enumerate(objs.values()):
        dlon, dlat, alt, roll, pitch, yaw = arr[:, 1:].T
        x = np.radians(dlat) * r_m
        y = np.radians(dlon) * r_n * math.cos(lat0)
        np.testing.assert_allclose(x, X[:, i, S.x], atol=1.0)
        np.testing.assert_allclose(y, X[:, i, S.y], atol=1.0)
        np.testing.assert_allclose(alt, X[:, i, S.h], atol=1e-2)
        np.testing.assert_allclose(roll, np.degrees(X[:, i, S.phi]), atol=1e-3)
        np.testing.assert_allclose(pitch, np.degrees(X[:, i, S.theta]), atol=1e-3)
        # yaw is the heading in [0, 360): compare on the circle
        dy = (yaw - np.degrees(X[:, i, S.psi]) + 180) % 360 - 180
        np.testing.assert_allclose(dy, 0.0, atol=1e-3)
        assert np.all((yaw >= 0) & (yaw < 360))


def test_one_km_north_is_about_one_km_of_latitude(tmp_path):
    # Closed form: 1 deg of latitude at 34.9 N is 110.9387 km (WGS84 meridian radius), so
    # 1 km north is 0.0090140 deg; a sign or axis swap (x <-> y) would fail this.
    t = np.array([0.0])
    X = np.zeros((1, 2, 12))
    X[0, 0, S.x] = 1000.0
    X[0, 1, S.y] = 1000.0
    text = write_acmi(tmp_path / "a.acmi", t, X, LAT0, LON0).read_text()
    _, _, objs, _, _ = parse_acmi(text)
    a, b = objs.values()
    assert a[0, 1] == 0.0 and a[0, 2] == pytest.approx(0.0090140, abs=1e-7)
    # east: 1 deg of longitude is about (1 deg of latitude) cos(lat) (to 0.5 %: R_N vs R_M)
    assert b[0, 2] == 0.0 and b[0, 1] == pytest.approx(0.0090140 / math.cos(math.radians(LAT0)), rel=5e-3)
    assert "|-0.0000000|" not in text and "=-0.0000000|" not in text


def test_same_input_gives_identical_bytes_and_bad_input_is_rejected(tmp_path):
    t, X = flight(T=30)
    a = write_acmi(tmp_path / "a.acmi", t, X, LAT0, LON0).read_bytes()
    b = write_acmi(tmp_path / "b.acmi", t, X, LAT0, LON0).read_bytes()
    assert a == b
    X2 = X.copy()
    X2[3, 1, S.x] = np.nan
    with pytest.raises(ValueError, match="aircraft 2"):
        write_acmi(tmp_path / "c.acmi", t, X2, LAT0, LON0)
    assert not (tmp_path / "c.acmi").exists()
    with pytest.raises(ValueError, match="names"):
        write_acmi(tmp_path / "c.acmi", t, X, LAT0, LON0, ["only one"])
    with pytest.raises(ValueError, match="shape|expected t_s"):
        write_acmi(tmp_path / "c.acmi", t[:-1], X, LAT0, LON0)
