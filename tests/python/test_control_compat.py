"""What python-control users try with the Riccati solvers and LQR, against python-control
and scipy on the same inputs: an indefinite state weight, the descriptor matrix E,
integral action, and state-space systems in place of (A, B)."""

import types

import control
import numpy as np
import pytest
import scipy.linalg

import standstill as ss
from conftest import REL, SYSTEM_CASES, random_system, rel_err

#: The issue's indefinite weight (eigenvalues 1 +- sqrt 2).
Q_INDEFINITE = np.array([[2.0, 1.0], [1.0, 0.0]])
A_DISCRETE = np.array([[1.0, 1.0], [0.0, 1.0]])
A_CONTINUOUS = np.array([[0.0, 1.0], [0.0, 0.0]])
B2 = np.array([[0.0], [1.0]])


def stabilizing(a, b, k, discrete, e=None):
    """Whether A - B K (with respect to E) is stable."""
    ac = a - b @ k
    if e is not None:
        ac = np.linalg.solve(e, ac)
    poles = np.linalg.eigvals(ac)
    return bool(np.all(np.abs(poles) < 1.0) if discrete else np.all(poles.real < 0.0))


# --- An indefinite state weight ---------------------------------------------------------


def test_the_issues_indefinite_weight_matches_scipy_and_python_control():
    s = ss.dare(A_DISCRETE, B2, Q_INDEFINITE, 1.0)
    assert rel_err(s, scipy.linalg.solve_discrete_are(A_DISCRETE, B2, Q_INDEFINITE, 1.0)) < REL
    k, s2, e = ss.dlqr(A_DISCRETE, B2, Q_INDEFINITE, 1.0)
    k_ref, s_ref, e_ref = control.dlqr(A_DISCRETE, B2, Q_INDEFINITE, 1.0)
    assert rel_err(k, k_ref) < REL and rel_err(s2, s_ref) < REL
    np.testing.assert_allclose(np.sort_complex(e), np.sort_complex(e_ref), rtol=1e-9)
    s = ss.care(A_CONTINUOUS, B2, Q_INDEFINITE, 1.0)
    assert rel_err(s, scipy.linalg.solve_continuous_are(A_CONTINUOUS, B2, Q_INDEFINITE, 1.0)) < REL
    k, s2, e = ss.lqr(A_CONTINUOUS, B2, Q_INDEFINITE, 1.0)
    k_ref, s_ref, e_ref = control.lqr(A_CONTINUOUS, B2, Q_INDEFINITE, 1.0)
    assert rel_err(k, k_ref) < REL and rel_err(s2, s_ref) < REL
    np.testing.assert_allclose(np.sort_complex(e), np.sort_complex(e_ref), rtol=1e-9)
    # The closed form of the continuous case: s12 = sqrt 2, s22 = 2^(3/4).
    np.testing.assert_allclose(s[0, 1], np.sqrt(2.0), rtol=1e-13)
    np.testing.assert_allclose(s[1, 1], 2.0 ** 0.75, rtol=1e-13)


def indefinite_weight(seed, n):
    """A random weight whose smallest eigenvalue is moved to -0.3 (indefinite)."""
    rng = np.random.default_rng(1000 + seed)
    g = rng.standard_normal((n, n))
    q = g @ g.T / n + 0.1 * np.eye(n)
    values, vectors = np.linalg.eigh(q)
    u = vectors[:, :1]
    return q - (values[0] + 0.3) * (u @ u.T)


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES)
def test_random_indefinite_weights_agree_with_scipy(seed, n, m):
    """Where scipy finds a stabilizing solution, ours is the same; where it finds none,
    ours says so (SolverError)."""
    for discrete in (True, False):
        a, b, _, r = random_system(seed, n, m, discrete=discrete)
        q = indefinite_weight(seed, n)
        assert np.min(np.linalg.eigvalsh(q)) < 0
        solve_ref = scipy.linalg.solve_discrete_are if discrete else scipy.linalg.solve_continuous_are
        try:
            s_ref = solve_ref(a, b, q, r)
            if discrete:
                k_ref = np.linalg.solve(b.T @ s_ref @ b + r, b.T @ s_ref @ a)
            else:
                k_ref = np.linalg.solve(r, b.T @ s_ref)
            ref_ok = stabilizing(a, b, k_ref, discrete)
        except (np.linalg.LinAlgError, ValueError):
            ref_ok = False
        design = ss.dlqr if discrete else ss.lqr
        if ref_ok and discrete and np.min(np.linalg.eigvalsh(b.T @ s_ref @ b + r)) <= 0:
            # A stabilizing solution at which B'XB + R is not definite: outside what
            # Newton's iteration covers (and not an optimal control); either outcome.
            try:
                k, s, _ = design(a, b, q, r)
                assert rel_err(s, s_ref) < 1e-8
            except ss.SolverError:
                pass
        elif ref_ok:
            k, s, _ = design(a, b, q, r)
            assert rel_err(s, s_ref) < 1e-8, (seed, discrete)
            assert rel_err(k, k_ref) < 1e-8, (seed, discrete)
            assert stabilizing(a, b, k, discrete)
        else:
            with pytest.raises(ss.SolverError, match="no stabilizing solution"):
                design(a, b, q, r)


