"""Every ValueError path names its argument; solver failures raise SolverError."""

import numpy as np
import pytest

import standstill as ss

A2 = np.array([[0.0, 1.0], [2.0, 0.0]])
B2 = np.array([[0.0], [1.0]])
I2 = np.eye(2)


def test_solver_error_is_a_value_error():
    assert issubclass(ss.SolverError, ValueError)


@pytest.mark.parametrize("call,match", [
    (lambda: ss.model("no-such-bike"), "unknown preset `no-such-bike`.*small-bike-lateral"),
    (lambda: ss.dlqr(np.ones((3, 2)), B2, I2, 1.0), r"A must be square.*\(3, 2\)"),
    (lambda: ss.dlqr(A2, np.ones((3, 1)), I2, 1.0), r"B must have shape \(2, m\).*\(3, 1\)"),
    (lambda: ss.dlqr(A2, B2, np.eye(3), 1.0), r"Q must have shape \(2, 2\), got shape \(3, 3\)"),
    (lambda: ss.dlqr(A2, B2, I2, np.eye(2)), r"R must have shape \(1, 1\), got shape \(2, 2\)"),
    (lambda: ss.dlqr(A2, B2, I2, 1.0, np.ones((1, 2))), r"N must have shape \(2, 1\)"),
    (lambda: ss.lqr([[np.nan, 0], [0, 1]], B2, I2, 1.0), r"A must be finite, got NaN at index \(0, 0\)"),
    (lambda: ss.lqr(A2, [[0], [np.inf]], I2, 1.0), r"B must be finite"),
    (lambda: ss.lqr(A2 + 1j, B2, I2, 1.0), r"A must hold real numbers, got dtype complex128"),
    (lambda: ss.lqr("abc", B2, I2, 1.0), r"A must hold real numbers"),
    (lambda: ss.lqr([[1, 2], [3]], B2, I2, 1.0), r"A must be an array of real numbers"),
    (lambda: ss.lqr(np.ones(2), B2, I2, 1.0), r"A must be a 2-D array, got shape \(2,\)"),
    (lambda: ss.lqr(A2, B2, I2, -1.0), r"R is not positive definite"),
    (lambda: ss.care(A2, B2, I2, S=np.ones((3, 1))), r"S must have shape \(2, 1\)"),
    (lambda: ss.dare(A2, B2, I2, 1.0, E=[[1.0, 2.0], [2.0, 4.0]]), r"`E`: must be nonsingular"),
    (lambda: ss.lqr(A2, B2, I2, 1.0, integral_action=np.ones((1, 3))), r"integral_action must have shape \(p, 2\)"),
    (lambda: ss.lqr(A2, B2, I2, 1.0, integral_action=np.ones((1, 2))), r"Q must have shape \(3, 3\) \(the 2 states and the 1 integral"),
    (lambda: ss.care(A2, B2, I2, [[0.0]]), r"R is not positive definite"),
    (lambda: ss.dare(A2, B2, np.eye(3), 1.0), r"Q must have shape"),
    (lambda: ss.place(A2, np.ones((3, 2)), [-1, -2]), r"B must have shape \(2, m\).*\(3, 2\)"),
    (lambda: ss.place(np.zeros((3, 3)), np.eye(3)[:, :2], [-1, -1, -1]), r"more than rank\(B\) = 2"),
    (lambda: ss.place(A2, B2, [-1, -2, -3]), r"poles must have shape \(2,\)"),
    (lambda: ss.place(A2, B2, [-1 + 1j, -2]), r"conjugat"),
    (lambda: ss.place(A2, B2, [[-1, -2]]), r"poles must be a 1-D array"),
    (lambda: ss.c2d(A2, B2, 0.0), r"dt must be positive and finite, got 0"),
    (lambda: ss.c2d(A2, B2, float("nan")), r"dt must be positive"),
    (lambda: ss.expm(np.ones((2, 3))), r"A must be square"),
    (lambda: ss.linear_model(np.eye(17), np.ones((17, 1))), r"at most 16 states"),
    (lambda: ss.linear_model(A2, B2, state_names=["a"]), r"state_names must have 2 entries"),
])
def test_value_errors(call, match):
    with pytest.raises(ValueError, match=match) as info:
        call()
    assert not isinstance(info.value, ss.SolverError)


@pytest.fixture()
def bike():
    return ss.model("small-bike-lateral")


