"""The batches over the cores: simulate_batch, recovery_map, max_recoverable_batch are the
one-by-one calls bit for bit, on any number of threads; bad shapes name the argument."""

import numpy as np
import pytest

import standstill as ss


@pytest.fixture(scope="module")
def motor():
    """The paper's DLQR on the 5-state motor model at 0.01 s, 30 V."""
    m = ss.model("small-bike-lateral", motor=True)
    study = m.preset["dlqr"]
    ad, bd = ss.c2d(*m.linearize(), study["dt_s"])
    k, _, _ = ss.dlqr(ad, bd, np.diag(study["q_diag"]), study["r"])
    return m, k, study["dt_s"]


@pytest.fixture(scope="module")
def lateral():
    m = ss.model("small-bike-lateral")
    k = ss.place(*m.linearize(), m.preset["design"]["poles"])
    return m, k


def _states(n, nx, seed=0):
    rng = np.random.default_rng(seed)
    x0s = np.zeros((n, nx))
    x0s[:, 0] = np.radians(rng.uniform(-3, 3, n))
    x0s[:, 1] = np.radians(rng.uniform(-20, 20, n))
    return x0s


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_simulate_batch_is_a_loop_of_simulate_bit_for_bit(lateral, method):
    m, k = lateral
    x0s = _states(6, m.nx)
    batch = ss.simulate_batch(m, x0s, 1.0, 0.01, K=k, method=method)
    assert batch.x.shape == (6, m.nx, 101) and batch.u.shape == (6, m.nu, 101)
    assert len(batch) == 6
    for i, x0 in enumerate(x0s):
        one = m.simulate(x0, 1.0, 0.01, K=k, method=method)
        np.testing.assert_array_equal(batch.t, one.t)
        np.testing.assert_array_equal(batch.x[i], one.x)
        np.testing.assert_array_equal(batch.u[i], one.u)
        np.testing.assert_array_equal(batch[i].x, one.x)
    if method == "dopri5":
        assert batch.stats["accepted"].shape == (6,)
        assert batch[-1].stats == m.simulate(x0s[-1], 1.0, 0.01, K=k, method=method).stats
    else:
        assert batch.stats is None


def test_simulate_batch_with_one_gain_per_run_and_a_feedforward(lateral):
    m, k = lateral
    x0s = _states(4, m.nx, seed=1)
    ks = np.stack([s * k for s in (0.5, 1.0, 1.5, 2.0)])
    u = np.linspace(-0.1, 0.1, 51)[None, :]
    batch = ss.simulate_batch(m, x0s, 0.5, 0.01, u=u, K=ks)
    for i in range(4):
        one = m.simulate(x0s[i], 0.5, 0.01, u=u, K=ks[i])
        np.testing.assert_array_equal(batch.x[i], one.x)
        np.testing.assert_array_equal(batch.u[i], one.u)
    # Open loop, no gain: a linear model too.
    lin = ss.linear_model([[0.0, 1.0], [-1.0, -0.1]], [[0.0], [1.0]])
    x0s = [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]]
    batch = ss.simulate_batch(lin, x0s, 2.0, 0.01)
    for i, x0 in enumerate(x0s):
        np.testing.assert_array_equal(batch.x[i], lin.simulate(x0, 2.0, 0.01).x)


def test_simulate_batch_is_the_same_on_one_and_two_threads(lateral):
    m, k = lateral
    x0s = _states(40, m.nx, seed=2)
    one = ss.simulate_batch(m, x0s, 2.0, 1e-3, K=k, threads=1)
    two = ss.simulate_batch(m, x0s, 2.0, 1e-3, K=k, threads=2)
    default = ss.simulate_batch(m, x0s, 2.0, 1e-3, K=k)
    np.testing.assert_array_equal(one.x, two.x)
    np.testing.assert_array_equal(one.u, two.u)
    np.testing.assert_array_equal(one.x, default.x)


def test_an_empty_batch_is_empty(lateral):
    m, k = lateral
    batch = ss.simulate_batch(m, np.zeros((0, m.nx)), 1.0, 0.1, K=k)
    assert batch.x.shape == (0, m.nx, 11) and len(batch) == 0


def test_a_diverging_run_names_its_index():
    lin = ss.linear_model([[1e3]], [[1.0]])
    with pytest.raises(ss.SolverError, match="run 1"):
        ss.simulate_batch(lin, [[0.0], [1.0], [2.0]], 10.0, 0.01)


def _grid():
    return {
        "roll": np.radians(np.linspace(-0.3, 0.3, 5)),
        "roll_rate": np.radians(np.linspace(-3.0, 3.0, 7)),
    }


def test_recovery_map_cells_are_closed_loop_runs(motor):
    m, k, dt = motor
    grid = _grid()
    rmap = ss.recovery_map(m, k, grid, dt=dt, input_limit=30.0, threads=2)
    assert rmap.axes == ("roll", "roll_rate")
    assert rmap.recovered.shape == (5, 7) and rmap.recovered.dtype == bool
    np.testing.assert_array_equal(rmap.values[0], grid["roll"])
    assert rmap.recovered.any() and not rmap.recovered.all()
    for i, roll in enumerate(grid["roll"]):
        for j, rate in enumerate(grid["roll_rate"]):
            one = ss.closed_loop(m, k, [roll, rate, 0, 0, 0], dt=dt, input_limit=30.0)
            assert rmap.recovered[i, j] == one.recovered
            assert rmap.outcome[i, j] == one.outcome
            t = one.outcome_time_s
            assert (np.isnan(rmap.outcome_time_s[i, j]) if t is None
                    else rmap.outcome_time_s[i, j] == t)
            for name, value in one.metrics.items():
                got = rmap.metrics[name][i, j]
                assert (np.isnan(got) if value is None else got == value), name