def test_no_stabilizing_solution_raises_a_solver_error():
    # x^2 + x + 1 = 0 (discrete) and x^2 + 1 = 0 (continuous): no real solution.
    with pytest.raises(ss.SolverError, match="dare: no stabilizing solution"):
        ss.dare([[1.0]], [[1.0]], [[-1.0]], 1.0)
    with pytest.raises(ss.SolverError, match="care: no stabilizing solution"):
        ss.care([[0.0]], [[1.0]], [[-1.0]], 1.0)
    with pytest.raises(np.linalg.LinAlgError):
        scipy.linalg.solve_continuous_are(np.zeros((1, 1)), np.ones((1, 1)), -np.ones((1, 1)), 1.0)


# --- The descriptor matrix E ------------------------------------------------------------


def random_e(seed, n):
    rng = np.random.default_rng(2000 + seed)
    return np.eye(n) + 0.3 * rng.standard_normal((n, n))


def descriptor_reference(solve, control_solve, a, b, q, r, cross, e):
    """X from scipy (and python-control, which calls it) with E, or, where scipy's check
    of the pencil gives up ("eigenvalues too close to the unit circle", which E^-1 A
    near the boundary can trigger), from scipy on the reduced problem in E^-1 A, E^-1 B:
    X = E^-T Y E^-1."""
    try:
        x_ref = solve(a, b, q, r, e=e, s=cross)
    except np.linalg.LinAlgError:
        e_inv = np.linalg.inv(e)
        y = solve(e_inv @ a, e_inv @ b, q, r, s=cross)
        return e_inv.T @ y @ e_inv
    assert rel_err(control_solve(a, b, q, r, cross, e)[0], x_ref) < REL
    return x_ref


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES)
def test_descriptor_dare_and_care_match(seed, n, m):
    rng = np.random.default_rng(3000 + seed)
    e = random_e(seed, n)
    cross = 0.05 * rng.standard_normal((n, m))
    a, b, q, r = random_system(seed, n, m, discrete=True)
    x = ss.dare(a, b, q, r, cross, e)
    x_ref = descriptor_reference(scipy.linalg.solve_discrete_are, control.dare, a, b, q, r, cross, e)
    assert rel_err(x, x_ref) < REL
    a, b, q, r = random_system(seed, n, m, discrete=False)
    x = ss.care(a, b, q, r, cross, e)
    x_ref = descriptor_reference(scipy.linalg.solve_continuous_are, control.care, a, b, q, r, cross, e)
    assert rel_err(x, x_ref) < REL


def test_descriptor_without_cross_weight_matches_python_control():
    a, b, q, r = random_system(3, 4, 2, discrete=True)
    e = np.diag([2.0, 1.0, 0.5, 1.5]) + 0.1 * np.triu(np.ones((4, 4)), 1)
    assert rel_err(ss.dare(a, b, q, r, E=e), control.dare(a, b, q, r, E=e)[0]) < REL
    assert rel_err(ss.care(a, b, q, r, E=e), control.care(a, b, q, r, E=e)[0]) < REL


def test_descriptor_forms_and_errors():
    a, b, q, r = random_system(0, 3, 1, discrete=False)
    # care's R defaults to the identity, as python-control's.
    assert rel_err(ss.care(a, b, q), control.care(a, b, q)[0]) < REL
    # E = I is the standard equation; the cross weight is still accepted as N.
    np.testing.assert_array_equal(ss.care(a, b, q, r, E=np.eye(3)), ss.care(a, b, q, r))
    n_cross = 0.05 * np.ones((3, 1))
    np.testing.assert_array_equal(ss.dare(a * 0.5, b, q, r, N=n_cross), ss.dare(a * 0.5, b, q, r, n_cross))
    with pytest.raises(TypeError, match="cross weight once"):
        ss.dare(a, b, q, r, S=n_cross, N=n_cross)
    singular = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 0.0]])
    for solve in (ss.dare, ss.care):
        with pytest.raises(ValueError, match="`E`: must be nonsingular") as info:
            solve(a, b, q, r, E=singular)
        assert not isinstance(info.value, ss.SolverError)
        with pytest.raises(ValueError, match=r"E must have shape \(3, 3\)"):
            solve(a, b, q, r, E=np.eye(2))
    # An indefinite weight with a descriptor matrix.
    e = np.array([[2.0, 0.5], [0.0, 1.0]])
    x = ss.dare(A_DISCRETE, B2, Q_INDEFINITE, 1.0, E=e)
    assert rel_err(x, scipy.linalg.solve_discrete_are(A_DISCRETE, B2, Q_INDEFINITE, 1.0, e=e)) < REL


