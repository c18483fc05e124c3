"""Trim and linear analysis of the A4 (or another type of :mod:`aircraft.jet_types`) on either backend.

``python -m aircraft.trim --fdm jsbsim|analytic --speed 150 --altitude 3000 --scale 1.5
[--bank 30] [--out DIR] [--json]`` trims, linearises through the common FDM interface
(:mod:`aircraft.linearize`), and prints the trim and the modes (short period, phugoid, roll,
Dutch roll, spiral: eigenvalue, ωn, ζ). ``--speed 130:170:10`` sweeps the envelope (end
included). With ``--out DIR`` a JSON file and a pole map (or, for a sweep, a modes-vs-speed
plot) are written there; ``--json`` prints only the JSON. For JSBSim the result also holds
the ``jsbsim.FGLinearization`` cross-check. User errors: one line on stderr, exit status 2.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from aircraft.fdm import FDMError, make_fdm
from aircraft.jet_types import jet_type
from aircraft.linearize import (
    MODE_NAMES,
    ModeIdentificationError,
    fg_linearization,
    jacobians,
    mode_eigenvalues,
    modes_of,
)
from aircraft.state import C, S
from simbase.files import atomic_write
from simbase.units import DEG_TO_RAD, RAD_TO_DEG

__all__ = [
    "FDM_KINDS", "DEFAULT_DT_S", "MAX_SWEEP_POINTS", "UsageError", "parse_speeds", "analyse",
    "CROSS_VALIDATION_SPEEDS_MPS", "CROSS_VALIDATION_SCALES", "CROSS_VALIDATION_ALTITUDE_M",
    "TARGET_ALPHA_RAD", "TARGET_ELEVATOR_RAD", "TARGET_THROTTLE", "TARGET_WN_REL", "compare_backends",
    "format_table", "pole_map", "modes_vs_speed", "write_outputs", "main",
]

FDM_KINDS: tuple[str, ...] = ("analytic", "jsbsim")
DEFAULT_DT_S = 1.0 / 120.0  # the FDM rate of both backends
MAX_SWEEP_POINTS = 200  # guard against a typo such as 130:170:0.001


class UsageError(ValueError):
    """A bad command-line value (reported on one line, exit 2)."""


def parse_speeds(text: str) -> list[float]:
    """``"150"`` → [150.0]; ``"130:170:10"`` → [130, 140, ..., 170] (end included), m/s.

    Raises
    ------
    UsageError
        Not a number or ``start:stop:step`` with start <= stop and step > 0, a speed that
        is not > 0, or more than MAX_SWEEP_POINTS points.
    """
    parts = text.split(":")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UsageError(f"--speed {text!r}: expected a speed in m/s or start:stop:step") from None
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(f"--speed {text!r}: expected finite numbers")
    if len(vals) == 1:
        speeds = vals
    elif len(vals) == 3:
        start, stop, step = vals
        if step <= 0 or stop < start:
            raise UsageError(f"--speed {text!r}: expected start:stop:step with start <= stop "
                             "and step > 0")
        count = int(math.floor((stop - start) / step + 1e-9)) + 1
        if count > MAX_SWEEP_POINTS:
            raise UsageError(f"--speed {text!r}: {count} points; expected at most {MAX_SWEEP_POINTS}")
        speeds = [start + k * step for k in range(count)]  # no running sum of the step
    else:
        raise UsageError(f"--speed {text!r}: expected a speed in m/s or start:stop:step")
    if min(speeds) <= 0:
        raise UsageError(f"--speed {text!r}: speeds must be > 0 m/s")
    return speeds


def _modes_json(modes) -> dict:
    return {name: modes[name].to_json() for name in MODE_NAMES}


def _mode_differences(modes, ref) -> dict:
    """Largest relative ωn and absolute ζ difference of ``modes`` against ``ref``."""
    wn = {k: abs(modes[k].wn_rad_s - ref[k].wn_rad_s) / ref[k].wn_rad_s for k in MODE_NAMES}
    zeta = {k: abs(modes[k].zeta - ref[k].zeta) for k in MODE_NAMES}
    eig = {k: abs(modes[k].eigenvalue - ref[k].eigenvalue) for k in MODE_NAMES}
    return {"wn_rel_diff": wn, "zeta_abs_diff": zeta, "eigenvalue_abs_diff": eig}


def analyse(fdm_kind: str, speeds_mps, altitude_m: float, scale: float,
            bank_rad: float = 0.0, dt_s: float = DEFAULT_DT_S,
            fg_check: bool = True, aircraft: str = "A4") -> list[dict]:
    """Trim and linearise one aircraft per speed (one fleet, so one vectorised pass).

    Parameters
    ----------
    fdm_kind : {"analytic", "jsbsim"}
    speeds_mps : sequence of float, true airspeeds (m/s)
    altitude_m : float, altitude above sea level (m)
    scale : float, aerodynamic scale k (C_act = k C_nom), > 0
    bank_rad : float, bank angle (rad); nonzero → steady coordinated turn
    dt_s : float, the FDM step (s)
    fg_check : bool, add the ``jsbsim.FGLinearization`` cross-check (JSBSim only)
    aircraft : str, the type (:data:`aircraft.jet_types.SUPPORTED_MODELS`, case-insensitive): the
        analytic side loads ``data/aircraft/<type lower case>.toml``, JSBSim builds that model

    Returns
    -------
    list of dict
        Per speed: ``{"fdm", "aero_scale", "bank_rad", "trim": {...}, "modes": {...},
        "eigenvalues": {"longitudinal", "lateral"}}`` (+ ``"fg_linearization"``).

    Raises
    ------
    UsageError, TrimError, ModeIdentificationError
    """
    if fdm_kind not in FDM_KINDS:
        raise UsageError(f"--fdm {fdm_kind!r}: unknown backend; expected one of {list(FDM_KINDS)}")
    scale = float(scale)
    if not math.isfinite(scale) or scale <= 0.0:
        raise UsageError(f"--scale {scale!r}: expected an aerodynamic scale factor k > 0")
    altitude_m = float(altitude_m)
    if not math.isfinite(altitude_m) or altitude_m <= 0.0:
        raise UsageError(f"--altitude {altitude_m!r}: expected an altitude > 0 m")
    if not math.isfinite(bank_rad) or abs(bank_rad) >= 80.0 * DEG_TO_RAD:
        raise UsageError(f"--bank {bank_rad * RAD_TO_DEG!r} deg: expected |bank| < 80 deg")
    V = np.asarray(speeds_mps, dtype=float)
    n = V.size
    try:
        jt = jet_type(aircraft)
    except ValueError as exc:
        raise UsageError(f"--aircraft {aircraft!r}: {exc}") from None
    options = {} if jt.model == "A4" else {"aircraft": jt.name if fdm_kind == "analytic" else jt.model}
    fdm = make_fdm(fdm_kind, n, dt_s, scale, **options)
    U0 = fdm.reset(V, altitude_m, 0.0, 0.0, 0.0, phi_rad=bank_rad if bank_rad else None)
    X0 = fdm.state()
    fg = [fg_linearization(fdm, i) for i in range(n)] if fg_check and fdm_kind == "jsbsim" else None
    lin = jacobians(fdm, X0, U0)
    out = []
    for i in range(n):
        lon, lat = mode_eigenvalues(lin.A[i])
        try:
            modes = modes_of(lin.A[i])
        except ModeIdentificationError as exc:
            raise ModeIdentificationError(f"{fdm_kind} {jt.model} at V = {V[i]:g} m/s, h = {altitude_m:g} m, "
                                          f"k = {scale:g}: {exc}") from None
        res = {
            "fdm": fdm_kind, "aircraft": jt.model, "aero_scale": scale, "bank_rad": float(bank_rad),
            "trim": {"speed_mps": float(V[i]), "altitude_m": altitude_m,
                     "alpha_rad": float(X0[i, S.alpha]), "theta_rad": float(X0[i, S.theta]),
                     "throttle": float(U0[i, C.throttle]),
                     "elevator_rad": float(U0[i, C.elevator]),
                     "aileron_rad": float(U0[i, C.aileron]), "rudder_rad": float(U0[i, C.rudder])},
            "modes": _modes_json(modes),
            "eigenvalues": {"longitudinal": [[float(l.real), float(l.imag)] for l in np.sort_complex(lon)],
                            "lateral": [[float(l.real), float(l.imag)] for l in np.sort_complex(lat)]},
        }
        if fg is not None:
            fg_modes = modes_of(fg[i][0])
            res["fg_linearization"] = {"modes": _modes_json(fg_modes),
                                       **_mode_differences(modes, fg_modes)}
        out.append(res)
    return out


# Cross-validation targets (analytic A4 vs JSBSim A4), docs/results.md "Cross-validation".
CROSS_VALIDATION_SPEEDS_MPS: tuple[float, ...] = (130.0, 150.0, 170.0)
CROSS_VALIDATION_SCALES: tuple[float, ...] = (1.0, 1.5)
CROSS_VALIDATION_ALTITUDE_M = 3000.0
TARGET_ALPHA_RAD = 0.3 * DEG_TO_RAD
TARGET_ELEVATOR_RAD = 0.005
TARGET_THROTTLE = 0.03
TARGET_WN_REL = 0.15


def compare_backends(speeds_mps=None, scales=CROSS_VALIDATION_SCALES,
                     altitude_m: float | None = None, aircraft: str = "A4") -> list[dict]:
    """Trim and modes of the analytic and the JSBSim model of a type (default the A4), one row
    per (scale, speed); speeds and altitude default to the type's trim condition
    (:class:`aircraft.jet_types.JetType`; the A4's are :data:`CROSS_VALIDATION_SPEEDS_MPS` at
    :data:`CROSS_VALIDATION_ALTITUDE_M`).

    Each row: ``scale``, ``speed_mps``, ``altitude_m``; per quantity ``<q>_analytic``,
    ``<q>_jsbsim`` and the difference ``d_<q>`` (analytic − JSBSim) for ``alpha_rad``,
    ``elevator_rad``, ``throttle``; per mode ``<mode>_wn_*``, ``<mode>_zeta_*`` and
    ``<mode>_wn_rel`` = |Δωn| / ωn(JSBSim); ``pass`` = all four issue targets met.
    """
    jt = jet_type(aircraft)
    if jt.model == "A4":
        speeds_mps = CROSS_VALIDATION_SPEEDS_MPS if speeds_mps is None else speeds_mps
        altitude_m = CROSS_VALIDATION_ALTITUDE_M if altitude_m is None else altitude_m
    else:
        speeds_mps = jt.trim_speeds_mps if speeds_mps is None else speeds_mps
        altitude_m = jt.trim_altitude_m if altitude_m is None else altitude_m
    rows = []
    for k in scales:
        ana = analyse("analytic", speeds_mps, altitude_m, k, aircraft=jt.model)
        jsb = analyse("jsbsim", speeds_mps, altitude_m, k, fg_check=False, aircraft=jt.model)
        for a, j in zip(ana, jsb):
            row = {"scale": float(k), "speed_mps": a["trim"]["speed_mps"], "altitude_m": float(altitude_m)}
            for q in ("alpha_rad", "elevator_rad", "throttle"):
                row[f"{q}_analytic"] = a["trim"][q]
                row[f"{q}_jsbsim"] = j["trim"][q]
                row[f"d_{q}"] = a["trim"][q] - j["trim"][q]
            ok = (abs(row["d_alpha_rad"]) <= TARGET_ALPHA_RAD
                  and abs(row["d_elevator_rad"]) <= TARGET_ELEVATOR_RAD
                  and abs(row["d_throttle"]) <= TARGET_THROTTLE)
            for m in MODE_NAMES:
                wa, wj = a["modes"][m]["wn_rad_s"], j["modes"][m]["wn_rad_s"]
                row[f"{m}_wn_analytic"], row[f"{m}_wn_jsbsim"] = wa, wj
                row[f"{m}_wn_rel"] = abs(wa - wj) / wj
                row[f"{m}_zeta_analytic"] = a["modes"][m]["zeta"]
                row[f"{m}_zeta_jsbsim"] = j["modes"][m]["zeta"]
                ok = ok and row[f"{m}_wn_rel"] <= TARGET_WN_REL
            row["pass"] = bool(ok)
            rows.append(row)
    return rows


def format_table(res: dict) -> str:
    """Human-readable trim and mode table of one :func:`analyse` result."""
    t = res["trim"]
    lines = [f"{res['fdm']} {res.get('aircraft', 'A4')}, V = {t['speed_mps']:g} m/s, "
             f"h = {t['altitude_m']:g} m, "
             f"bank = {res['bank_rad'] * RAD_TO_DEG:g} deg, aero scale k = {res['aero_scale']:g}",
             f"  trim: throttle {t['throttle']:.4f}  alpha {t['alpha_rad'] * RAD_TO_DEG:.3f} deg  "
             f"elevator {t['elevator_rad']:+.5f} rad  aileron {t['aileron_rad']:+.5f} rad  "
             f"rudder {t['rudder_rad']:+.5f} rad",
             f"  {'mode':<13}{'eigenvalue (1/s)':>26}{'wn (rad/s)':>12}{'zeta':>9}"]
    for name in MODE_NAMES:
        m = res["modes"][name]
        re, im = m["eigenvalue"]
        ev = f"{re:+.4f} ± {im:.4f}j" if im > 0 else f"{re:+.4f}"
        lines.append(f"  {name:<13}{ev:>26}{m['wn_rad_s']:>12.4f}{m['zeta']:>9.4f}")
    if "fg_linearization" in res:
        fgd = res["fg_linearization"]
        lines.append(f"  FGLinearization cross-check: max |dwn|/wn = {max(fgd['wn_rel_diff'].values()):.2%}, "
                     f"max |dzeta| = {max(fgd['zeta_abs_diff'].values()):.4f}")
    return "\n".join(lines)


def _write_json(path: Path, obj) -> None:
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(obj, fh, indent=2, sort_keys=False)
            fh.write("\n")
    atomic_write(path, write)


def _save_fig(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    # Fixed metadata: identical inputs give byte-identical PNGs.
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110,
                                                metadata={"Software": None}))
    plt.close(fig)


def pole_map(res: dict):
    """Figure: the identified poles in the complex plane (full view and a zoom on the
    slow modes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, zoom in zip(axes, (False, True)):
        for k, name in enumerate(MODE_NAMES):
            re, im = res["modes"][name]["eigenvalue"]
            ax.plot([re, re], [im, -im], "x", color=f"C{k}", ms=9, mew=2, label=name)
            if "fg_linearization" in res:
                fre, fim = res["fg_linearization"]["modes"][name]["eigenvalue"]
                ax.plot([fre, fre], [fim, -fim], "o", mfc="none", color=f"C{k}", ms=11)
        ax.axvline(0.0, color="k", lw=0.6)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.grid(alpha=0.3)
        ax.set_xlabel("Re λ (1/s)")
        ax.set_ylabel("Im λ (rad/s)")
        if zoom:
            ax.set_xlim(-0.05, 0.02)
            ax.set_ylim(-0.2, 0.2)
            ax.set_title("slow modes (phugoid, spiral)")
        else:
            ax.set_title("poles (x: FD through the FDM interface" +
                         (", o: FGLinearization)" if "fg_linearization" in res else ")"))
    axes[0].legend(fontsize=8)
    t = res["trim"]
    fig.suptitle(f"{res['fdm']} A4, V = {t['speed_mps']:g} m/s, h = {t['altitude_m']:g} m, "
                 f"k = {res['aero_scale']:g}, bank = {res['bank_rad'] * RAD_TO_DEG:g} deg")
    fig.tight_layout()
    return fig


def modes_vs_speed(results: list[dict]):
    """Figure: ωn and ζ of each mode against speed, for a sweep."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    V = [r["trim"]["speed_mps"] for r in results]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for k, name in enumerate(MODE_NAMES):
        a1.semilogy(V, [r["modes"][name]["wn_rad_s"] for r in results], "o-", color=f"C{k}", label=name)
        a2.plot(V, [r["modes"][name]["zeta"] for r in results], "o-", color=f"C{k}", label=name)
    a1.set_ylabel("ωn (rad/s)")
    a2.set_ylabel("ζ")
    for a in (a1, a2):
        a.set_xlabel("V (m/s)")
        a.grid(alpha=0.3)
    a1.legend(fontsize=8)
    r0 = results[0]
    fig.suptitle(f"{r0['fdm']} A4 modes vs speed, h = {r0['trim']['altitude_m']:g} m, "
                 f"k = {r0['aero_scale']:g}, bank = {r0['bank_rad'] * RAD_TO_DEG:g} deg")
    fig.tight_layout()
    return fig


def write_outputs(results: list[dict], out_dir: Path, sweep: bool) -> list[Path]:
    """Write the JSON and the figure into ``out_dir`` (created if missing); returns paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kind = results[0]["fdm"]
    if sweep:
        jpath, ppath = out_dir / f"trim_sweep_{kind}.json", out_dir / f"modes_vs_speed_{kind}.png"
        _write_json(jpath, results)
        _save_fig(modes_vs_speed(results), ppath)
    else:
        tag = f"{kind}_{results[0]['trim']['speed_mps']:g}mps"
        jpath, ppath = out_dir / f"trim_{tag}.json", out_dir / f"poles_{tag}.png"
        _write_json(jpath, results[0])
        _save_fig(pole_map(results[0]), ppath)
    return [jpath, ppath]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's own usage dump is two+ lines)
        raise UsageError(message)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m aircraft.trim", description=__doc__.split("\n\n")[0])
    p.add_argument("--fdm", default="analytic", help="backend: analytic or jsbsim")
    p.add_argument("--speed", default="150", help="true airspeed m/s, or start:stop:step")
    p.add_argument("--altitude", type=float, default=3000.0, help="altitude above sea level, m")
    p.add_argument("--scale", type=float, default=1.5, help="aero scale k, C_act = k C_nom")
    p.add_argument("--bank", type=float, default=0.0, help="bank angle, deg (steady turn)")
    p.add_argument("--out", type=Path, default=None, help="directory for the JSON and PNG")
    p.add_argument("--json", action="store_true", help="print only the JSON to stdout")
    return p


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; returns the exit status (0, or 2 on a user error)."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
        speeds = parse_speeds(args.speed)
        sweep = ":" in args.speed
        results = analyse(args.fdm, speeds, args.altitude, args.scale, args.bank * DEG_TO_RAD)
        if args.out is not None:
            paths = write_outputs(results, args.out, sweep)
    except (ValueError, FDMError, OSError) as exc:
        msg = " ".join(str(exc).split())
        print(f"aircraft.trim: error: {msg}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(results if sweep else results[0], indent=2))
    else:
        print("\n\n".join(format_table(r) for r in results))
        if args.out is not None:
            print("wrote " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
