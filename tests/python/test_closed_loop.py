"""The closed-loop simulator, its metrics, max_recoverable, the optimizers and the
claims report."""

import numpy as np
import pytest

import standstill as ss


@pytest.fixture(scope="module")
def lateral():
    m = ss.model("small-bike-lateral")
    a, b = m.linearize()
    k = ss.place(a, b, m.preset["design"]["poles"])
    return m, k


def test_continuous_feedback_agrees_with_model_simulate(lateral):
    m, k = lateral
    x0 = [0.0, np.radians(5.0), 0.0, 0.0]
    run = ss.closed_loop(m, k, x0, duration=2.0)
    # The simulator holds u = -K x over each 1 ms RK4 step, as Model.simulate(K=...)
    # does: two implementations of the same discretization.
    ref = m.simulate(x0, 2.0, 1e-3, K=k)
    assert run.termination == "completed" and run.recovered and run.outcome == "recovered"
    np.testing.assert_allclose(run.t, ref.t, atol=1e-12)
    np.testing.assert_allclose(run.x, ref.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(run.u, ref.u, rtol=1e-9, atol=1e-12)


def test_metrics_match_the_trajectory(lateral):
    m, k = lateral
    run = ss.closed_loop(m, k, [0.0, np.radians(30.0), 0.0, 0.0], input_limit=6.0, duration=3.0)
    x, u, t = run.x, run.u, run.t
    met = run.metrics
    assert np.max(np.abs(u)) <= 6.0 + 1e-12
    assert met["peak_roll_rad"] == pytest.approx(np.max(np.abs(x[0])))
    assert met["peak_pendulum_rate_rad_s"] == pytest.approx(np.max(np.abs(x[3])))
    assert met["peak_torque_nm"] == pytest.approx(np.max(np.abs(u[0])))
    area = np.trapezoid(np.abs(x[0]), t) + np.trapezoid(np.abs(x[3]), t)
    assert met["cost_area"] == pytest.approx(area, rel=1e-12)
    energy = np.trapezoid(np.abs(u[0] * x[3]), t)
    assert met["energy_j"] == pytest.approx(energy, rel=1e-12)


def test_digital_controller_and_saturation_on_the_motor_model():
    m = ss.model("small-bike-lateral", motor=True)
    a, b = m.linearize()
    ad, bd = ss.c2d(a, b, 0.01)
    k, _, _ = ss.dlqr(ad, bd, np.diag([100.0, 1.0, 1.0, 0.1, 0.1]), 1e-3)
    run = ss.closed_loop(m, k, [0, np.radians(5.0), 0, 0, 0], dt=0.01, input_limit=30.0)
    assert run.t[1] - run.t[0] == pytest.approx(0.01)
    assert np.max(np.abs(run.u)) <= 30.0
    # Zero-order hold: the command is a function of the state at each tick.
    np.testing.assert_allclose(run.u[0], np.clip(-(k @ run.x)[0], -30, 30), rtol=1e-9, atol=1e-9)
    assert run.metrics["peak_voltage_v"] is not None
    # Sensor noise is seeded: the same seed gives the same run.
    noisy = [ss.closed_loop(m, k, [0, 0.05, 0, 0, 0], dt=0.01, input_limit=30.0,
                            noise_std=[1e-3] * 5, noise_seed=s) for s in (1, 1, 2)]
    np.testing.assert_array_equal(noisy[0].x, noisy[1].x)
    assert not np.array_equal(noisy[0].x, noisy[2].x)


def test_max_recoverable_brackets_the_boundary(lateral):
    m, k = lateral
    limit = ss.max_recoverable(m, k, input_limit=6.0, duration=3.0,
                               search={"tolerance": np.radians(0.5)})
    assert limit["status"] == "converged" and limit["failed"] > limit["recovered"] > 0
    # Independent check at both ends of the bracket.
    assert ss.closed_loop(m, k, [0, limit["recovered"], 0, 0], input_limit=6.0, duration=3.0).recovered
    assert not ss.closed_loop(m, k, [0, limit["failed"], 0, 0], input_limit=6.0, duration=3.0).recovered


def test_ga_and_pattern_search_on_a_python_callable():
    calls = []

    def sphere(x):
        return float(np.sum((x - np.array([1.0, -2.0])) ** 2))

    res = ss.ga(sphere, bounds=([-5, -5], [5, 5]), settings={"population": 30, "generations": 40, "seed": 3},
                progress=lambda s: calls.append(s["generation"]))
    assert calls == list(range(len(res.history["best"])))
    assert np.all(np.diff(res.history["best"]) <= 0)
    np.testing.assert_allclose(res.x, [1.0, -2.0], atol=0.1)
    again = ss.ga(sphere, bounds=([-5, -5], [5, 5]), settings={"population": 30, "generations": 40, "seed": 3},
                  progress=False)
    np.testing.assert_array_equal(res.x, again.x)
    polished = ss.pattern_search(sphere, res.x, bounds=([-5, -5], [5, 5]), progress=False)
    np.testing.assert_allclose(polished.x, [1.0, -2.0], atol=1e-6)
    g, p = ss.hybrid(sphere, bounds=([-5, -5], [5, 5]), ga_settings={"population": 20, "generations": 10},
                     progress=False)
    assert p.fun <= g.fun and p.fun < 1e-10
    stopped = ss.ga(sphere, bounds=([-5, -5], [5, 5]), progress=lambda s: s["generation"] >= 2)
    assert stopped.stop == "cancelled" and len(stopped.history["best"]) == 3


def test_design_problem_runs_in_rust_and_matches_its_python_form():
    problem = ss.pole_design_problem("small-bike-lateral", duration=2.0)
    x = problem.paper_design
    assert len(x) == len(problem.variables) == 7
    scored = problem.evaluate(x)
    assert scored["fitness"] == problem(x)
    assert scored["K"].shape == (1, 4) and scored["result"] is not None
    settings = {"population": 6, "generations": 2, "elite_count": 1, "seed": 5}
    rust = ss.ga(problem, settings=settings, progress=False)
    python = ss.ga(lambda v: problem(v), bounds=problem.bounds, settings=settings, progress=False)
    np.testing.assert_array_equal(rust.x, python.x)
    assert rust.fun == python.fun
    dlqr = ss.dlqr_design_problem(duration=2.0)
    assert len(dlqr.paper_design) == 6 and np.isfinite(dlqr(dlqr.paper_design))
    assert set(ss.ga_settings()) >= {"population", "generations", "seed"}
    assert "initial_mesh" in ss.pattern_settings()


def test_paper_claims_quick():
    records = ss.paper_claims(quick=True)
    assert {r["claim"] for r in records} == {1, 2, 3, 4}
    for r in records:
        assert set(r) == {"claim", "plant", "quantity", "paper", "ours", "holds", "note"}
        assert r["holds"] in (True, False, None)


def test_converges_is_the_certified_region_of_the_saturated_loop():
    """criterion="converges" against scipy: the region is the invariant ellipsoid of the
    sampled linear loop (Stein equation with weight I, level from the input limit), and
    the returned magnitude ends inside it while the one above does not."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    scipy_signal = pytest.importorskip("scipy.signal")
    m = ss.model("small-bike-lateral", motor=True)
    p = m.preset["dlqr"]
    dt, limit = p["dt_s"], m.preset["motor"]["voltage_limit_v"]
    a, b = m.linearize()
    ad, bd, *_ = scipy_signal.cont2discrete((a, b, np.eye(5), np.zeros((5, 1))), dt)
    k, _, _ = ss.dlqr(ad, bd, np.diag(p["q_diag"]), p["r"])
    closed = ad - bd @ k
    pmat = scipy_linalg.solve_discrete_lyapunov(closed.T, np.eye(5))
    level = limit**2 / (k @ np.linalg.solve(pmat, k.T)).item()
    search = {"tolerance": np.radians(0.2)}
    common = dict(dt=dt, input_limit=limit)
    settled = ss.max_recoverable(m, k, search=search, **common)
    conv = ss.max_recoverable(m, k, search=search, criterion="converges", **common)
    assert settled["criterion"] == "settled" and conv["criterion"] == "converges"
    assert conv["status"] == "converged" and conv["recovered"] > 2 * settled["recovered"]
    # The horizon covers the slowest pole's thousandfold decay.
    rho = max(abs(np.linalg.eigvals(closed)))
    assert conv["horizon"] == pytest.approx(max(5.0, np.log(1000) * dt / -np.log(rho)), rel=1e-9)
    inside = ss.closed_loop(m, k, [0, conv["recovered"], 0, 0, 0], duration=conv["horizon"], **common)
    assert inside.termination == "completed"
    x = inside.x[:, -1]
    assert x @ pmat @ x <= level
    beyond = ss.closed_loop(m, k, [0, conv["failed"], 0, 0, 0], duration=conv["horizon"], **common)
    x = beyond.x[:, -1]
    assert beyond.termination != "completed" or x @ pmat @ x > level
    with pytest.raises(ValueError, match="criterion"):
        ss.max_recoverable(m, k, criterion="falls", **common)
    with pytest.raises(ValueError, match="input_limit"):
        ss.max_recoverable(m, k, dt=dt, criterion="converges")
