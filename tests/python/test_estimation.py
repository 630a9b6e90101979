"""dlqe and lqe (steady-state Kalman filters) against python-control, scipy's Riccati
solvers on the dual problem, and a Monte Carlo run of the estimator in the bicycle's
LQG loop; python-control's call forms; every error case."""

import control
import numpy as np
import pytest
import scipy.linalg

import standstill as ss
from conftest import REL, SYSTEM_CASES, assert_agrees, random_system, rel_err

DT = 0.01


def estimation_problem(seed, n, p, discrete):
    """A random (A, G, C, QN, RN, NN): A from conftest's random systems (some modes
    unstable), generic G and C (hence detectable), definite covariances, and a cross
    covariance small enough that [[QN, NN], [NN', RN]] stays definite."""
    a, _, _, _ = random_system(seed, n, 1, discrete)
    rng = np.random.default_rng(200 + seed)
    k = max(1, n // 2)
    g = rng.standard_normal((n, k))
    c = rng.standard_normal((p, n))
    h = rng.standard_normal((k, k))
    qn = h @ h.T / k + 0.1 * np.eye(k)
    h = rng.standard_normal((p, p))
    rn = h @ h.T / p + 0.5 * np.eye(p)
    nn = 0.05 * rng.standard_normal((k, p))
    return a, g, c, qn, rn, nn


def dlqe_residual(a, g, c, qn, rn, p, nn=None):
    """Relative residual of the estimator DARE, written as the filter's covariance
    recursion (not as the dual regulator's)."""
    cross = a @ p @ c.T + (0 if nn is None else g @ nn)
    term = cross @ np.linalg.solve(c @ p @ c.T + rn, cross.T)
    res = a @ p @ a.T - p - term + g @ qn @ g.T
    return float(np.linalg.norm(res) / np.linalg.norm(p))


def lqe_residual(a, g, c, qn, rn, p, nn=None):
    cross = p @ c.T + (0 if nn is None else g @ nn)
    res = a @ p + p @ a.T - cross @ np.linalg.solve(rn, cross.T) + g @ qn @ g.T
    return float(np.linalg.norm(res) / np.linalg.norm(p))


def control_dlqe(a, g, c, qn, rn):
    """``control.dlqe`` on the same problem with the noise input folded into QN
    (G = I, QN = G QN G', symmetrized): python-control requires G QN G' as it computes
    it to be symmetric to an absolute 2e-16, which rounding breaks for generic inputs."""
    gqg = g @ qn @ g.T
    return control.dlqe(a, np.eye(a.shape[0]), c, (gqg + gqg.T) / 2, rn)


def control_lqe(a, g, c, qn, rn):
    """``control.lqe``, as :func:`control_dlqe`."""
    gqg = g @ qn @ g.T
    return control.lqe(a, np.eye(a.shape[0]), c, (gqg + gqg.T) / 2, rn)


def same_eigenvalues(e, matrix):
    np.testing.assert_allclose(
        np.sort_complex(e), np.sort_complex(np.linalg.eigvals(matrix)), rtol=1e-8, atol=1e-10)


CASES = [(seed, n, p) for seed, (n, p) in enumerate(
    [(2, 1), (3, 1), (3, 2), (4, 2), (5, 1), (5, 3), (6, 2), (6, 3), (8, 2)])]


@pytest.mark.parametrize("seed,n,p", CASES)
def test_dlqe_matches_python_control_and_scipy(seed, n, p):
    a, g, c, qn, rn, _ = estimation_problem(seed, n, p, discrete=True)
    l, pp, e = ss.dlqe(a, g, c, qn, rn)
    l_ref, p_ref, e_ref = control_dlqe(a, g, c, qn, rn)
    assert l.shape == (n, p) and pp.shape == (n, n) and e.shape == (n,)
    assert l.dtype == np.float64 and e.dtype == np.complex128
    assert rel_err(l, l_ref) < REL
    assert rel_err(pp, p_ref) < REL
    np.testing.assert_allclose(np.sort_complex(e), np.sort_complex(e_ref), rtol=1e-8, atol=1e-10)
    # scipy on the dual regulator problem (A', C', G QN G', RN).
    p_scipy = scipy.linalg.solve_discrete_are(a.T, c.T, g @ qn @ g.T, rn)
    assert rel_err(pp, p_scipy) < REL
    # python-control's convention: the predictor gain L = A P C' (C P C' + RN)^-1 and
    # E = eig(A - L C), inside the unit circle.
    assert rel_err(l, a @ pp @ c.T @ np.linalg.inv(c @ pp @ c.T + rn)) < 1e-10
    same_eigenvalues(e, a - l @ c)
    assert np.all(np.abs(e) < 1.0)
    assert dlqe_residual(a, g, c, qn, rn, pp) < 1e-12


@pytest.mark.parametrize("seed,n,p", CASES)
def test_lqe_matches_python_control_and_scipy(seed, n, p):
    a, g, c, qn, rn, _ = estimation_problem(seed, n, p, discrete=False)
    l, pp, e = ss.lqe(a, g, c, qn, rn)
    l_ref, p_ref, e_ref = control_lqe(a, g, c, qn, rn)
    assert rel_err(l, l_ref) < REL
    assert rel_err(pp, p_ref) < REL
    np.testing.assert_allclose(np.sort_complex(e), np.sort_complex(e_ref), rtol=1e-8, atol=1e-10)
    p_scipy = scipy.linalg.solve_continuous_are(a.T, c.T, g @ qn @ g.T, rn)
    assert rel_err(pp, p_scipy) < REL
    assert rel_err(l, pp @ c.T @ np.linalg.inv(rn)) < 1e-10
    same_eigenvalues(e, a - l @ c)
    assert np.all(e.real < 0.0)
    assert lqe_residual(a, g, c, qn, rn, pp) < 1e-12


@pytest.mark.parametrize("seed,n,p", CASES[::2])
def test_cross_covariance_against_scipy(seed, n, p):
    # python-control does not implement NN; scipy's solvers take the dual cross term
    # s = G NN.
    a, g, c, qn, rn, nn = estimation_problem(seed, n, p, discrete=True)
    l, pp, e = ss.dlqe(a, g, c, qn, rn, nn)
    p_ref = scipy.linalg.solve_discrete_are(a.T, c.T, g @ qn @ g.T, rn, s=g @ nn)
    assert rel_err(pp, p_ref) < REL
    assert dlqe_residual(a, g, c, qn, rn, pp, nn) < 1e-12
    assert rel_err(l, (a @ pp @ c.T + g @ nn) @ np.linalg.inv(c @ pp @ c.T + rn)) < 1e-10
    same_eigenvalues(e, a - l @ c)
    with pytest.raises(control.ControlNotImplemented):
        control.dlqe(a, g, c, qn, rn, nn)

    a, g, c, qn, rn, nn = estimation_problem(seed, n, p, discrete=False)
    l, pp, e = ss.lqe(a, g, c, qn, rn, nn)
    p_ref = scipy.linalg.solve_continuous_are(a.T, c.T, g @ qn @ g.T, rn, s=g @ nn)
    assert rel_err(pp, p_ref) < REL
    assert lqe_residual(a, g, c, qn, rn, pp, nn) < 1e-12
    assert rel_err(l, (pp @ c.T + g @ nn) @ np.linalg.inv(rn)) < 1e-10
    same_eigenvalues(e, a - l @ c)


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES[:6])
def test_dlqe_is_dlqr_of_the_dual(seed, n, m):
    a, b, q, r = random_system(seed, n, m, discrete=True)
    # Estimator (A', B', Q, R) with G = I: dual of the regulator (A, B, Q, R).
    l, p, e = ss.dlqe(a.T, np.eye(n), b.T, q, r)
    k_ref, s_ref, _ = control.dlqr(a, b, q, r)
    assert rel_err(l, k_ref.T) < REL
    assert rel_err(p, s_ref) < REL