# --- Integral action --------------------------------------------------------------------


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES)
def test_integral_action_matches_python_control(seed, n, m):
    rng = np.random.default_rng(4000 + seed)
    p = 1 + seed % min(m, 2)
    c_int = rng.standard_normal((p, n))
    for discrete in (True, False):
        a, b, _, r = random_system(seed, n, m, discrete=discrete)
        g = rng.standard_normal((n + p, n + p))
        q = g @ g.T / (n + p) + 0.1 * np.eye(n + p)
        design, design_ref = (ss.dlqr, control.dlqr) if discrete else (ss.lqr, control.lqr)
        k, s, e = design(a, b, q, r, integral_action=c_int)
        k_ref, s_ref, e_ref = design_ref(a, b, q, r, integral_action=c_int)
        assert k.shape == k_ref.shape == (m, n + p)
        assert s.shape == s_ref.shape == (n + p, n + p)
        assert e.shape == e_ref.shape == (n + p,)
        assert rel_err(k, k_ref) < REL, discrete
        assert rel_err(s, s_ref) < REL, discrete
        np.testing.assert_allclose(np.sort_complex(e), np.sort_complex(e_ref), rtol=1e-7, atol=1e-9)


def test_integral_action_with_a_system_and_its_errors():
    sys = control.ss(A_CONTINUOUS, B2, np.eye(2), np.zeros((2, 1)))
    c_int = np.array([[1.0, 0.0]])
    q = np.diag([1.0, 1.0, 2.0])
    k, s, e = ss.lqr(sys, q, 1.0, integral_action=c_int)
    k_ref, s_ref, _ = control.lqr(sys, q, 1.0, integral_action=c_int)
    assert rel_err(k, k_ref) < REL and rel_err(s, s_ref) < REL
    # A list is accepted where python-control needs an ndarray.
    k2, _, _ = ss.lqr(sys, q, 1.0, integral_action=[[1, 0]])
    np.testing.assert_array_equal(k, k2)
    with pytest.raises(ValueError, match=r"Q must have shape \(3, 3\)"):
        ss.dlqr(A_DISCRETE, B2, np.eye(2), 1.0, integral_action=c_int)
    with pytest.raises(ValueError, match=r"integral_action must have shape \(p, 2\)"):
        ss.dlqr(A_DISCRETE, B2, q, 1.0, integral_action=np.ones((1, 3)))
    with pytest.raises(ValueError, match=r"N must have shape \(3, 1\)"):
        ss.lqr(A_CONTINUOUS, B2, q, 1.0, np.zeros((2, 1)), integral_action=c_int)


# --- State-space systems in place of (A, B) ---------------------------------------------


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES[:6])
def test_systems_go_straight_in(seed, n, m):
    a, b, q, r = random_system(seed, n, m, discrete=False)
    sys = control.ss(a, b, np.eye(n), np.zeros((n, m)))
    for ours, ref in zip(ss.lqr(sys, q, r), control.lqr(sys, q, r)):
        assert rel_err(ours, ref) < REL or rel_err(np.sort_complex(ours), np.sort_complex(ref)) < REL
    ad, bd = ss.c2d(sys, 0.05)
    sysd_ref = control.c2d(sys, 0.05)
    assert rel_err(ad, sysd_ref.A) < REL and rel_err(bd, sysd_ref.B) < REL
    np.testing.assert_array_equal(ss.c2d(sys, Ts=0.05)[0], ad)
    a, b, q, r = random_system(seed, n, m, discrete=True)
    sysd = control.ss(a, b, np.eye(n), np.zeros((n, m)), 0.05)
    k, s, _ = ss.dlqr(sysd, q, r)
    k_ref, s_ref, _ = control.dlqr(sysd, q, r)
    assert rel_err(k, k_ref) < REL and rel_err(s, s_ref) < REL
    # lqr of a discrete-time system is dlqr, as in python-control.
    k2, s2, _ = ss.lqr(sysd, q, r)
    k2_ref, _, _ = control.lqr(sysd, q, r)
    np.testing.assert_array_equal(k2, k)
    assert rel_err(k2, k2_ref) < REL
    # With the cross weight, positionally and by keyword.
    cross = 0.05 * np.ones((n, m))
    k3, _, _ = ss.dlqr(sysd, q, r, cross)
    assert rel_err(k3, control.dlqr(sysd, q, r, cross)[0]) < REL
    np.testing.assert_array_equal(ss.dlqr(sysd, Q=q, R=r, N=cross)[0], k3)


