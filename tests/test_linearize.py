"""Finite-difference linearisation through the FDM interface and mode identification."""
import numpy as np
import pytest

from aircraft.analytic_fdm import AnalyticFleet
from aircraft.dynamics import derivatives
from aircraft.engine import thrust_n
from aircraft.fdm import LinearizableFDM
from aircraft.jsbsim_fdm import JSBSimFleet
from aircraft.linearize import (
    INPUT_STEP,
    LATERAL_STATES,
    LONGITUDINAL_STATES,
    MODE_NAMES,
    STATE_STEP,
    ModeIdentificationError,
    fg_linearization,
    identify_modes,
    jacobians,
    mode_eigenvalues,
    modes_of,
    split_models,
)
from aircraft.state import STATE_NAMES, S

DT = 1.0 / 120.0


def _trimmed(cls, V=150.0, k=1.5):
    fleet = cls(1, DT, aero_scale=k)
    U0 = fleet.reset(V, 3000.0, 0.0, 0.0, 0.0)
    return fleet, fleet.state(), U0


def _block(lam):
    if abs(lam.imag) > 0:
        return np.array([[lam.real, lam.imag], [-lam.imag, lam.real]])
    return np.array([[lam.real]])


def test_identify_modes_on_synthetic_system_with_known_poles():
    rng = np.random.default_rng(7)
    sp, ph = -1.4 + 3.4j, -0.01 + 0.09j
    roll, dr, spiral = -4.4, -0.48 + 3.8j, -0.002
    from scipy.linalg import block_diag

    lon = block_diag(_block(sp), _block(ph))
    lat = block_diag(_block(roll), _block(dr), _block(spiral))
    T1, T2 = rng.normal(size=(4, 4)), rng.normal(size=(4, 4))  # hide the structure
    A_lon = T1 @ lon @ np.linalg.inv(T1)
    A_lat = T2 @ lat @ np.linalg.inv(T2)
    modes = identify_modes(np.linalg.eigvals(A_lon), np.linalg.eigvals(A_lat))
    expect = {"short_period": sp, "phugoid": ph, "roll": roll, "dutch_roll": dr, "spiral": spiral}
    for name, lam in expect.items():
        m = modes[name]
        assert m.eigenvalue == pytest.approx(complex(lam), abs=1e-9)
        assert m.wn_rad_s == pytest.approx(abs(lam), rel=1e-9)
        assert m.zeta == pytest.approx(-lam.real / abs(lam), rel=1e-9)


def test_identify_modes_through_the_12_state_layout():
    """A 12-state A with the modes placed on the named state rows is read back correctly."""
    A = np.zeros((12, 12))
    lon = [S.V, S.alpha, S.q, S.theta]
    lat = [S.beta, S.p, S.r, S.phi]
    A[np.ix_(lon, lon)] = np.block([[_block(-2 + 3j), np.zeros((2, 2))],
                                    [np.zeros((2, 2)), _block(-0.02 + 0.1j)]])
    A[np.ix_(lat, lat)] = np.diag([-5.0, -0.003, 0.0, 0.0])
    A[np.ix_(lat[2:], lat[2:])] = _block(-0.5 + 4j)
    m = modes_of(A)
    assert m["short_period"].eigenvalue == pytest.approx(-2 + 3j)
    assert m["phugoid"].eigenvalue == pytest.approx(-0.02 + 0.1j)
    assert m["roll"].eigenvalue == pytest.approx(-5.0)
    assert m["spiral"].eigenvalue == pytest.approx(-0.003)
    assert m["dutch_roll"].eigenvalue == pytest.approx(-0.5 + 4j)


def test_identify_modes_rejects_unclassical_pattern():
    with pytest.raises(ModeIdentificationError, match="lateral"):
        identify_modes([-1 + 2j, -1 - 2j, -0.1 + 0.2j, -0.1 - 0.2j], [-1.0, -2.0, -3.0, -4.0])
    with pytest.raises(ModeIdentificationError, match="longitudinal"):  # real poles slower than the pair
        identify_modes([-0.01, -0.02, -1 + 2j, -1 - 2j], [-1.0, -0.5 + 2j, -0.5 - 2j, -0.01])
    with pytest.raises(ModeIdentificationError, match="longitudinal"):  # an unstable real pole
        identify_modes([1.0, -2.0, -0.1 + 0.2j, -0.1 - 0.2j], [-1.0, -0.5 + 2j, -0.5 - 2j, -0.01])


def test_overdamped_short_period_is_the_second_order_of_its_two_real_poles():
    """Two stable real poles faster than the phugoid pair (the F4N at 3000 m, docs/aircraft.md):
    (s + 1)(s + 2) = s² + 3s + 2, so ωn = √2 and ζ = 3 / (2√2) > 1; the slower pole is kept."""
    m = identify_modes([-1.0, -2.0, -0.1 + 0.2j, -0.1 - 0.2j], [-1.0, -0.5 + 2j, -0.5 - 2j, -0.01])
    sp = m["short_period"]
    assert sp.wn_rad_s == pytest.approx(np.sqrt(2.0)) and sp.zeta == pytest.approx(3.0 / (2.0 * np.sqrt(2.0)))
    assert sp.eigenvalue == -1.0 and m["phugoid"].eigenvalue == pytest.approx(-0.1 + 0.2j)