def assert_same_filter(ours, ref):
    """Two (L, P, E) agree: the gains and covariances to REL, the poles as sets."""
    assert rel_err(ours[0], ref[0]) < REL
    assert rel_err(ours[1], ref[1]) < REL
    np.testing.assert_allclose(
        np.sort_complex(ours[2]), np.sort_complex(ref[2]), rtol=1e-8, atol=1e-10)


def test_python_controls_call_forms():
    a, g, c, _, rn, nn = estimation_problem(3, 4, 2, discrete=True)
    # Dyadic G and QN, so that G QN G' is exactly symmetric as python-control needs
    # it (see control_dlqe).
    g = np.round(4 * g) / 4
    qn = np.diag([0.5, 2.0])
    expected = ss.dlqe(a, g, c, qn, rn)
    sysd = control.ss(a, g, c, np.zeros((2, g.shape[1])), DT)
    assert_same_filter(ss.dlqe(sysd, qn, rn), control.dlqe(sysd, qn, rn))
    for ours, same in zip(ss.dlqe(sysd, qn, rn), expected):
        assert np.array_equal(ours, same)
    # lqe on a discrete-time system is dlqe, as in python-control.
    for ours, same in zip(ss.lqe(sysd, qn, rn), expected):
        assert np.array_equal(ours, same)
    # The system form with a cross covariance, and keywords.
    with_nn = ss.dlqe(sysd, qn, rn, nn)
    for ours, same in zip(with_nn, ss.dlqe(a, g, c, qn, rn, NN=nn)):
        assert np.array_equal(ours, same)
    for ours, same in zip(ss.dlqe(A=a, G=g, C=c, QN=qn, RN=rn), expected):
        assert np.array_equal(ours, same)

    a, g, c, _, rn, _ = estimation_problem(3, 4, 2, discrete=False)
    g = np.round(4 * g) / 4
    sysc = control.ss(a, g, c, 0)
    assert_same_filter(ss.lqe(sysc, qn, rn), control.lqe(sysc, qn, rn))
    with pytest.raises(ValueError, match="discrete-time system"):
        ss.dlqe(sysc, qn, rn)
    # Lists, integers and scalar covariances, as python-control accepts them.
    l, p, _ = ss.dlqe([[1, 1], [0, 1]], [[0], [1]], [[1, 0]], 1, 2)
    l_ref, p_ref, _ = control.dlqe(np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.0], [1.0]]),
                                  np.array([[1.0, 0.0]]), 1.0, 2.0)
    assert rel_err(l, l_ref) < REL and rel_err(p, p_ref) < REL