def test_recovery_map_is_the_same_on_one_and_two_threads(motor):
    m, k, dt = motor
    maps = [ss.recovery_map(m, k, _grid(), dt=dt, input_limit=30.0, threads=n)
            for n in (1, 2, None)]
    for other in maps[1:]:
        np.testing.assert_array_equal(maps[0].recovered, other.recovered)
        np.testing.assert_array_equal(maps[0].outcome, other.outcome)
        for name, values in maps[0].metrics.items():
            np.testing.assert_array_equal(values, other.metrics[name])


def test_recovery_map_agrees_with_max_recoverable(motor):
    m, k, dt = motor
    limit = ss.max_recoverable(m, k, direction="roll_rate", dt=dt, input_limit=30.0)
    assert limit["status"] == "converged"
    lo, hi = limit["recovered"], limit["failed"]
    # The search's last bracket and a grid across it: the boundary the search found
    # lies between the last recovered cell and the first failed one along the axis.
    rates = np.sort(np.concatenate([np.linspace(0.0, 2.0 * hi, 21), [lo, hi]]))
    rmap = ss.recovery_map(m, k, {"roll_rate": rates, "roll": [0.0]}, dt=dt,
                           input_limit=30.0)
    assert rmap.axes == ("roll_rate", "roll")
    recovered = rmap.recovered[:, 0]
    assert recovered[rates == lo].all() and not recovered[rates == hi].any()
    first_failed = int(np.argmin(recovered))
    assert first_failed > 0 and recovered[:first_failed].all()
    assert rates[first_failed - 1] <= lo < hi <= rates[first_failed]


def test_max_recoverable_batch_is_each_search(motor):
    m, k, dt = motor
    ks = np.stack([0.7 * k, k, 1.4 * k])
    search = {"tolerance": np.radians(0.2)}
    batches = [ss.max_recoverable_batch(m, ks, dt=dt, input_limit=30.0, search=search,
                                        threads=n) for n in (1, 2)]
    for i in range(3):
        one = ss.max_recoverable(m, ks[i], dt=dt, input_limit=30.0, search=search)
        for batch in batches:
            assert batch["recovered"][i] == one["recovered"]
            assert batch["failed"][i] == one["failed"]
            assert batch["status"][i] == one["status"]
            assert batch["simulations"][i] == one["simulations"]


def test_bad_shapes_name_the_argument(motor, lateral):
    m, k, dt = motor
    with pytest.raises(ValueError, match="x0s must have shape"):
        ss.simulate_batch(m, np.zeros(5), 1.0, 0.01)
    with pytest.raises(ValueError, match="x0s must have shape"):
        ss.simulate_batch(m, np.zeros((3, 4)), 1.0, 0.01)
    with pytest.raises(ValueError, match="x0s must be finite"):
        ss.simulate_batch(m, [[0, np.nan, 0, 0, 0]], 1.0, 0.01)
    with pytest.raises(ValueError, match=r"K must have shape \(3, 1, 5\)"):
        ss.simulate_batch(m, np.zeros((3, 5)), 1.0, 0.01, K=np.zeros((2, 1, 5)))
    with pytest.raises(ValueError, match="K must have shape"):
        ss.simulate_batch(m, np.zeros((3, 5)), 1.0, 0.01, K=np.zeros((1, 4)))
    with pytest.raises(ValueError, match="u must have shape"):
        ss.simulate_batch(m, np.zeros((3, 5)), 1.0, 0.01, u=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="threads"):
        ss.simulate_batch(m, np.zeros((3, 5)), 1.0, 0.01, threads=0)
    with pytest.raises(ValueError, match="grid must have two entries"):
        ss.recovery_map(m, k, {"roll": [0.0]}, dt=dt)
    with pytest.raises(ValueError, match="unknown state"):
        ss.recovery_map(m, k, {"roll": [0.0], "yaw": [0.0]}, dt=dt)
    with pytest.raises(ValueError, match="two different states"):
        ss.recovery_map(m, k, {"roll": [0.0], 0: [0.0]}, dt=dt)
    with pytest.raises(ValueError, match=r'grid\["roll_rate"\]'):
        ss.recovery_map(m, k, {"roll": [0.0], "roll_rate": [[0.0]]}, dt=dt)
    with pytest.raises(ValueError, match="K must have shape"):
        ss.recovery_map(m, np.zeros((1, 4)), _grid(), dt=dt)
    with pytest.raises(ValueError, match="base must have shape"):
        ss.recovery_map(m, k, _grid(), base=np.zeros(4), dt=dt)
    with pytest.raises(ValueError, match=r"Ks must have shape \(N, 1, 5\)"):
        ss.max_recoverable_batch(m, k, dt=dt)
    with pytest.raises(ValueError, match="linear model"):
        ss.recovery_map(ss.linear_model([[0.0]], [[1.0]]), [[1.0]], {0: [0.0], 1: [0.0]})