@pytest.mark.parametrize("call,match", [
    (lambda m: m.f([0, 0, 0]), r"x must have shape \(4,\), got shape \(3,\)"),
    (lambda m: m.f([0, 0, 0, np.nan]), r"x must be finite"),
    (lambda m: m.f(np.zeros((2, 2))), r"x must be a 1-D array of shape \(4,\)"),
    (lambda m: m.f(np.zeros(4), [1, 2]), r"u must have shape \(1,\)"),
    (lambda m: m.jacobians(np.zeros(5)), r"x must have shape \(4,\)"),
    (lambda m: m.linearize(x0=np.zeros(2)), r"x0 must have shape \(4,\)"),
    (lambda m: m.energy([1, 2]), r"x must have shape"),
    (lambda m: m.simulate(np.zeros(4), 1.0, 0.01, method="euler"), r'method must be "rk4" or "dopri5", got "euler"'),
    (lambda m: m.simulate(np.zeros(4), 1.0, -0.01), r"dt must be positive"),
    (lambda m: m.simulate(np.zeros(4), -1.0, 0.01), r"t_final must be >= 0"),
    (lambda m: m.simulate(np.zeros(4), 1e9, 1e-6), r"more than the limit"),
    (lambda m: m.simulate(np.zeros(3), 1.0, 0.01), r"x0 must have shape \(4,\)"),
    (lambda m: m.simulate(np.zeros(4), 1.0, 0.01, u=np.zeros((1, 5))), r"u must have shape \(1,\) \(constant\) or \(1, 101\)"),
    (lambda m: m.simulate(np.zeros(4), 1.0, 0.01, u=[np.nan]), r"u must be finite"),
    (lambda m: m.simulate(np.zeros(4), 1.0, 0.01, K=np.zeros((4, 1))), r"K must have shape \(1, 4\), got shape \(4, 1\)"),
    (lambda m: m.simulate(np.zeros(4), 1.0, 0.01, method="dopri5", rtol=0), r"rtol must be positive"),
    (lambda m: ss.closed_loop(m, np.zeros((1, 5)), np.zeros(4)), r"K must have shape \(1, 4\)"),
    (lambda m: ss.closed_loop(m, np.zeros((1, 4)), np.zeros(4), dt=0.0105), r"not an integer multiple"),
    (lambda m: ss.closed_loop(m, np.zeros((1, 4)), np.zeros(4), input_limit=-1), r"input_limit must be positive"),
    (lambda m: ss.closed_loop(m, np.zeros((1, 4)), np.zeros(4), noise_std=[1, 2]), r"noise_std must have shape \(4,\)"),
    (lambda m: ss.closed_loop(m, np.zeros((1, 4)), np.zeros(4), recovery={"window": 1}), r"recovery: unknown key \"window\""),
    (lambda m: ss.closed_loop(ss.linear_model(A2, B2), np.zeros((1, 2)), np.zeros(2)), r"needs a bicycle model"),
    (lambda m: ss.max_recoverable(m, np.zeros((1, 4)), direction="yaw"), r'direction must be "roll_rate" or "roll"'),
    (lambda m: ss.max_recoverable(m, np.zeros((1, 4)), search={"tolerance": "x"}), r"search"),
    (lambda m: ss.ga(lambda x: 0.0), r"bounds are required"),
    (lambda m: ss.ga(lambda x: 0.0, bounds=([0, 0], [1])), r"bounds\[1\] \(upper\) must have shape \(2,\)"),
    (lambda m: ss.ga(lambda x: 0.0, bounds=([0], [1]), settings={"popsize": 3}), r"settings: unknown key \"popsize\""),
    (lambda m: ss.ga(lambda x: 0.0, bounds=([0], [1]), settings={"population": 1}), r"population"),
    (lambda m: ss.pattern_search(lambda x: 0.0, [0.5, 0.5], bounds=([0], [1])), r"x0 must have shape \(1,\)"),
    (lambda m: ss.pole_design_problem("nope"), r"unknown preset"),
    (lambda m: ss.pole_design_problem()([1, 2]), r"x must have shape \(7,\)"),
])
def test_value_errors_of_models(bike, call, match):
    with pytest.raises(ValueError, match=match):
        call(bike)


def test_type_and_other_errors(bike):
    with pytest.raises(TypeError, match="objective must be"):
        ss.ga(42, bounds=([0], [1]))
    with pytest.raises(NotImplementedError, match="no mechanical energy"):
        ss.linear_model(A2, B2).energy([0, 0])
    with pytest.raises(ValueError, match="linear model only"):
        _ = bike.A
    with pytest.raises(OSError):
        ss.read_log("/nonexistent/standstill.mcap")


def test_read_log_rejects_a_file_that_is_not_mcap(tmp_path):
    path = tmp_path / "not.mcap"
    path.write_bytes(b"this is not an mcap file at all" * 10)
    with pytest.raises(ValueError):
        ss.read_log(path)


def test_solver_errors():
    unstable_uncontrollable = np.diag([2.0, 0.5])
    b = np.array([[0.0], [1.0]])
    for solve in (ss.dare, ss.care):
        with pytest.raises(ss.SolverError, match="not stabilizable"):
            solve(unstable_uncontrollable, b, np.eye(2), 1.0)
    with pytest.raises(ss.SolverError, match="not stabilizable"):
        ss.dlqr(unstable_uncontrollable, b, np.eye(2), 1.0)
    with pytest.raises(ss.SolverError, match="not stabilizable"):
        ss.lqr(unstable_uncontrollable, b, np.eye(2), 1.0)
    with pytest.raises(ss.SolverError, match="not controllable"):
        ss.place(unstable_uncontrollable, b, [-1.0, -2.0])
    # An indefinite weight is solved when it can be; here (x^2 + 1 = 0) it cannot.
    with pytest.raises(ss.SolverError, match="no stabilizing solution"):
        ss.care([[0.0]], [[1.0]], [[-1.0]], 1.0)
    with pytest.raises(ss.SolverError, match="no stabilizing solution"):
        ss.dlqr([[1.0]], [[1.0]], [[-1.0]], 1.0)
    # A simulation that blows up: x' = 1e3 x with a huge step.
    lin = ss.linear_model([[1e3]], [[1.0]])
    with pytest.raises(ss.SolverError, match="diverged"):
        lin.simulate([1.0], 100.0, 1.0)


def test_callable_objective_exceptions_propagate():
    def broken(x):
        raise RuntimeError("objective failed on purpose")

    with pytest.raises(RuntimeError, match="on purpose"):
        ss.ga(broken, bounds=([0.0], [1.0]), settings={"population": 4, "generations": 2}, progress=False)