def test_scalar_closed_forms():
    # x[n+1] = a x + g w, y = c x + v: c^2 P^2 + (r (1 - a^2) - g^2 q c^2) P - g^2 q r = 0.
    for a, g, c, q, r in [(0.5, 1.0, 1.0, 1.0, 1.0), (1.3, 0.5, 2.0, 3.0, 0.1)]:
        b = r * (1 - a * a) - g * g * q * c * c
        p = (-b + np.sqrt(b * b + 4 * c * c * g * g * q * r)) / (2 * c * c)
        l, pp, e = ss.dlqe([[a]], [[g]], [[c]], q, r)
        assert abs(pp[0, 0] - p) < 1e-13 * p
        assert abs(l[0, 0] - a * p * c / (c * c * p + r)) < 1e-12
        assert abs(e[0] - (a - l[0, 0] * c)) < 1e-12
    # dx/dt = a x + w, y = x + v: P = a r + sqrt(a^2 r^2 + q r).
    a, q, r = 0.5, 4.0, 1.0
    l, pp, e = ss.lqe([[a]], [[1.0]], [[1.0]], q, r)
    assert abs(pp[0, 0] - (a * r + np.sqrt(a * a * r * r + q * r))) < 1e-12
    assert abs(e[0].real + np.sqrt(a * a + q / r)) < 1e-12


# -----------------------------------------------------------------------------------------
# The bicycle with a realistic sensor set.

#: Sensor figures of the order of a consumer MEMS IMU's datasheet (MPU-6050 class: gyro
#: rate noise 0.005 deg/s/sqrt(Hz), accelerometer 400 ug/sqrt(Hz)), sampled at 100 Hz
#: with a 50 Hz bandwidth; a gyro bias random walk of 0.01 deg/s/sqrt(s); a 1024-line
#: encoder read in quadrature (4096 counts per turn, quantization variance step^2 / 12).
GYRO_STD = np.deg2rad(0.005) * np.sqrt(50.0)
ACCEL_STD = 400e-6 * 9.81 * np.sqrt(50.0)
BIAS_WALK = np.deg2rad(0.01)
ENCODER_STEP = 2 * np.pi / 4096
IMU_HEIGHT = 0.3  # m above the ground line
#: Process noise: a roll-acceleration disturbance (rad/s^2, held over a sample) and
#: noise on the applied voltage (V).
ROLL_DISTURBANCE_STD = 0.5
VOLTAGE_STD = 0.2