def _direct_jacobian(fleet, X0, U0, shrink=3.0):
    """Independent linearisation: fourth-order (Richardson) central differences of the pure
    functions dynamics.derivatives + engine.thrust_n, steps 1/3 of the interface's."""
    p, k = fleet.params, fleet.aero_scale

    def f(x, u):
        T = thrust_n(u[:, 0], x[:, S.V], x[:, S.h], p)
        return derivatives(0.0, x, T, u[:, 1:], p, k)

    def d(fun, z0, h):
        ep = np.zeros_like(z0)
        ep[0] = h
        return (8 * (fun(z0 + ep) - fun(z0 - ep)) - (fun(z0 + 2 * ep) - fun(z0 - 2 * ep))) / (12 * h)

    A = np.empty((12, 12))
    B = np.empty((12, 4))
    for j in range(12):
        h = STATE_STEP[j] / shrink
        e = np.zeros((1, 12))
        e[0, j] = 1.0
        A[:, j] = d(lambda s, e=e: f(X0 + s[0] * e, U0), np.array([0.0]), h)[0]
    for j in range(4):
        h = INPUT_STEP[j] / shrink
        e = np.zeros((1, 4))
        e[0, j] = 1.0
        B[:, j] = d(lambda s, e=e: f(X0, U0 + s[0] * e), np.array([0.0]), h)[0]
    return A, B


def test_interface_fd_of_analytic_model_matches_independent_linearisation():
    fleet, X0, U0 = _trimmed(AnalyticFleet)
    lin = jacobians(fleet, X0, U0)
    A_ref, B_ref = _direct_jacobian(fleet, X0, U0)
    # Per-row scale: the largest entry of that row of the reference.
    for M, R in ((lin.A[0], A_ref), (lin.B[0], B_ref)):
        row_scale = np.maximum(np.abs(R).max(axis=1, keepdims=True), 1e-12)
        assert np.max(np.abs(M - R) / row_scale) < 1e-5  # O(h²) of the 2nd-order FD
    ref = identify_modes(*(np.linalg.eigvals(A_ref[np.ix_(i, i)]) for i in
                           ([S.V, S.alpha, S.q, S.theta], [S.beta, S.p, S.r, S.phi])))
    got = modes_of(lin.A[0])
    for name in MODE_NAMES:
        assert got[name].eigenvalue == pytest.approx(ref[name].eigenvalue, rel=1e-4, abs=1e-6)


def test_level_flight_decouples_longitudinal_and_lateral():
    """Symmetric level trim: the 8 poles of the coupled [V, α, q, θ, β, p, r, φ] model equal
    those of the two split 4-state models (justifies the split), on both backends; the
    lat→lon block of the analytic model vanishes outright."""
    lon = [S.V, S.alpha, S.q, S.theta]
    lat = [S.beta, S.p, S.r, S.phi]
    for cls in (AnalyticFleet, JSBSimFleet):
        fleet, X0, U0 = _trimmed(cls)
        A = jacobians(fleet, X0, U0).A[0]
        full = np.sort_complex(np.linalg.eigvals(A[np.ix_(lon + lat, lon + lat)]))
        split = np.sort_complex(np.concatenate(mode_eigenvalues(A)))
        np.testing.assert_allclose(full, split, atol=2e-4, err_msg=cls.__name__)
        assert np.abs(A[np.ix_(lat, lon)]).max() < 1e-6 * np.abs(A).max(), cls.__name__
        if cls is AnalyticFleet:
            assert np.abs(A[np.ix_(lon, lat)]).max() < 1e-9


def test_split_models_are_named_control_ss_with_the_right_blocks():
    fleet, X0, U0 = _trimmed(AnalyticFleet)
    lin = jacobians(fleet, X0, U0)
    models = split_models(lin.A[0], lin.B[0])
    lon, lat = models["longitudinal"], models["lateral"]
    assert lon.state_labels == list(LONGITUDINAL_STATES)
    assert lat.state_labels == list(LATERAL_STATES)
    assert lon.input_labels == ["throttle", "elevator"] and lat.input_labels == ["aileron", "rudder"]
    iv = [STATE_NAMES.index(s) for s in LONGITUDINAL_STATES]
    np.testing.assert_array_equal(lon.A, lin.A[0][np.ix_(iv, iv)])
    np.testing.assert_array_equal(lon.B[:, 1], lin.B[0][iv, 2 - 1])


