"""dlqr, lqr, dare, care, place, c2d against python-control and scipy."""

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import standstill as ss
from conftest import (
    REL, SYSTEM_CASES, assert_agrees, care_residual, dare_residual, random_system, rel_err)


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES)
def test_dlqr_matches_python_control(seed, n, m):
    a, b, q, r = random_system(seed, n, m, discrete=True)
    k, s, e = ss.dlqr(a, b, q, r)
    k_ref, s_ref, e_ref = control.dlqr(a, b, q, r)
    assert k.shape == (m, n) and s.shape == (n, n) and e.shape == (n,)
    assert e.dtype == np.complex128
    assert rel_err(k, k_ref) < REL
    assert rel_err(s, s_ref) < REL
    np.testing.assert_allclose(np.sort_complex(e), np.sort_complex(e_ref), rtol=1e-8, atol=1e-10)
    assert np.all(np.abs(e) < 1.0)


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES)
def test_dare_matches_scipy(seed, n, m):
    a, b, q, r = random_system(seed, n, m, discrete=True)
    assert rel_err(ss.dare(a, b, q, r), scipy.linalg.solve_discrete_are(a, b, q, r)) < REL


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES)
def test_dlqr_with_cross_weight(seed, n, m):
    a, b, q, r = random_system(seed, n, m, discrete=True)
    rng = np.random.default_rng(100 + seed)
    # A cross weight small enough that Q - N R^-1 N' stays positive definite.
    nw = 0.05 * rng.standard_normal((n, m))
    k, s, _ = ss.dlqr(a, b, q, r, nw)
    k_ref, s_ref, _ = control.dlqr(a, b, q, r, nw)
    assert rel_err(k, k_ref) < REL
    assert rel_err(s, s_ref) < REL
    assert rel_err(ss.dare(a, b, q, r, nw), scipy.linalg.solve_discrete_are(a, b, q, r, s=nw)) < REL


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES)
def test_lqr_and_care_match(seed, n, m):
    a, b, q, r = random_system(seed, n, m, discrete=False)
    k, s, e = ss.lqr(a, b, q, r)
    k_ref, s_ref, e_ref = control.lqr(a, b, q, r)
    assert rel_err(k, k_ref) < REL
    assert rel_err(s, s_ref) < REL
    assert np.all(e.real < 0)
    np.testing.assert_allclose(np.sort_complex(e), np.sort_complex(e_ref), rtol=1e-8, atol=1e-10)
    assert rel_err(ss.care(a, b, q, r), scipy.linalg.solve_continuous_are(a, b, q, r)) < REL


@pytest.mark.parametrize("seed,n,m", SYSTEM_CASES)
def test_c2d_matches_python_control(seed, n, m):
    a, b, _, _ = random_system(seed, n, m, discrete=False)
    dt = 0.05
    ad, bd = ss.c2d(a, b, dt)
    sysd = control.c2d(control.ss(a, b, np.eye(n), np.zeros((n, m))), dt, method="zoh")
    assert rel_err(ad, sysd.A) < REL
    assert rel_err(bd, sysd.B) < REL
    ad2, bd2, *_ = scipy.signal.cont2discrete((a, b, np.eye(n), np.zeros((n, m))), dt, "zoh")
    assert rel_err(ad, ad2) < REL and rel_err(bd, bd2) < REL