def bicycle_estimation_problem():
    """The default preset's 5-state motor model at 10 ms, with a sixth state, the gyro
    bias (a random walk), measured by the gyro (roll rate + bias), a lateral
    accelerometer (g roll - h roll'': linear in state and input; the roll acceleration
    includes the pendulum's reaction through the model) and the pendulum encoder.
    Returns (Ad, Bd, G, C, D, QN, RN, K) with K the paper's DLQR gain on the 5 states."""
    bike = ss.model("small-bike-lateral", motor=True)
    a, b = bike.linearize()
    gravity = bike.params["gravity_m_s2"]
    ad5, bd5 = ss.c2d(a, b, DT)
    # The roll disturbance discretized with a hold, as the input is.
    _, gd_roll = ss.c2d(a, np.array([[0.0], [1.0], [0.0], [0.0], [0.0]]), DT)
    ad = np.eye(6)
    ad[:5, :5] = ad5
    bd = np.vstack([bd5, [[0.0]]])
    g = np.zeros((6, 3))
    g[:5, 0:1] = gd_roll
    g[:5, 1:2] = bd5
    g[5, 2] = 1.0
    accel_c = np.zeros(6)
    accel_c[0] = gravity
    accel_c[:5] -= IMU_HEIGHT * a[1, :]
    c = np.array([
        [0.0, 1.0, 0.0, 0.0, 0.0, 1.0],  # gyro: roll rate + bias
        accel_c,                          # lateral accelerometer
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],  # pendulum encoder
    ])
    d = np.array([[0.0], [-IMU_HEIGHT * b[1, 0]], [0.0]])
    qn = np.diag([ROLL_DISTURBANCE_STD**2, VOLTAGE_STD**2, BIAS_WALK**2 * DT])
    rn = np.diag([GYRO_STD**2, ACCEL_STD**2, ENCODER_STEP**2 / 12])
    q = np.diag(bike.preset["dlqr"]["q_diag"])
    k, _, _ = ss.dlqr(ad5, bd5, q, bike.preset["dlqr"]["r"])
    return ad, bd, g, c, d, qn, rn, k


def test_bicycle_filter_matches_python_control_and_scipy():
    ad, _, g, c, _, qn, rn, _ = bicycle_estimation_problem()
    l, p, e = ss.dlqe(ad, g, c, qn, rn)
    l_ref, p_ref, e_ref = control_dlqe(ad, g, c, qn, rn)
    p_scipy = scipy.linalg.solve_discrete_are(ad.T, c.T, g @ qn @ g.T, rn)
    ours = dlqe_residual(ad, g, c, qn, rn, p)
    assert ours < 1e-12
    assert_agrees(p, p_ref, ours, dlqe_residual(ad, g, c, qn, rn, p_ref), "bicycle P")
    assert_agrees(p, p_scipy, ours, dlqe_residual(ad, g, c, qn, rn, p_scipy), "bicycle P scipy")
    assert_agrees(l, l_ref, ours, dlqe_residual(ad, g, c, qn, rn, p_ref), "bicycle L")
    np.testing.assert_allclose(np.sort_complex(e), np.sort_complex(e_ref), rtol=1e-8, atol=1e-10)
    same_eigenvalues(e, ad - l @ c)
    assert np.all(np.abs(e) < 1.0)
    # A sensor more can only help: without the accelerometer the error covariance is
    # larger in the matrix order (the optimal filter on fewer measurements is one the
    # full filter could have been), and the roll's error strictly so.
    keep = [0, 2]
    _, p_less, _ = ss.dlqe(ad, g, c[keep], qn, rn[np.ix_(keep, keep)])
    assert np.min(np.linalg.eigvalsh(p_less - p)) > -1e-12 * np.max(np.abs(p))
    assert p_less[0, 0] > p[0, 0]


def run_lqg(ad, bd, g, c, qn, rn, k, p, m, runs=4000, steps=300, seed=12):
    """The bicycle's LQG loop, ``runs`` independent runs side by side: the sensors are
    read, the estimate updated with ``m``, the input ``u = -K x^[n|n]`` computed from
    it (on the bicycle's 5 states) and the estimate predicted. The runs start with the
    estimation error drawn from N(0, P). Returns the a-priori and a-posteriori errors
    after the last step and the innovations of every step, (steps, 3, runs)."""
    rng = np.random.default_rng(seed)
    x_hat = np.zeros((6, runs))
    x = np.linalg.cholesky(p + 1e-30 * np.eye(6)) @ rng.standard_normal((6, runs))
    innovations = np.empty((steps, 3, runs))
    for n in range(steps + 1):
        v = np.sqrt(np.diag(rn))[:, None] * rng.standard_normal((3, runs))
        e = c @ x + v - c @ x_hat
        x_post = x_hat + m @ e
        if n == steps:
            return x - x_hat, x - x_post, innovations
        innovations[n] = e
        u = -k @ x_post[:5]
        w = np.sqrt(np.diag(qn))[:, None] * rng.standard_normal((3, runs))
        x_hat = ad @ x_post + bd @ u
        x = ad @ x + bd @ u + g @ w


