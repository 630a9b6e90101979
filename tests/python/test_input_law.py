"""``Model.simulate`` with a Python input law ``u(t, x)``.

Oracles: the same simulation with the law given as data (a gain ``K``, or samples of a
time function), which takes the compiled path; and, for a linear model under a
continuous linear law, the matrix exponential of the closed loop (scipy).
"""

import numpy as np
import pytest
import scipy.linalg

import standstill as ss

# A stable-under-feedback 2-state plant: an inverted pendulum-like linear model.
A = np.array([[0.0, 1.0], [4.0, -0.2]])
B = np.array([[0.0], [1.0]])
K = np.array([[12.0, 5.0]])


def test_rk4_law_is_sampled_and_held_like_a_gain():
    bike = ss.model("small-bike-lateral", motor=True)
    a, b = bike.linearize()
    ad, bd = ss.c2d(a, b, 0.01)
    gain, _, _ = ss.dlqr(ad, bd, np.diag([100.0, 1.0, 1.0, 1.0, 1.0]), 1.0)
    x0 = np.array([0.05, 0.1, 0.0, 0.0, 0.0])
    calls = []

    def law(t, x):
        calls.append(t)
        return -gain @ x

    with_law = bike.simulate(x0, 2.0, 0.01, u=law)
    with_gain = bike.simulate(x0, 2.0, 0.01, K=gain)
    # numpy's dot product and nalgebra's may round differently in the last bit.
    np.testing.assert_allclose(with_law.x, with_gain.x, rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(with_law.u, with_gain.u, rtol=1e-11, atol=1e-12)
    # Once per grid time, at the grid times, in order.
    np.testing.assert_array_equal(np.array(calls), with_law.t)


def test_rk4_time_law_equals_its_samples_bit_for_bit():
    bike = ss.model("small-bike-lateral", motor=True)
    x0 = np.array([0.02, 0.0, 0.0, 0.0, 0.0])
    t = np.arange(201) * 0.01
    with_law = bike.simulate(x0, 2.0, 0.01, u=lambda t, x: np.sin(3.0 * t))
    with_samples = bike.simulate(x0, 2.0, 0.01, u=np.sin(3.0 * t)[None, :])
    np.testing.assert_array_equal(with_law.x, with_samples.x)
    np.testing.assert_array_equal(with_law.u, with_samples.u)


def test_a_law_and_a_gain_add():
    plant = ss.linear_model(A, B)
    x0 = [0.1, 0.0]
    both = plant.simulate(x0, 1.0, 0.01, u=lambda t, x: 0.5 * np.ones(1), K=K)
    reference = plant.simulate(x0, 1.0, 0.01, u=[0.5], K=K)
    np.testing.assert_allclose(both.x, reference.x, rtol=1e-13, atol=1e-15)


def test_dopri5_law_is_continuous_feedback():
    plant = ss.linear_model(A, B)
    x0 = np.array([0.1, -0.2])
    run = plant.simulate(x0, 2.0, 0.05, u=lambda t, x: -(K @ x), method="dopri5",
                         rtol=1e-10, atol=1e-12)
    closed = A - B @ K
    exact = np.stack([scipy.linalg.expm(closed * t) @ x0 for t in run.t], axis=1)
    np.testing.assert_allclose(run.x, exact, rtol=1e-7, atol=1e-10)
    # The recorded input is the law at the recorded state.
    np.testing.assert_allclose(run.u, -(K @ run.x), rtol=1e-12, atol=1e-15)
    accepted, rejected, evaluations = run.stats
    assert evaluations >= 6 * accepted


def test_a_number_is_accepted_for_one_input():
    plant = ss.linear_model(A, B)
    run = plant.simulate([0.0, 0.0], 0.1, 0.01, u=lambda t, x: 1.0)
    np.testing.assert_array_equal(run.u, np.ones((1, 11)))


def test_the_law_sees_a_fresh_state_array():
    seen = []
    plant = ss.linear_model(A, B)
    plant.simulate([0.1, 0.0], 0.05, 0.01, u=lambda t, x: (seen.append(x), 0.0)[1])
    assert len(seen) == 6
    assert all(x.shape == (2,) and x.dtype == np.float64 for x in seen)
    # All alive at once, so distinct ids mean distinct arrays.
    assert len({id(x) for x in seen}) == len(seen)
    assert seen[0][0] == 0.1

    # A law that scribbles on its argument changes nothing.
    def scribbling(t, x):
        u = -(K @ x)
        x[:] = 1e9
        return u

    clean = plant.simulate([0.1, 0.0], 0.5, 0.01, u=lambda t, x: -(K @ x))
    scribbled = plant.simulate([0.1, 0.0], 0.5, 0.01, u=scribbling)
    np.testing.assert_array_equal(clean.x, scribbled.x)


def test_an_exception_in_the_law_propagates():
    plant = ss.linear_model(A, B)

    def law(t, x):
        if t > 0.3:
            raise RuntimeError("the law gave up")
        return 0.0

    for method in ["rk4", "dopri5"]:
        with pytest.raises(RuntimeError, match="the law gave up"):
            plant.simulate([0.1, 0.0], 1.0, 0.01, u=law, method=method)


@pytest.mark.parametrize("bad, message", [
    (lambda t, x: np.zeros(3), r"u\(t, x\) at t = 0 s must return 1 finite number"),
    (lambda t, x: np.nan, r"u\(t, x\) at t = 0 s must return 1 finite number"),
    (lambda t, x: "volts", r"u\(t, x\) at t = 0 s must return 1 finite number"),
])
def test_a_bad_value_from_the_law_is_a_value_error(bad, message):
    plant = ss.linear_model(A, B)
    for method in ["rk4", "dopri5"]:
        with pytest.raises(ValueError, match=message):
            plant.simulate([0.1, 0.0], 1.0, 0.01, u=bad, method=method)