def test_jsbsim_derivative_at_places_the_state_and_is_zero_at_trim():
    fleet, X0, U0 = _trimmed(JSBSimFleet)
    assert isinstance(fleet, LinearizableFDM)
    Xd = fleet.derivative_at(X0, U0)
    np.testing.assert_allclose(fleet.state(), X0, atol=1e-8)
    # Trimmed level flight: accelerations vanish; x_dot = V (heading north), h_dot = 0.
    assert np.all(np.abs(Xd[0, [S.V, S.alpha, S.beta]]) < [1e-3, 1e-5, 1e-5])
    assert np.all(np.abs(Xd[0, S.p:S.r + 1]) < 1e-5)
    assert Xd[0, S.x] == pytest.approx(150.0, rel=1e-4)
    assert abs(Xd[0, S.h]) < 0.01
    # A perturbed state is placed exactly, and a pitch-rate perturbation shows up as theta_dot.
    X1 = X0.copy()
    X1[0, S.q] += 0.05
    X1[0, S.alpha] += 0.01
    Xd1 = fleet.derivative_at(X1, U0)
    np.testing.assert_allclose(fleet.state(), X1, atol=1e-8)
    assert Xd1[0, S.theta] == pytest.approx(0.05, rel=1e-5)  # Earth rotation: ~1e-6


def test_jsbsim_fd_agrees_with_fglinearization():
    """Cross-check: FD through the interface vs jsbsim.FGLinearization on the same trim
    (A4, ×1.5, 150 m/s): ωn within 1 % (spiral 5 %), ζ within 0.005, control columns of B
    (radians after the norm → rad conversion) within 0.1 %."""
    fleet, X0, U0 = _trimmed(JSBSimFleet)
    A_fg, B_fg = fg_linearization(fleet, 0)
    lin = jacobians(fleet, X0, U0)
    got, ref = modes_of(lin.A[0]), modes_of(A_fg)
    for name in MODE_NAMES:
        rel = 0.05 if name == "spiral" else 0.01
        assert got[name].wn_rad_s == pytest.approx(ref[name].wn_rad_s, rel=rel), name
        assert abs(got[name].zeta - ref[name].zeta) < 0.005, name
    # The numbers docs/jsbsim.md lists for this case.
    assert ref["short_period"].eigenvalue == pytest.approx(-1.42 + 3.39j, abs=0.01)
    assert ref["roll"].eigenvalue == pytest.approx(-4.36, abs=0.01)
    assert ref["dutch_roll"].eigenvalue == pytest.approx(-0.48 + 3.83j, abs=0.01)
    # Surface effectiveness on the angular accelerations: dq/de, dp/da, dr/dr.
    for row, col in ((S.q, 1), (S.p, 2), (S.r, 3), (S.p, 3)):
        assert lin.B[0, row, col] == pytest.approx(B_fg[row, col], rel=1e-3)
    assert lin.B[0, S.V, 0] == pytest.approx(B_fg[S.V, 0], rel=1e-3)  # thrust per throttle


def test_fglinearization_speed_damping_regression():
    """Regression: FGTrim leaves ``ic/*`` at the air-start values, and FGLinearization's first
    evaluation was rebuilt from them. Its X_V = dV̇/dV came out -0.0242 /s instead of -0.0195 /s
    (phugoid ζ 0.127 instead of 0.102). With the trimmed state written into the initial
    conditions first, the first call equals a second call and the finite differences."""
    fleet, X0, U0 = _trimmed(JSBSimFleet)
    A_first, _ = fg_linearization(fleet, 0)
    A_second, _ = fg_linearization(fleet, 0)
    np.testing.assert_allclose(fleet.state(), X0, atol=1e-9)  # the cross-check leaves the trim alone
    assert A_first[S.V, S.V] == pytest.approx(A_second[S.V, S.V], rel=1e-6)
    lin = jacobians(fleet, X0, U0)
    assert A_first[S.V, S.V] == pytest.approx(lin.A[0][S.V, S.V], rel=1e-4)
    assert modes_of(A_first)["phugoid"].zeta == pytest.approx(modes_of(lin.A[0])["phugoid"].zeta, abs=1e-3)


def test_jacobians_rejects_backend_without_derivative():
    class NoDeriv:
        n = 1

    with pytest.raises(TypeError, match="derivative_at"):
        jacobians(NoDeriv(), np.zeros((1, 12)), np.zeros((1, 4)))


def test_mode_eigenvalues_exclude_h_and_psi():
    fleet, X0, U0 = _trimmed(AnalyticFleet)
    A = jacobians(fleet, X0, U0).A[0]
    lon, lat = mode_eigenvalues(A)
    assert lon.shape == (4,) and lat.shape == (4,)
    np.testing.assert_allclose(np.sort_complex(lat), np.sort_complex(
        np.linalg.eigvals(A[np.ix_([S.beta, S.p, S.r, S.phi], [S.beta, S.p, S.r, S.phi])])))
