"""``stability_margins`` and ``disk_margins`` against python-control on the same
systems: continuous and discrete, with and without crossings, with several crossings,
and the bicycle's own loop at the plant input (with ideal sensors and with the raw-mode
Kalman filter); and against the closed loop itself (an oracle python-control does not
share): with the loop gain just inside a gain margin the closed loop is stable, just
outside it is not.

Tolerances: python-control finds the crossings as roots of transfer-function
polynomials (``method="poly"``: its default ``"best"`` switches a discrete loop with a
small numerator to a sampled response, with a warning), standstill by bisection on the
state-space frequency response; both are exact up to rounding, so the margins and their frequencies agree to ``MARGIN_REL``
(1e-6, relative) where the polynomials are well conditioned. python-control minimizes
``|1 + L|`` of a discrete loop numerically (scipy's L-BFGS-B from the best of 100 grid
points): there the value agrees to ``SM_REL`` (1e-6) and its frequency only to
``W_SM_REL`` (1e-3), the minimum being flat. The disk margins are one formula on the
same frequency response: ``DISK_REL`` (1e-9). On the bicycle's loop, whose polynomials
are useless, python-control on a dense sampled response is the oracle: ``FRD_REL``
(1e-5, its interpolation's).
"""

import warnings

import control
import numpy as np
import pytest

import standstill as ss

MARGIN_REL = 1e-6
SM_REL = 1e-6
W_SM_REL = 1e-3
DISK_REL = 1e-9
FRD_REL = 1e-5

s = control.tf("s")


def _continuous_cases():
    return {
        # One crossing of each kind.
        "cubic lag": 2.0 / (s + 1) ** 3,
        # An integrator: L(0) infinite, no crossing at 0.
        "integrator": 10.0 * (s + 2) / (s * (s + 1) * (s + 5)),
        # A lightly damped resonance: several unit-gain crossings (relative degree 1:
        # the phase does not tend to -180 degrees, which python-control's polynomial
        # roots report as a crossing near infinite frequency).
        "resonance": 3.0 * (s + 0.5) * (s + 2) / ((s**2 + 0.1 * s + 4) * (s + 1)),
        # Phase never reaches -180 degrees: gm infinite.
        "first order": 2.0 / (s + 1),
        # Conditionally stable: two -180 degree crossings, |L| = 1e4 at low frequency.
        "conditional": (s + 1) ** 2 / ((s + 0.01) ** 3 * (s + 100)),
    }


def _discrete_cases():
    cases = {name: control.c2d(sys, 0.1) for name, sys in _continuous_cases().items()}
    z = control.tf([1, 0], [1], 0.05)
    cases["two-sample delay"] = 0.5 / z**2
    cases["first order z"] = 1.0 / (z - 0.5)
    return cases


def _sorted(values, key):
    order = np.argsort(key)
    return np.asarray(values)[order]


def _assert_same_crossings(ours, ref, rel, what):
    ours = np.sort(np.asarray(ours, dtype=float))
    ref = np.sort(np.asarray(ref, dtype=float))
    assert ours.shape == ref.shape, (what, ours, ref)
    finite = np.isfinite(ref)
    assert np.array_equal(finite, np.isfinite(ours)), (what, ours, ref)
    np.testing.assert_allclose(ours[finite], ref[finite], rtol=rel, atol=1e-12, err_msg=what)


def _response(sys, w):
    w = np.asarray(w, dtype=float)
    return sys(np.exp(1j * w * sys.dt)) if sys.isdtime(strict=True) else sys(1j * w)


def _more_accurate_where_different(sys, ours, ref, residual, what):
    """Each crossing agrees to MARGIN_REL, or ours has the smaller residual there (the
    polynomials' roots of a discrete loop with poles near z = 1 lose digits)."""
    ours = np.sort(np.asarray(ours, dtype=float))
    ref = np.sort(np.asarray(ref, dtype=float))
    assert ours.shape == ref.shape, (what, ours, ref)
    for a, b in zip(ours, ref):
        if abs(a - b) > MARGIN_REL * max(abs(b), 1e-12):
            mine, theirs = residual(_response(sys, a)), residual(_response(sys, b))
            assert mine < theirs, (what, a, b, mine, theirs)
    return ours, ref