def test_any_object_with_a_and_b_is_a_system():
    sys = types.SimpleNamespace(A=A_CONTINUOUS, B=B2)
    k, _, _ = ss.lqr(sys, np.eye(2), 1.0)
    np.testing.assert_allclose(k, [[1.0, np.sqrt(3.0)]], rtol=1e-12)
    discrete = types.SimpleNamespace(A=A_DISCRETE, B=B2, dt=True)
    np.testing.assert_array_equal(ss.lqr(discrete, np.eye(2), 1.0)[0], ss.dlqr(A_DISCRETE, B2, np.eye(2), 1.0)[0])
    unspecified = types.SimpleNamespace(A=A_DISCRETE, B=B2, dt=None)
    np.testing.assert_array_equal(ss.dlqr(unspecified, np.eye(2), 1.0)[0], ss.dlqr(A_DISCRETE, B2, np.eye(2), 1.0)[0])


def test_system_errors_name_the_argument():
    sysc = control.ss(A_CONTINUOUS, B2, np.eye(2), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="dlqr needs a discrete-time system"):
        ss.dlqr(sysc, np.eye(2), 1.0)
    with pytest.raises(ValueError, match="c2d needs a continuous-time system"):
        ss.c2d(control.c2d(sysc, 0.1), 0.1)
    bad = types.SimpleNamespace(A=A_CONTINUOUS, B=np.ones((3, 1)))
    with pytest.raises(ValueError, match=r"sys.B must have shape \(2, m\)"):
        ss.lqr(bad, np.eye(2), 1.0)
    with pytest.raises(ValueError, match=r"Q must have shape \(2, 2\), got shape \(3, 3\)"):
        ss.lqr(sysc, np.eye(3), 1.0)
    with pytest.raises(ValueError, match=r"R must have shape \(1, 1\)"):
        ss.dlqr(control.c2d(sysc, 0.1), np.eye(2), np.eye(2))
    with pytest.raises(TypeError, match="needs Q and R"):
        ss.lqr(sysc, np.eye(2))
    with pytest.raises(TypeError, match="at most 4 positional"):
        ss.lqr(sysc, np.eye(2), 1.0, np.zeros((2, 1)), np.zeros((2, 1)))
    with pytest.raises(TypeError, match="sampling period"):
        ss.c2d(sysc)
    with pytest.raises(ValueError, match='method="zoh" only'):
        ss.c2d(A_CONTINUOUS, B2, 0.1, method="tustin")


# --- A singular input weight R (discrete) ------------------------------------------------


@pytest.mark.parametrize("seed,n,m", [(s, n, m) for (s, n, m) in SYSTEM_CASES if m >= 2])
def test_a_singular_input_weight_matches_scipy(seed, n, m):
    # One input costs nothing: R = diag(r_1, ..., 0). scipy's extended pencil solves it.
    a, b, q, r = random_system(seed, n, m, discrete=True)
    r_singular = np.diag(np.r_[np.diag(r)[:-1], 0.0])
    cross = 0.1 * np.random.default_rng(seed).standard_normal((n, m))
    for s in [None, cross]:
        x_ref = scipy.linalg.solve_discrete_are(a, b, q, r_singular, s=s)
        x = ss.dare(a, b, q, r_singular, s)
        assert rel_err(x, x_ref) < 1e-7
        k, x_lqr, poles = ss.dlqr(a, b, q, r_singular, s)
        assert rel_err(x_lqr, x_ref) < 1e-7
        bt_x = b.T @ x_ref
        k_ref = np.linalg.solve(bt_x @ b + r_singular, bt_x @ a + (0 if s is None else s.T))
        assert rel_err(k, k_ref) < 1e-7
        assert np.all(np.abs(poles) < 1.0)


def test_a_zero_weight_is_dead_beat_and_care_refuses_it():
    a = np.array([[1.2, 0.3], [-0.1, 0.9]])
    b = np.array([[1.0, 0.2], [0.0, 0.5]])
    q = np.array([[2.0, 0.3], [0.3, 1.0]])
    k, x, poles = ss.dlqr(a, b, q, np.zeros((2, 2)))
    np.testing.assert_allclose(x, q, atol=1e-12)
    np.testing.assert_allclose(k, np.linalg.solve(b, a), atol=1e-12)
    np.testing.assert_allclose(np.abs(poles), 0.0, atol=1e-6)
    with pytest.raises(ValueError, match="R is not positive definite"):
        ss.care(a, b, q, np.diag([1.0, 0.0]))
    with pytest.raises(ValueError, match="R is not positive definite"):
        ss.dare(a, b, q, np.diag([1.0, -1e-3]))