def largest_lagged_correlation(innovations, lags=3):
    """The largest |normalized correlation| between innovation channels at lags
    1..lags, averaged over steps and runs."""
    var = np.mean(innovations**2, axis=(0, 2))
    largest = 0.0
    for lag in range(1, lags + 1):
        cov = np.einsum("nir,njr->ij", innovations[lag:], innovations[:-lag])
        cov /= innovations[lag:].shape[0] * innovations.shape[2]
        largest = max(largest, float(np.max(np.abs(cov / np.sqrt(np.outer(var, var))))))
    return largest


def test_bicycle_lqg_monte_carlo():
    # The estimator in the loop it is made for, on the measurement-updated estimate
    # (M = P C' (C P C' + RN)^-1). If P is the steady-state error covariance of the
    # filter, the error keeps it at every step (and a-posteriori P - M (C P C' + RN) M'),
    # in the closed loop too: the known input cancels from the error. If the gain is
    # the optimal one, the innovations are white; a covariance check alone could not
    # tell (the covariance is stationary in the gain at the optimum), the whiteness can.
    ad, bd, g, c, d, qn, rn, k = bicycle_estimation_problem()
    l, p, _ = ss.dlqe(ad, g, c, qn, rn)
    s = c @ p @ c.T + rn
    m = p @ c.T @ np.linalg.inv(s)
    assert rel_err(l, ad @ m) < 1e-10  # no cross covariance: L = A M
    p_updated = p - m @ s @ m.T
    # The accelerometer's feed-through D u is zero for the motor model (the voltage
    # reaches the roll only through the torque state), so the sensors can be read, the
    # estimate updated and the input computed from it without an algebraic loop.
    assert np.allclose(d, 0.0)
    runs = 4000
    prior_error, posterior_error, innovations = run_lqg(ad, bd, g, c, qn, rn, k, p, m, runs)
    for errors, sigma, what in [(prior_error, p, "a priori"),
                                (posterior_error, p_updated, "a posteriori")]:
        sample = errors @ errors.T / runs
        # The standard error of a sample covariance entry of independent Gaussian
        # vectors: sqrt((sigma_ij^2 + sigma_ii sigma_jj) / runs).
        se = np.sqrt((sigma**2 + np.outer(np.diag(sigma), np.diag(sigma))) / runs)
        z = np.abs(sample - sigma) / se
        assert np.max(z) < 5.0, (what, np.unravel_index(np.argmax(z), z.shape), np.max(z))
    # White innovations: a lagged correlation of N white samples has standard
    # deviation 1/sqrt(N) (products at different steps are uncorrelated).
    bound = 5.0 / np.sqrt(innovations.shape[0] * runs)
    assert largest_lagged_correlation(innovations) < bound
    # ...and the check has the power to see a gain 20 % off.
    _, _, detuned = run_lqg(ad, bd, g, c, qn, rn, k, p, 0.8 * m, runs)
    assert largest_lagged_correlation(detuned) > 4 * bound

    # The separation principle: in the coordinates of the bicycle's 5 states and the
    # 6 estimation errors (the bias is a random walk of the sensor, neither fed back
    # nor stabilized) the loop is block-triangular, with the poles of A - B K and of
    # the estimator (in the update form A - A M C, which is A - L C): stable.
    ad5, bd5 = ad[:5, :5], bd[:5]
    loop = np.block([[ad5 - bd5 @ k, bd5 @ k @ (np.eye(6) - m @ c)[:5]],
                     [np.zeros((6, 5)), ad - l @ c]])
    assert np.max(np.abs(np.linalg.eigvals(loop))) < 1.0


# -----------------------------------------------------------------------------------------
# Errors.