def _compare_returnall(sys):
    gm, pm, sm, wpc, wgc, wms = ss.stability_margins(sys, returnall=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ref = control.stability_margins(sys, returnall=True, method="poly")
    gm_r, pm_r, sm_r, wpc_r, wgc_r, wms_r = (np.atleast_1d(np.asarray(v)) for v in ref)
    real = lambda v: np.abs(v.imag) / np.abs(v)  # noqa: E731
    unit = lambda v: np.abs(np.abs(v) - 1.0)  # noqa: E731
    _more_accurate_where_different(sys, wpc, wpc_r, real, "wpc")
    _more_accurate_where_different(sys, wgc, wgc_r, unit, "wgc")
    # The margins where the frequencies agree; where python-control's are off, its
    # margins are off by as much (a frequency off by 1e-5 moves them by about that).
    gm_rel = MARGIN_REL if np.allclose(np.sort(wpc), np.sort(wpc_r), rtol=MARGIN_REL) else 1e-4
    pm_rel = MARGIN_REL if np.allclose(np.sort(wgc), np.sort(wgc_r), rtol=MARGIN_REL) else 1e-4
    _assert_same_crossings(_sorted(gm, wpc), _sorted(gm_r, wpc_r), gm_rel, "gm")
    _assert_same_crossings(_sorted(pm, wgc), _sorted(pm_r, wgc_r), pm_rel, "pm")
    if sys.isctime():
        _assert_same_crossings(wms, wms_r, MARGIN_REL, "wms")
        _assert_same_crossings(_sorted(sm, wms), _sorted(sm_r, wms_r), MARGIN_REL, "sm")
    else:
        # python-control's one minimum of a discrete loop is the least of ours.
        assert len(sm_r) == 1 and len(sm) >= 1
        np.testing.assert_allclose(np.min(sm), sm_r[0], rtol=SM_REL)


def _compare_summary(sys):
    """python-control's pick of one crossing of each kind is ours."""
    ours = ss.stability_margins(sys)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ref = control.stability_margins(sys, method="poly")
    names = ["gm", "pm", "sm", "wpc", "wgc", "wms"]
    for name, a, b in zip(names, ours, ref):
        b = float(b)
        if np.isnan(b) or np.isinf(b):
            assert (np.isnan(a) and np.isnan(b)) or a == b, (name, ours, ref)
            continue
        if name == "wms" and not sys.isctime():
            # python-control minimizes over the whole circle: its frequency may be the
            # mirror image above the Nyquist frequency.
            b = min(b, 2 * np.pi / sys.dt - b)
            np.testing.assert_allclose(a, b, rtol=W_SM_REL, err_msg=name)
        elif name in ("gm", "wpc", "pm", "wgc"):
            # Checked crossing by crossing (with residuals) by _compare_returnall.
            np.testing.assert_allclose(a, b, rtol=1e-4, err_msg=name)
        else:
            np.testing.assert_allclose(a, b, rtol=SM_REL, err_msg=name)


@pytest.mark.parametrize("name", sorted(_continuous_cases()))
def test_continuous_loops_match_python_control(name):
    sys = _continuous_cases()[name]
    _compare_returnall(sys)
    _compare_summary(sys)
    # The same loop as a StateSpace and as arrays.
    state_space = control.ss(sys)
    _compare_summary(state_space)
    arrays = (state_space.A, state_space.B, state_space.C, state_space.D)
    assert ss.stability_margins(arrays) == pytest.approx(
        ss.stability_margins(state_space), rel=1e-12, nan_ok=True
    )


@pytest.mark.parametrize("name", sorted(_discrete_cases()))
def test_discrete_loops_match_python_control(name):
    sys = _discrete_cases()[name]
    _compare_returnall(sys)
    _compare_summary(sys)
    state_space = control.ss(sys)
    arrays = (state_space.A, state_space.B, state_space.C, state_space.D, state_space.dt)
    assert ss.stability_margins(arrays) == pytest.approx(
        ss.stability_margins(state_space), rel=1e-12, nan_ok=True
    )


def test_epsw_drops_the_low_crossings_as_python_control_does():
    sys = _continuous_cases()["conditional"]
    _, _, _, wpc, _, _ = control.stability_margins(sys, returnall=True)
    cut = float(np.mean(np.sort(wpc)[:2]))
    ours = ss.stability_margins(sys, returnall=True, epsw=cut)
    ref = control.stability_margins(sys, returnall=True, epsw=cut, method="poly")
    assert len(wpc) == 2 and len(ours[3]) == 1, (wpc, ours)
    _assert_same_crossings(ours[3], ref[3], MARGIN_REL, "wpc above epsw")
    _assert_same_crossings(ours[4], ref[4], MARGIN_REL, "wgc above epsw")


def _closed_loop_radius(a, b, c, gain, discrete):
    poles = np.linalg.eigvals(a - gain * b @ c)
    return np.max(np.abs(poles)) if discrete else np.max(poles.real)


@pytest.mark.parametrize("sensors", ["ideal", "raw"])
def test_the_bicycles_loop_matches_python_control_and_its_closed_loop(sensors):
    a, b, c, d, dt = ss.loop_at_plant_input(sensors=sensors)
    n = 5 if sensors == "ideal" else 12
    assert a.shape == (n, n) and b.shape == (n, 1) and c.shape == (1, n) and dt == 0.01
    sys = control.ss(a, b, c, d, dt)
    gm, pm, sm, wpc, wgc, wms = ss.stability_margins(sys, returnall=True)
    # The polynomials of this loop (poles near z = 1) lose their digits: python-control's
    # "poly" method is off and its "best" one falls back to a sampled response of its
    # own choosing. The oracle is python-control on a dense sampled response
    # (20000 frequencies from 1e-3 rad/s to the Nyquist frequency, refined by brentq on
    # its interpolation): its crossings, which start above 0, agree to FRD_REL.
    omega = np.geomspace(1e-3, np.pi / dt, 20_000)[:-1]
    ref = control.stability_margins(control.frd(sys, omega), returnall=True)
    gm_r, pm_r, sm_r, wpc_r, wgc_r, wms_r = (np.atleast_1d(np.asarray(v)) for v in ref)
    above = wpc > omega[0]
    _assert_same_crossings(wpc[above], wpc_r, FRD_REL, "wpc")
    _assert_same_crossings(_sorted(gm[above], wpc[above]), _sorted(gm_r, wpc_r), FRD_REL, "gm")
    _assert_same_crossings(wgc, wgc_r, FRD_REL, "wgc")
    _assert_same_crossings(_sorted(pm, wgc), _sorted(pm_r, wgc_r), FRD_REL, "pm")
    for value in sm_r:  # the sampled response's interior minima are among ours
        assert np.min(np.abs(sm - value)) <= FRD_REL * value, (sm, sm_r)
    # The closed loop with the gain scaled (an oracle python-control does not share):
    # stable at 1; a pole on the unit circle at each crossing of -180 degrees, the one
    # at frequency 0 too; the lower margin the edge of stability.
    assert _closed_loop_radius(a, b, c, 1.0, True) < 1.0
    for g in gm[np.isfinite(gm)]:
        moduli = np.abs(np.linalg.eigvals(a - g * b @ c))
        assert np.min(np.abs(moduli - 1.0)) < 1e-7, g
    lower = np.max(gm[gm < 1])
    assert _closed_loop_radius(a, b, c, lower * 1.001, True) < 1.0
    assert _closed_loop_radius(a, b, c, lower * 0.999, True) > 1.0
    # The disk margins on the same frequencies as python-control.
    omega = np.linspace(0.0, np.pi / dt, 2001)
    np.testing.assert_allclose(
        ss.disk_margins(sys, omega, returnall=True),
        control.disk_margins(sys, omega, returnall=True),
        rtol=DISK_REL,
    )


@pytest.mark.parametrize("skew", [0.0, 1.0, -1.0, 0.4])
@pytest.mark.parametrize(
    "sys",
    [
        _continuous_cases()["cubic lag"],
        _continuous_cases()["resonance"],
        _discrete_cases()["cubic lag"],
        _discrete_cases()["two-sample delay"],
    ],
    ids=["cubic lag", "resonance", "cubic lag z", "delay z"],
)
def test_disk_margins_match_python_control(sys, skew):
    nyquist = np.pi / sys.dt if sys.isdtime(strict=True) else 100.0
    omega = np.concatenate(([0.0], np.geomspace(1e-3, nyquist, 500)))
    ours = ss.disk_margins(sys, omega, skew=skew, returnall=True)
    ref = control.disk_margins(sys, omega, skew=skew, returnall=True)
    for a, b in zip(ours, ref):
        finite = np.isfinite(b)
        assert np.array_equal(finite, np.isfinite(a))
        np.testing.assert_allclose(a[finite], b[finite], rtol=DISK_REL)
    worst = ss.disk_margins(sys, omega, skew=skew)
    worst_ref = control.disk_margins(sys, omega, skew=skew)
    np.testing.assert_allclose(worst, [float(v) for v in worst_ref], rtol=DISK_REL)


def test_bad_arguments_name_themselves():
    a = np.array([[-1.0]])
    with pytest.raises(ValueError, match="B"):
        ss.stability_margins((a, np.ones((2, 1)), np.ones((1, 1)), 0.0))
    with pytest.raises(ValueError, match="C"):
        ss.stability_margins((a, np.ones((1, 1)), np.ones((1, 3)), 0.0))
    with pytest.raises(ValueError, match="SISO"):
        ss.stability_margins(control.ss(np.eye(2) * -1, np.eye(2), np.eye(2), np.zeros((2, 2))))
    with pytest.raises(ValueError, match="dt"):
        ss.stability_margins((a, np.ones((1, 1)), np.ones((1, 1)), 0.0, -0.1))
    with pytest.raises(ValueError, match="omega"):
        ss.disk_margins((a, np.ones((1, 1)), np.ones((1, 1)), 0.0), [1.0, -1.0])
    with pytest.raises(ValueError, match="omega"):
        ss.disk_margins((a, np.ones((1, 1)), np.ones((1, 1)), 0.0), np.ones((2, 2)))
    with pytest.raises(ValueError, match="sys"):
        ss.stability_margins((a, np.ones((1, 1))))
    with pytest.raises(TypeError, match="sys"):
        ss.stability_margins("not a system")
    with pytest.raises(ValueError, match="sensors"):
        ss.loop_at_plant_input(sensors="perfect")
