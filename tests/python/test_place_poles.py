"""Multi-input pole placement (place, place_poles) against scipy's place_poles and
python-control's place on the same inputs; Model.to_control against linearize and c2d."""

import sys

import control
import numpy as np
import pytest
import scipy.signal

import standstill as ss
from conftest import REL, random_system, rel_err

# scipy warns when its own iteration stops at maxiter; that is its business here.
pytestmark = pytest.mark.filterwarnings("ignore:Convergence was not reached:UserWarning")

#: (seed, n, m) of the multi-input cases.
MULTI_CASES = [(s, n, m) for s, (n, m) in enumerate(
    [(3, 2), (4, 2), (5, 2), (5, 3), (6, 2), (6, 3), (8, 2), (8, 4)])]


def real_poles(n):
    return list(-1.0 - 0.5 * np.arange(n))


def complex_poles(n):
    poles = real_poles(n)
    poles[0], poles[1] = complex(-1.0, 1.0), complex(-1.0, -1.0)
    if n >= 5:
        poles[2], poles[3] = complex(-2.0, 0.5), complex(-2.0, -0.5)
    return poles


def achieved_error(a, b, k, poles):
    """Largest distance of a requested pole to its nearest eigenvalue of A - BK, relative
    to max(|pole|, 1) (each eigenvalue used once)."""
    eig = list(np.linalg.eigvals(a - b @ k))
    worst = 0.0
    for p in sorted(poles, key=lambda z: (z.real, z.imag)):
        i = int(np.argmin([abs(z - p) for z in eig]))
        worst = max(worst, abs(eig.pop(i) - p) / max(abs(p), 1.0))
    return worst


def check_result(a, b, poles, res):
    n, m = b.shape
    k = res.gain_matrix
    assert k.shape == (m, n) and k.dtype == np.float64
    assert achieved_error(a, b, k, poles) < 1e-9
    x = res.X
    assert x.shape == (n, n) and x.dtype == np.complex128
    np.testing.assert_allclose(np.linalg.norm(x, axis=0), 1.0, rtol=1e-12)
    closed = a - b @ k
    assert np.linalg.norm(closed @ x - x @ np.diag(res.requested_poles)) < 1e-9 * max(
        np.linalg.norm(closed), 1.0)
    np.testing.assert_allclose(res.computed_poles, res.requested_poles, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(np.sort_complex(res.requested_poles), np.sort_complex(poles))
    assert res.condition_number == pytest.approx(np.linalg.cond(x), rel=1e-8)


@pytest.mark.parametrize("seed,n,m", MULTI_CASES)
def test_real_poles_against_scipy_knv0(seed, n, m):
    a, b, _, _ = random_system(seed, n, m, discrete=False)
    poles = real_poles(n)
    res = ss.place_poles(a, b, poles)
    check_result(a, b, poles, res)
    ref = scipy.signal.place_poles(a, b, poles, method="KNV0")
    assert achieved_error(a, b, ref.gain_matrix, poles) < 1e-6
    # The same method with the same stopping rule: as well conditioned, or better.
    assert res.condition_number <= 1.05 * np.linalg.cond(ref.X), (
        res.condition_number, np.linalg.cond(ref.X))
    # place returns the same gain; python-control's place (Tits-Yang) places the same
    # poles with another gain of similar conditioning.
    np.testing.assert_array_equal(ss.place(a, b, poles), res.gain_matrix)
    k_ctrl = control.place(a, b, poles)
    assert achieved_error(a, b, k_ctrl, poles) < 1e-6
    yt = scipy.signal.place_poles(a, b, poles)
    assert res.condition_number <= 2.0 * np.linalg.cond(yt.X)


@pytest.mark.parametrize("seed,n,m", [c for c in MULTI_CASES if c[1] >= 4])
def test_complex_poles_against_scipy_yt(seed, n, m):
    # scipy's KNV0 takes real poles only; Tits-Yang (its default, python-control's
    # method) is the reference for complex ones.
    a, b, _, _ = random_system(seed, n, m, discrete=False)
    poles = complex_poles(n)
    res = ss.place_poles(a, b, poles)
    check_result(a, b, poles, res)
    yt = scipy.signal.place_poles(a, b, poles)
    assert res.condition_number <= 2.0 * np.linalg.cond(yt.X), (
        res.condition_number, np.linalg.cond(yt.X))
    k = ss.place(a, b, poles)
    assert achieved_error(a, b, k, poles) < 1e-9
    assert achieved_error(a, b, control.place(a, b, poles), poles) < 1e-6


@pytest.mark.parametrize("seed,n", [(s, n) for s, n in enumerate(range(2, 9))])
def test_single_input_is_unchanged(seed, n):
    a, b, _, _ = random_system(seed, n, 1, discrete=False)
    poles = real_poles(n)
    if n >= 3:
        poles[0], poles[1] = complex(-1.0, 1.0), complex(-1.0, -1.0)
    k = ss.place(a, b, poles)
    res = ss.place_poles(a, b, poles)
    np.testing.assert_array_equal(res.gain_matrix, k)
    assert res.nb_iter == 0 and res.converged
    # The unique single-input gain: the same as python-control's.
    assert rel_err(k, control.place(a, b, poles)) < 1e-6
    closed = a - b @ k
    x = res.X
    assert np.linalg.norm(closed @ x - x @ np.diag(res.requested_poles)) < 1e-8 * np.linalg.norm(closed)
    # Single-input eigenvectors are Vandermonde-like (condition up to 1e10 here): the
    # condition number is itself known to about eps * cond.
    assert res.condition_number == pytest.approx(np.linalg.cond(x), rel=1e-5)


def test_repeated_poles_up_to_rank_b():
    a, b, _, _ = random_system(3, 5, 2, discrete=False)
    poles = [-2.0, -2.0, -1 + 1j, -1 - 1j, -3.0]
    res = ss.place_poles(a, b, poles)
    check_result(a, b, poles, res)
    ref = scipy.signal.place_poles(a, b, poles)
    assert res.condition_number <= 2.0 * np.linalg.cond(ref.X)
    with pytest.raises(ValueError, match=r"requested 3 times, more than rank\(B\) = 2") as info:
        ss.place(a, b, [-2.0, -2.0, -2.0, -3.0, -4.0])
    assert not isinstance(info.value, ss.SolverError)


def test_square_b_gives_orthogonal_eigenvectors():
    a, b, _, _ = random_system(4, 4, 4, discrete=False)
    res = ss.place_poles(a, b, [-1.0, -2.0, -3 + 1j, -3 - 1j])
    assert res.condition_number < 1.0 + 1e-6


def test_errors_and_settings():
    a = np.diag([1.0, 1.0, 2.0])
    b = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ss.SolverError, match="not controllable"):
        ss.place(a, b, [-1.0, -2.0, -3.0])
    with pytest.raises(ss.SolverError, match="not controllable"):
        ss.place_poles(a, b, [-1.0, -2.0, -3.0])
    b = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="KNV0"):
        ss.place_poles(a, b, [-1.0, -2.0, -3.0], method="YT")
    with pytest.raises(ValueError, match="rtol"):
        ss.place_poles(a, b, [-1.0, -2.0, -3.0], rtol=-1.0)
    with pytest.raises(ValueError, match="conjugat"):
        ss.place(a, b, [-1.0, -1 + 1j, -3.0])
    res = ss.place_poles(a, b, [-1.0, -2.0, -3.0], maxiter=0)
    assert res.nb_iter == 0 and not res.converged
    longer = ss.place_poles(a, b, [-1.0, -2.0, -3.0], rtol=1e-10, maxiter=200)
    assert longer.converged and longer.rtol < 1e-10
    assert "PlacePolesResult(" in repr(longer)


