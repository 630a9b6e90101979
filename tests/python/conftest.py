"""Shared helpers of the Python tests: random systems with fixed seeds, tolerances, the
daemon's binary."""

import os
import pathlib

import numpy as np
import pytest

import standstill as ss

REPO = pathlib.Path(__file__).resolve().parents[2]

#: Relative agreement required against python-control / scipy.
REL = 1e-9


def rel_err(ours, ref):
    """Largest entry-wise difference relative to the reference's largest entry."""
    ours = np.asarray(ours)
    ref = np.asarray(ref)
    assert ours.shape == ref.shape, (ours.shape, ref.shape)
    scale = max(np.max(np.abs(ref)), 1e-300)
    return float(np.max(np.abs(ours - ref)) / scale)


def random_system(seed, n, m, discrete):
    """A random (A, B, Q, R) with a generic (hence controllable) pair and definite
    weights; A has spectral radius about 1.2 (discrete) or eigenvalues in a unit-sized
    band around the imaginary axis (continuous), so that the problem is well posed
    and some modes are unstable."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n))
    radius = np.max(np.abs(np.linalg.eigvals(a)))
    a = a / radius * (1.2 if discrete else 1.0)
    b = rng.standard_normal((n, m))
    g = rng.standard_normal((n, n))
    q = g @ g.T / n + 0.1 * np.eye(n)
    h = rng.standard_normal((m, m))
    r = h @ h.T / m + 0.5 * np.eye(m)
    return a, b, q, r


def dare_residual(a, b, q, r, s):
    """Relative residual of the discrete Riccati equation at S."""
    g = b.T @ s @ b + r
    x = a.T @ s @ b
    res = a.T @ s @ a - s - x @ np.linalg.solve(g, x.T) + q
    return float(np.linalg.norm(res) / np.linalg.norm(s))


def care_residual(a, b, q, r, s):
    """Relative residual of the continuous Riccati equation at S."""
    res = a.T @ s + s @ a - s @ b @ np.linalg.solve(r, b.T @ s) + q
    return float(np.linalg.norm(res) / np.linalg.norm(s))


def assert_agrees(ours, ref, our_error, ref_error, what):
    """``ours`` agrees with ``ref`` to REL, or, where the problem is so ill-conditioned
    that the reference itself is off, ours is the more accurate of the two by the
    independent check (``*_error``: a residual or a pole mismatch) and still agrees to
    1e-6."""
    e = rel_err(ours, ref)
    if e < REL:
        return
    assert our_error <= ref_error and e < 1e-6, (
        f"{what}: relative difference {e:.3e} from the reference; our check "
        f"{our_error:.3e}, the reference's {ref_error:.3e}")


SYSTEM_CASES = [(seed, n, m) for seed, (n, m) in enumerate(
    [(2, 1), (3, 1), (3, 2), (4, 1), (4, 2), (5, 1), (5, 3), (6, 2), (7, 1), (8, 2), (8, 3)]
)]


@pytest.fixture(scope="session")
def paper_models():
    """Linearized (A, B) of every preset, with and without the motor."""
    out = {}
    for name in ss.presets():
        for motor in (False, True):
            out[(name, motor)] = ss.model(name, motor=motor).linearize()
    return out


@pytest.fixture(scope="session")
def standstilld():
    """The ``standstilld`` binary: ``$STANDSTILLD``, or the workspace's release build."""
    candidates = [os.environ.get("STANDSTILLD"), REPO / "target" / "release" / "standstilld"]
    target_dir = os.environ.get("CARGO_TARGET_DIR")
    if target_dir:
        candidates.append(pathlib.Path(target_dir) / "release" / "standstilld")
    for c in candidates:
        if c and pathlib.Path(c).is_file():
            return str(c)
    pytest.skip("standstilld is not built (cargo build --release -p standstill-daemon, "
                "or set STANDSTILLD to the binary)")