def test_shape_errors_name_the_argument():
    a, g, c, qn, rn, nn = estimation_problem(1, 3, 2, discrete=True)
    for fn in (ss.dlqe, ss.lqe):
        with pytest.raises(ValueError, match=r"A must be square and non-empty, got shape \(3, 2\)"):
            fn(a[:, :2], g, c, qn, rn)
        with pytest.raises(ValueError, match=r"G must have shape \(3, k\).*got shape \(2, 1\)"):
            fn(a, g[:2], c, qn, rn)
        with pytest.raises(ValueError, match=r"C must have shape \(p, 3\).*got shape \(2, 2\)"):
            fn(a, g, c[:, :2], qn, rn)
        with pytest.raises(ValueError, match=r"QN must have shape \(1, 1\), got shape \(2, 2\)"):
            fn(a, g, c, np.eye(2), rn)
        with pytest.raises(ValueError, match=r"RN must have shape \(2, 2\), got shape \(1, 1\)"):
            fn(a, g, c, qn, 1.0)
        with pytest.raises(ValueError, match=r"NN must have shape \(1, 2\), got shape \(2, 1\)"):
            fn(a, g, c, qn, rn, nn.T)
        with pytest.raises(ValueError, match="G must be a 2-D array"):
            fn(a, np.ones(3), c, qn, rn)
        bad = a.copy()
        bad[0, 1] = np.nan
        with pytest.raises(ValueError, match="A must be finite"):
            fn(bad, g, c, qn, rn)
        with pytest.raises(TypeError, match="needs QN and RN"):
            fn(a, g, c)


def test_covariance_errors_name_the_argument():
    a, g, c, qn, rn, nn = estimation_problem(2, 3, 2, discrete=True)
    for fn in (ss.dlqe, ss.lqe):
        with pytest.raises(ValueError, match="RN.*positive definite"):
            fn(a, g, c, qn, np.diag([1.0, 0.0]))
        with pytest.raises(ValueError, match="RN.*symmetric"):
            fn(a, g, c, qn, rn + np.array([[0.0, 0.1], [0.0, 0.0]]))
        with pytest.raises(ValueError, match="QN.*positive semidefinite"):
            fn(a, g, c, -qn, rn)
        # A cross covariance beyond sqrt(QN RN): the joint covariance is indefinite.
        with pytest.raises(ValueError, match="NN.*joint noise covariance") as caught:
            fn(a, g, c, qn, rn, 10.0 * np.sqrt(qn[0, 0] * rn[0, 0]) * np.ones((1, 2)))
        # Bad arguments, not a failed solver.
        assert issubclass(caught.type, ss.ArgumentError)
        assert not issubclass(caught.type, ss.SolverError)


def test_an_unobservable_unstable_mode_is_a_solver_error():
    # The bicycle seen only through the bias state: the falling roll is invisible.
    ad, _, g, c, _, qn, rn, _ = bicycle_estimation_problem()
    only_bias = np.zeros((1, 6))
    only_bias[0, 5] = 1.0
    with pytest.raises(ss.SolverError, match="not detectable"):
        ss.dlqe(ad, g, only_bias, qn, rn[:1, :1])
    # An unobserved mode that is stable is fine.
    a = np.diag([0.5, 1.2])
    l, p, e = ss.dlqe(a, np.eye(2), [[0.0, 1.0]], np.eye(2), 1.0)
    assert abs(l[0, 0]) < 1e-12 and np.all(np.abs(e) < 1)
    assert abs(p[0, 0] - 1.0 / (1.0 - 0.25)) < 1e-10
    with pytest.raises(ss.SolverError, match="not detectable"):
        ss.lqe(np.diag([-1.0, 0.5]), np.eye(2), [[1.0, 0.0]], np.eye(2), 1.0)


def test_a_boundary_mode_without_process_noise_is_a_solver_error():
    # x1 is constant (eigenvalue 1, no noise drives it): the steady-state gain on it is
    # zero and the filter never forgets its initial error. python-control returns that
    # marginal filter (|E| = 1); here it is an error.
    a = np.diag([1.0, 0.5])
    g = np.array([[0.0], [1.0]])
    c = np.array([[1.0, 1.0]])
    _, _, e_ref = control.dlqe(a, g, c, 1.0, 1.0)
    assert np.max(np.abs(e_ref)) > 1.0 - 1e-9
    with pytest.raises(ss.SolverError, match="excited by the process noise"):
        ss.dlqe(a, g, c, 1.0, 1.0)
    with pytest.raises(ss.SolverError, match="excited by the process noise"):
        ss.lqe(np.diag([0.0, -0.5]), g, c, 1.0, 1.0)