@pytest.mark.parametrize("name,motor", [("small-bike-lateral", True), ("small-bike-vertical", False)])
def test_to_control_matches_linearize_and_c2d(name, motor):
    m = ss.model(name, motor=motor)
    a, b = m.linearize()
    sys_c = m.to_control()
    assert isinstance(sys_c, control.StateSpace) and sys_c.dt == 0
    np.testing.assert_array_equal(sys_c.A, a)
    np.testing.assert_array_equal(sys_c.B, b)
    np.testing.assert_array_equal(sys_c.C, np.eye(m.nx))
    np.testing.assert_array_equal(sys_c.D, np.zeros((m.nx, m.nu)))
    assert list(sys_c.input_labels) == m.input_names
    dt = 0.01
    sys_d = m.to_control(dt=dt)
    assert sys_d.dt == dt
    ref = control.c2d(sys_c, dt, method="zoh")
    assert rel_err(sys_d.A, ref.A) < REL and rel_err(sys_d.B, ref.B) < REL
    ad, bd = ss.c2d(a, b, dt)
    np.testing.assert_array_equal(sys_d.A, ad)
    np.testing.assert_array_equal(sys_d.B, bd)
    np.testing.assert_array_equal(sys_d.C, np.eye(m.nx))
    # A linear model, and a gain designed on the converted system.
    lin = ss.linear_model(a, b)
    np.testing.assert_array_equal(lin.to_control(dt).A, ad)
    k, _, _ = control.dlqr(sys_d, np.eye(m.nx), np.eye(m.nu))
    assert rel_err(k, ss.dlqr(ad, bd, np.eye(m.nx), np.eye(m.nu))[0]) < 1e-8


def test_to_control_errors(monkeypatch):
    m = ss.model("small-bike-lateral")
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="dt must be positive"):
            m.to_control(dt=bad)
    # Without python-control: an ImportError that says what to install.
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match="pip install control"):
        m.to_control()