@pytest.mark.parametrize("seed,n", [(s, n) for s, n in enumerate(range(2, 9))])
def test_place_matches_python_control(seed, n):
    a, b, _, _ = random_system(seed, n, 1, discrete=False)
    # Well-separated poles, one complex pair where there is room for it.
    poles = list(-1.0 - 0.5 * np.arange(n))
    if n >= 3:
        poles[0], poles[1] = complex(-1.0, 1.0), complex(-1.0, -1.0)
    k = ss.place(a, b, poles)
    k_ref = control.place(a, b, poles)
    assert k.shape == (1, n)

    def pole_error(gain):
        # Mismatch of the characteristic polynomial: a well-conditioned check of
        # where the poles went, independent of either solver.
        return float(np.max(np.abs(np.poly(np.linalg.eigvals(a - b @ gain)) - np.poly(poles))))

    assert_agrees(k, k_ref, pole_error(k), pole_error(k_ref), f"place n={n}")
    # The eigenvalues of A - BK are ill-conditioned for clustered poles; its
    # characteristic polynomial is not.
    assert pole_error(k) / np.max(np.abs(np.poly(poles))) < 1e-8


def test_paper_models_dlqr_c2d(paper_models):
    q_diag = [5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7]
    for (name, motor), (a, b) in paper_models.items():
        n = a.shape[0]
        ad, bd = ss.c2d(a, b, 0.01)
        sysd = control.c2d(control.ss(a, b, np.eye(n), np.zeros((n, 1))), 0.01)
        assert rel_err(ad, sysd.A) < REL and rel_err(bd, sysd.B) < REL, name
        q = np.diag(q_diag[:n]) if motor else np.eye(n)
        r = 2.2404 if motor else 1.0
        k, s, _ = ss.dlqr(ad, bd, q, r)
        k_ref, s_ref, _ = control.dlqr(ad, bd, q, r)
        rq = np.atleast_2d(r)
        ours_res = dare_residual(ad, bd, q, rq, s)
        ref_res = dare_residual(ad, bd, q, rq, s_ref)
        # With the paper's weights (1 to 1e8) the DARE is ill-conditioned; where the
        # reference is off, ours must be the one with the smaller residual.
        assert_agrees(s, s_ref, ours_res, ref_res, f"dlqr S {name} motor={motor}")
        assert_agrees(k, k_ref, ours_res, ref_res, f"dlqr K {name} motor={motor}")
        assert ours_res < 1e-12
        k, s, _ = ss.lqr(a, b, np.eye(n), 1.0)
        k_ref, s_ref, _ = control.lqr(a, b, np.eye(n), 1.0)
        assert_agrees(k, k_ref, care_residual(a, b, np.eye(n), rq * 0 + 1.0, s),
                      care_residual(a, b, np.eye(n), rq * 0 + 1.0, s_ref), f"lqr {name}")


def test_paper_models_place(paper_models):
    poles = [-19.7726, -15.4665, -21.7665, -11.1548]
    for (name, motor), (a, b) in paper_models.items():
        if motor:
            continue
        k = ss.place(a, b, poles)
        assert rel_err(k, control.place(a, b, poles)) < REL, name


def test_lists_and_integers_are_accepted():
    a = [[0, 1], [2, 0]]
    b = [[0], [1]]
    k, s, e = ss.lqr(a, b, [[1, 0], [0, 1]], 1)
    k_ref, s_ref, _ = control.lqr(np.array(a, float), np.array(b, float), np.eye(2), 1.0)
    assert k.dtype == np.float64
    assert rel_err(k, k_ref) < REL
    ad, bd = ss.c2d(np.array(a, dtype=np.int32), np.array(b, dtype=np.int64), 0.1)
    assert ad.dtype == np.float64 and bd.dtype == np.float64


def test_analysis_helpers():
    a = np.array([[1.0, 0.0], [0.0, -2.0]])
    assert ss.is_controllable(a, [[1.0], [1.0]])
    assert not ss.is_controllable(a, [[1.0], [0.0]])
    assert ss.is_stabilizable(a, [[1.0], [0.0]])
    assert not ss.is_stabilizable(a, [[0.0], [1.0]])
    np.testing.assert_allclose(np.sort(ss.eigvals(a).real), [-2.0, 1.0])
    m = np.array([[0.1, 0.3], [-0.2, 0.05]])
    assert rel_err(ss.expm(m), scipy.linalg.expm(m)) < 1e-12
