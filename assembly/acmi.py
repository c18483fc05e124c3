"""Tacview ACMI 2.2 export of a recorded flight (docs/outputs.md).

Format (Tacview "Technical Reference – ACMI flight recordings 2.2"): a UTF-8 text file
whose two mandatory first lines are ``FileType=text/acmi/tacview`` and ``FileVersion=2.2``;
object ``0`` carries global properties (``ReferenceTime``, ``ReferenceLongitude``,
``ReferenceLatitude``); ``#<seconds>`` starts a frame, in seconds after ReferenceTime;
``<hex id>,T=lon|lat|alt|roll|pitch|yaw`` places an object, where lon and lat are degree
OFFSETS from the reference point, alt is metres above sea level, and roll, pitch, yaw
are degrees (yaw = heading, clockwise from north; roll positive right wing down; pitch
positive nose up): the paper's φ, θ, ψ in degrees.

An aircraft that leaves the flight (``removals``) gets, at the first frame at or after its
removal time, a global event ``0,Event=Destroyed|<id>|<text>`` (or ``LeftArea`` for an
aircraft that left cleanly) and the removal line ``-<id>``; it has no position afterwards
(Tacview's "Events" and "Removing an object" of the ACMI 2.2 reference).

The local frame (x north, y east, h up) is mapped to latitude/longitude with
``simbase.geodesy.LocalFrame`` about the given origin (WGS84 radii at the origin), the
same map the JSBSim backend uses, so the replay puts the aircraft where JSBSim flew them.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from aircraft import N_STATE, S
from simbase.files import atomic_write_text
from simbase.geodesy import LocalFrame
from simbase.units import DEG_TO_RAD, RAD_TO_DEG

__all__ = [
    "REMOVAL_EVENTS", "MAX_RATE_HZ", "MODEL_NAME", "COLORS", "OBJECT_ID_BASE", "decimate_indices",
    "acmi_text", "write_acmi", "TACVIEW_NAMES", "tacview_names",
]

REMOVAL_EVENTS = ("Destroyed", "LeftArea")  # the ACMI events that end an object here
MAX_RATE_HZ = 10.0  # Tacview interpolates between frames; 10 Hz keeps files small
MODEL_NAME = "A-4"  # Tacview's 3-D model name for the JSBSim A4 (Tacview "Name" property)
# Tacview's model name of each type (data/aircraft/<type>.toml); another type is shown by its name in
# upper case. Tacview matches a Name against its own database of 3-D models by designation.
TACVIEW_NAMES: dict[str, str] = {"a4": "A-4", "t38": "T-38", "f4n": "F-4", "f80c": "F-80", "md11": "MD-11",
                                 "737": "B737", "a320": "A320", "global5000": "Global 5000",
                                 "fokker100": "Fokker 100", "787-8": "B787", "b747": "B747"}
COLORS: tuple[str, ...] = ("Blue", "Red", "Green", "Orange", "Violet", "Cyan", "Yellow", "Grey")
OBJECT_ID_BASE = 0x101  # object ids are hexadecimal in ACMI; aircraft i gets BASE + i - 1
# Decimals: 1e-7 deg of latitude is 1.1 cm; 1e-5 deg of angle; 1 mm of altitude.
_LONLAT_DECIMALS = 7
_ALT_DECIMALS = 3
_ANGLE_DECIMALS = 5


def decimate_indices(t_s: np.ndarray, max_rate_hz: float = MAX_RATE_HZ) -> np.ndarray:
    """Indices of samples kept so that consecutive kept times are >= 1/max_rate_hz apart.

    Greedy from the first sample; the last sample is always kept too (the final state
    of the replay), even if closer than the period to the previous kept one.
    """
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=np.intp)
    period = 1.0 / float(max_rate_hz)
    keep = [0]
    last = t[0]
    for k in range(1, t.size):  # output path, not a hot loop (<= 10^5 samples)
        if t[k] - last >= period - 1e-9:
            keep.append(k)
            last = t[k]
    if keep[-1] != t.size - 1:
        keep.append(t.size - 1)
    return np.asarray(keep, dtype=np.intp)


def tacview_names(models: Sequence[str]) -> list[str]:
    """Tacview's model name (:data:`TACVIEW_NAMES`) of each aircraft's type, in aircraft order."""
    return [TACVIEW_NAMES.get(str(m).lower(), str(m).upper()) for m in models]


def acmi_text(t_s, X, origin_lat_deg: float, origin_lon_deg: float, names: Sequence[str] | None = None,
              reference_time: str = "2026-01-01T00:00:00Z", *, max_rate_hz: float = MAX_RATE_HZ,
              title: str = "Collaborative assembly", model_name: str | Sequence[str] = MODEL_NAME,
              removals: Mapping[int, tuple[float, str]] | None = None) -> str:
    """The ACMI 2.2 text of a flight; see :func:`write_acmi` for the parameters."""
    t = np.asarray(t_s, dtype=float)
    X = np.asarray(X, dtype=float)
    if t.ndim != 1 or X.ndim != 3 or X.shape[0] != t.size or X.shape[2] != N_STATE:
        raise ValueError(f"write_acmi: expected t_s (T,) and X (T, N, {N_STATE}), "
                         f"got {t.shape} and {X.shape}")
    if t.size and (not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0)):
        raise ValueError("write_acmi t_s: expected finite, non-decreasing times")
    gone_at = np.full(X.shape[1], np.inf)  # removal time of each aircraft
    for i, (tr, event) in dict(removals or {}).items():
        if not 0 <= int(i) < X.shape[1] or event not in REMOVAL_EVENTS or not math.isfinite(tr):
            raise ValueError(f"write_acmi removals: {i!r}: ({tr!r}, {event!r}); expected an aircraft "
                             f"index in 0..{X.shape[1] - 1}, a finite time and one of {REMOVAL_EVENTS}")
        gone_at[int(i)] = float(tr)
    live = t[:, None] < gone_at[None, :]
    if not np.all(np.isfinite(X) | ~live[:, :, None]):
        k, i, c = np.argwhere(~np.isfinite(X) & live[:, :, None])[0]
        raise ValueError(f"write_acmi X: aircraft {i + 1} has a non-finite state (column {c}) at t = {t[k]}")
    if not (math.isfinite(max_rate_hz) and max_rate_hz > 0):
        raise ValueError(f"write_acmi max_rate_hz = {max_rate_hz!r}; expected a rate > 0 Hz")
    n = X.shape[1]
    names = [f"U{i + 1}" for i in range(n)] if names is None else [str(s) for s in names]
    if len(names) != n:
        raise ValueError(f"write_acmi names: {len(names)} names for {n} aircraft")
    models = [model_name] * n if isinstance(model_name, str) else [str(m) for m in model_name]
    if len(models) != n:
        raise ValueError(f"write_acmi model_name: {len(models)} names for {n} aircraft")
    for s in names + [title] + models:
        if any(ch in s for ch in ",\n"):
            raise ValueError(f"write_acmi: name {s!r} may not contain a comma or newline")
    frame = LocalFrame(float(origin_lat_deg) * DEG_TO_RAD, float(origin_lon_deg) * DEG_TO_RAD)

    keep = decimate_indices(t, max_rate_hz)
    tk = t[keep]
    Xk = np.where(live[keep][:, :, None], X[keep], 0.0)  # removed aircraft are not written
    lat, lon, alt = frame.to_geodetic(Xk[:, :, S.x], Xk[:, :, S.y], Xk[:, :, S.h])
    # Rounded to the printed decimals, then "+ 0.0" turns -0.0 into 0.0, so that rounding
    # noise at the origin does not print as "-0.0000000".
    dlon = np.round(lon * RAD_TO_DEG - float(origin_lon_deg), _LONLAT_DECIMALS) + 0.0
    dlat = np.round(lat * RAD_TO_DEG - float(origin_lat_deg), _LONLAT_DECIMALS) + 0.0
    roll = _wrap180(Xk[:, :, S.phi] * RAD_TO_DEG)
    pitch = Xk[:, :, S.theta] * RAD_TO_DEG
    yaw = np.mod(Xk[:, :, S.psi] * RAD_TO_DEG, 360.0)
    yaw = np.where(yaw >= 360.0, 0.0, yaw)  # mod can round up to exactly 360

    lines = [
        "FileType=text/acmi/tacview",
        "FileVersion=2.2",
        f"0,ReferenceTime={reference_time}",
        f"0,ReferenceLongitude={float(origin_lon_deg):.7f},ReferenceLatitude={float(origin_lat_deg):.7f}",
        f"0,Title={title}",
        "0,DataSource=assembly-sim",
    ]
    ids = [f"{OBJECT_ID_BASE + i:x}" for i in range(n)]
    a, b, c = _LONLAT_DECIMALS, _ALT_DECIMALS, _ANGLE_DECIMALS
    fmt = f"%s,T=%.{a}f|%.{a}f|%.{b}f|%.{c}f|%.{c}f|%.{c}f"
    first = [f",Name={models[i]},Type=Air+FixedWing,Pilot={names[i]},Color={COLORS[i % len(COLORS)]}"
             for i in range(n)]
    ended = np.zeros(n, dtype=bool)
    for k in range(tk.size):
        lines.append(f"#{tk[k]:.3f}")
        for i in range(n):
            if tk[k] >= gone_at[i]:
                if not ended[i]:  # the event and the removal, once
                    event = dict(removals)[i][1]
                    what = "destroyed" if event == "Destroyed" else "left the area"
                    lines += [f"0,Event={event}|{ids[i]}|{names[i]} {what}", f"-{ids[i]}"]
                    ended[i] = True
                continue
            line = fmt % (ids[i], dlon[k, i], dlat[k, i], alt[k, i], roll[k, i], pitch[k, i], yaw[k, i])
            lines.append(line + first[i] if k == 0 else line)
    return "\n".join(lines) + "\n"


def write_acmi(path, t_s, X, origin_lat_deg: float, origin_lon_deg: float, names: Sequence[str] | None = None,
               reference_time: str = "2026-01-01T00:00:00Z", *, max_rate_hz: float = MAX_RATE_HZ,
               title: str = "Collaborative assembly", model_name: str | Sequence[str] = MODEL_NAME,
               removals: Mapping[int, tuple[float, str]] | None = None) -> Path:
    """Write a flight as a Tacview ACMI 2.2 text file, atomically.

    Parameters
    ----------
    path : path-like
        Output file (conventionally ``assembly.acmi``).
    t_s : (T,) float
        Times (s after ``reference_time``), non-decreasing.
    X : (T, N, 12) float
        Fleet states (``aircraft.state.STATE_NAMES`` columns; x north, y east, h up in m
        about the origin; angles in rad).
    origin_lat_deg, origin_lon_deg : float
        Geodetic position of the local frame's origin (deg); also Tacview's reference point.
    names : sequence of str, optional
        Pilot name of each aircraft (default ``U1 .. UN`` as in the paper).
    reference_time : str
        ISO 8601 UTC time of t = 0.
    max_rate_hz : float
        Frames are decimated to at most this rate (plus the last sample).
    title : str
        The flight's title (Tacview's ``Title`` property).
    model_name : str or sequence of N str
        The aircraft model every object is shown as (Tacview's ``Name`` property), one for all
        or one per aircraft (a mixed fleet: :func:`tacview_names`).
    removals : {aircraft index (0-based): (t_s, "Destroyed" | "LeftArea")}, optional
        Aircraft that leave the flight at t_s (their states may be NaN from then on): the event
        and the removal line at the first frame at or after t_s, no position afterwards.

    Returns
    -------
    pathlib.Path
    """
    text = acmi_text(t_s, X, origin_lat_deg, origin_lon_deg, names, reference_time,
                     max_rate_hz=max_rate_hz, title=title, model_name=model_name, removals=removals)
    return atomic_write_text(Path(path), [text])


def _wrap180(a_deg: np.ndarray) -> np.ndarray:
    return (a_deg + 180.0) % 360.0 - 180.0
