"""Models: f and Jacobians against finite differences, energy conservation, and
simulation against python-control and scipy's solve_ivp."""

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import standstill as ss

MODELS = [(name, motor) for name in ss.presets() for motor in (False, True)]


@pytest.mark.parametrize("name,motor", MODELS)
def test_model_shape_and_names(name, motor):
    m = ss.model(name, motor=motor)
    assert m.nx == (5 if motor else 4) and m.nu == 1
    assert m.state_names[:4] == ["roll", "roll_rate", "pendulum_angle", "pendulum_rate"]
    assert m.input_names == (["voltage"] if motor else ["motor_torque"])
    assert m.params and all(isinstance(v, float) for v in m.params.values())
    assert ("voltage_limit_v" in m.params) == motor
    assert m.preset["name"] == name


@pytest.mark.parametrize("name,motor", MODELS)
def test_jacobians_match_finite_differences(name, motor):
    m = ss.model(name, motor=motor)
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = 0.3 * rng.standard_normal(m.nx)
        u = rng.standard_normal(m.nu)
        a, b = m.jacobians(x, u)
        h = 1e-6
        a_fd = np.column_stack([(m.f(x + h * e, u) - m.f(x - h * e, u)) / (2 * h) for e in np.eye(m.nx)])
        b_fd = np.column_stack([(m.f(x, u + h * e) - m.f(x, u - h * e)) / (2 * h) for e in np.eye(m.nu)])
        np.testing.assert_allclose(a, a_fd, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(b, b_fd, rtol=1e-6, atol=1e-6)
    a0, b0 = m.linearize()
    a1, b1 = m.jacobians(np.zeros(m.nx), np.zeros(m.nu))
    np.testing.assert_array_equal(a0, a1)
    np.testing.assert_array_equal(b0, b1)


@pytest.mark.parametrize("name", ss.presets())
def test_energy_is_conserved_without_input(name):
    m = ss.model(name)
    x0 = [0.05, 0.1, 0.2, -0.3]
    run = m.simulate(x0, 0.5, 1e-3, method="dopri5", rtol=1e-11, atol=1e-13)
    energy = np.array([m.energy(x) for x in run.x.T])
    assert np.max(np.abs(energy - energy[0])) < 1e-8 * max(1.0, abs(energy[0]))


@pytest.mark.parametrize("name,motor", MODELS)
def test_nonlinear_simulation_matches_solve_ivp(name, motor):
    m = ss.model(name, motor=motor)
    x0 = np.zeros(m.nx)
    x0[:4] = [0.02, 0.1, -0.05, 0.2]
    u = np.full(m.nu, 0.3)
    t_final, dt = 1.0, 1e-3
    ref = solve_ivp(lambda t, x: m.f(x, u), (0, t_final), x0, method="DOP853",
                    t_eval=np.linspace(0, t_final, 1001), rtol=1e-12, atol=1e-12)
    assert ref.success
    adaptive = m.simulate(x0, t_final, dt, u=u, method="dopri5", rtol=1e-11, atol=1e-13)
    assert adaptive.stats["accepted"] > 0
    np.testing.assert_allclose(adaptive.t, ref.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(adaptive.x, ref.y, rtol=1e-8, atol=1e-9)
    fixed = m.simulate(x0, t_final, dt, u=u, method="rk4")
    np.testing.assert_allclose(fixed.x, ref.y, rtol=1e-7, atol=1e-8)
    assert fixed.x.shape == (m.nx, 1001) and fixed.u.shape == (m.nu, 1001)
    assert fixed.x.dtype == np.float64 and fixed.x.flags["C_CONTIGUOUS"]


def test_linear_simulation_matches_forced_response():
    rng = np.random.default_rng(3)
    n, k_in = 4, 2
    a = rng.standard_normal((n, n)) - 1.5 * np.eye(n)
    b = rng.standard_normal((n, k_in))
    lin = ss.linear_model(a, b)
    assert lin.is_linear and lin.nx == n and lin.nu == k_in
    np.testing.assert_array_equal(lin.A, a)
    dt, t_final = 0.01, 2.0
    t = np.arange(201) * dt
    u = np.vstack([np.sin(3 * t), np.cos(2 * t)])
    x0 = rng.standard_normal(n)
    # The input is held over each step: compare with the exactly discretized system.
    sysd = control.c2d(control.ss(a, b, np.eye(n), np.zeros((n, k_in))), dt, method="zoh")
    ref = control.forced_response(sysd, T=t, U=u, X0=x0)
    ours = lin.simulate(x0, t_final, dt, u=u, method="dopri5", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ours.x, ref.states, rtol=1e-9, atol=1e-10)
    rk4 = lin.simulate(x0, t_final, dt, u=u)
    np.testing.assert_allclose(rk4.x, ref.states, rtol=1e-6, atol=1e-7)
    # Continuous state feedback against the closed-loop system's response.
    kgain = rng.standard_normal((k_in, n))
    closed = control.ss(a - b @ kgain, b, np.eye(n), np.zeros((n, k_in)))
    ref = control.forced_response(closed, T=t, U=np.ones((k_in, t.size)), X0=x0)
    ours = lin.simulate(x0, t_final, dt, u=[1.0, 1.0], K=kgain, method="dopri5", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ours.x, ref.states, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ours.u, 1.0 - kgain @ ours.x, rtol=1e-12, atol=1e-12)


def test_to_control_round_trip():
    m = ss.model("small-bike-lateral", motor=True)
    sys = m.to_control()
    assert isinstance(sys, control.StateSpace)
    a, b = m.linearize()
    np.testing.assert_array_equal(sys.A, a)
    np.testing.assert_array_equal(sys.B, b)
    assert list(sys.state_labels) == m.state_names
    lin = m.linear()
    np.testing.assert_array_equal(lin.to_control().A, a)
    np.testing.assert_array_equal(lin.A, a)


def test_outputs_are_float64_and_own_their_data():
    m = ss.model("small-bike-lateral")
    a, b = m.linearize()
    assert a.dtype == np.float64 and b.dtype == np.float64
    run = m.simulate([0.01, 0, 0, 0], 0.1, 0.01)
    # The arrays are handed over from Rust once, not copied per access.
    assert run.x is run.x and run.t is run.t
    assert len(run) == 11 and run.t[-1] == pytest.approx(0.1)
