"""standstill against python-control and scipy, in one run.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/compare.py [--quick]

(One BLAS thread: on a busy machine numpy's threaded BLAS makes python-control's small
dense solves up to 25x slower, which would flatter us.)

Times each operation several times and prints the medians side by side with their
ratio as a markdown table (the calls of the two sides are timed in alternating blocks,
see ``side_by_side``):

- ``dlqr`` of the paper's 5-state motor model (linearized, discretized at 0.01 s, the
  paper's Q and R) against ``control.dlqr``;
- ``c2d`` of the same model against ``control.c2d`` (zero-order hold);
- the floor of both: the same arrays converted through the binding and returned as new
  arrays, no solver (``_binding_floor``);
- multi-input pole placement on a fixed random 6-state, 2-input pair: ``place_poles``
  against scipy's ``place_poles(method="KNV0")``, and ``place`` against
  ``control.place`` (scipy's Tits-Yang);
- 10 s of nonlinear simulation at 1 kHz: our adaptive Dormand-Prince at rtol 1e-8
  against ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8, output at 1 kHz), and our
  fixed-step RK4 at 1 ms against the same RK4 written in Python. The Python side's
  right-hand side is the model as a Python user would have it without this wheel:
  the equations of ``scripts/derive_models.py`` (sympy, Lagrange) lambdified to numpy;
  a second row uses our compiled ``Model.f`` inside ``solve_ivp`` instead, which
  measures the integrator alone; a third gives the RK4 run its input from a Python law
  ``u(t, x)``, and the per-call overhead of the law is printed;
- one generation of the genetic algorithm on the paper's pole-placement problem (each
  individual: place the poles, 5 s of saturated nonlinear closed loop stopped when the
  bicycle falls, the cost) against the same loop in Python (``control.place`` +
  ``solve_ivp`` on the numpy model, with a terminal event at 45 deg roll).

Speed figures belong here and in BENCHMARKS.md, never in tests.
"""

import argparse
import importlib.util
import pathlib
import statistics
import time
import tomllib

import control
import numpy as np
from scipy.integrate import solve_ivp

import standstill as ss
from standstill import _core

Q_DIAG = [5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7]
R = 2.2404


ROOT = pathlib.Path(__file__).resolve().parents[1]
# The length of one timed block of calls in ``side_by_side``.
BLOCK_S = 5e-3


def numpy_models(preset):
    """``(f_torque, f_motor)``: the preset's lateral bicycle as numpy functions
    ``f(x, u)``, from the symbolic derivation of ``scripts/derive_models.py``."""
    import sympy as sp

    spec = importlib.util.spec_from_file_location("derive_models", ROOT / "scripts" / "derive_models.py")
    derive = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(derive)
    data = tomllib.loads((ROOT / "presets" / f"{preset}.toml").read_text())
    kinetic, potential = derive.lateral_model(data["bike"])
    acc1, acc2 = derive.accelerations(kinetic, potential)
    q1, q2, w1, w2 = derive.q1, derive.q2, derive.w1, derive.w2
    torque, volts, motor_torque = derive.torque, derive.volts, derive.motor_torque
    m = data["motor"]
    r_ohm, l_h, kt = m["resistance_ohm"], m["inductance_h"], m["torque_constant_nm_per_a"]
    f4 = sp.lambdify([q1, w1, q2, w2, torque], [w1, acc1, w2, acc2], "numpy")
    f5 = sp.lambdify(
        [q1, w1, q2, w2, motor_torque, volts],
        [w1, acc1.subs(torque, motor_torque), w2, acc2.subs(torque, motor_torque),
         -(r_ohm / l_h) * motor_torque + (kt / l_h) * volts - (kt**2 / l_h) * w2],
        "numpy",
    )
    return (lambda x, u: np.array(f4(*x, *u), dtype=float),
            lambda x, u: np.array(f5(*x, *u), dtype=float))


def median_time(fn, repeats):
    fn()  # warm up
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def side_by_side(ours, theirs, repeats):
    """``(median of ours, median of theirs)``, per call, timed alternately in blocks.

    A shared machine's load comes and goes over seconds (the same code then runs 2x
    slower for a while): timing all of one side's samples and then the other's can put
    the two under different loads. So each sample is a block of one side's calls, the
    blocks alternate, and ``repeats`` blocks of each side are timed. A block is as many
    calls as take about 5 ms (at least one): calling one function right after the other
    would time both with caches the other has just evicted (a 19 us ``dlqr`` then takes
    38 us), which is not how either is used in a loop.
    """
    def per_call(fn, calls):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        return (time.perf_counter() - start) / calls

    # The first calls warm up; the fastest of three sizes the block.
    blocks = [max(1, round(BLOCK_S / min(per_call(fn, 1) for _ in range(3))))
              for fn in (ours, theirs)]
    mine, other = [], []
    for _ in range(repeats):
        mine.append(per_call(ours, blocks[0]))
        other.append(per_call(theirs, blocks[1]))
    return statistics.median(mine), statistics.median(other)


def python_rk4(f, x0, u, dt, steps):
    x = np.array(x0, float)
    out = np.empty((x.size, steps + 1))
    out[:, 0] = x
    for k in range(steps):
        k1 = f(x, u)
        k2 = f(x + 0.5 * dt * k1, u)
        k3 = f(x + 0.5 * dt * k2, u)
        k4 = f(x + dt * k3, u)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[:, k + 1] = x
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    fast, slow = (5, 2) if args.quick else (40, 5)

    motor = ss.model("small-bike-lateral", motor=True)
    a, b = motor.linearize()
    ad, bd = ss.c2d(a, b, 0.01)
    q = np.diag(Q_DIAG)
    sys_c = control.ss(a, b, np.eye(5), np.zeros((5, 1)))
    rows = []

    rows.append((
        "dlqr, 5-state motor model",
        *side_by_side(lambda: ss.dlqr(ad, bd, q, R),
                      lambda: control.dlqr(ad, bd, q, R), fast),
        "control.dlqr",
    ))
    rows.append((
        "c2d (ZOH), 5-state motor model",
        *side_by_side(lambda: ss.c2d(a, b, 0.01),
                      lambda: control.c2d(sys_c, 0.01, method="zoh"), fast),
        "control.c2d",
    ))
    # The floor: the same arrays through the binding and back, with no solver.
    rows.append((
        "binding floor with dlqr's arguments (4 in, 4 out)",
        *side_by_side(lambda: _core._binding_floor(ad, bd, q, R),
                      lambda: control.dlqr(ad, bd, q, R), fast),
        "control.dlqr",
    ))
    rows.append((
        "binding floor with c2d's arguments (3 in, 3 out)",
        *side_by_side(lambda: _core._binding_floor(a, b, 0.01),
                      lambda: control.c2d(sys_c, 0.01, method="zoh"), fast),
        "control.c2d",
    ))
    # Multi-input pole placement: a fixed random 6-state, 2-input pair, real poles.
    import scipy.signal

    rng = np.random.default_rng(6)
    a6, b6 = rng.standard_normal((6, 6)), rng.standard_normal((6, 2))
    p6 = list(-1.0 - 0.5 * np.arange(6))
    rows.append((
        "place_poles (KNV0), 6 states, 2 inputs",
        *side_by_side(lambda: ss.place_poles(a6, b6, p6),
                      lambda: scipy.signal.place_poles(a6, b6, p6, method="KNV0"), fast),
        "scipy place_poles KNV0",
    ))
    rows.append((
        "place, 6 states, 2 inputs",
        *side_by_side(lambda: ss.place(a6, b6, p6),
                      lambda: control.place(a6, b6, p6), fast),
        "control.place (Tits-Yang)",
    ))

    # The loop's margins at the plant input (what `standstilld check` prints): the
    # ideal-sensor loop (5 states) and the raw-mode loop with the filter (12 states),
    # as python-control takes them. Its default method on the 12-state loop falls back
    # to a sampled response (and finds crossings that are not there; tests/python/
    # test_margins.py): timed as called, not as right.
    for sensors in ("ideal", "raw"):
        la, lb, lc, ld, ldt = ss.loop_at_plant_input(sensors=sensors)
        loop = control.ss(la, lb, lc, ld, ldt)
        rows.append((
            f"stability_margins, the bicycle's {sensors}-sensor loop ({la.shape[0]} states)",
            *side_by_side(lambda: ss.stability_margins(loop),
                          lambda: control.stability_margins(loop), slow),
            "control.stability_margins",
        ))
    omega = np.logspace(-2, 2.49, 200)
    rows.append((
        "disk_margins, the raw-sensor loop, 200 frequencies",
        *side_by_side(lambda: ss.disk_margins(loop, omega),
                      lambda: control.disk_margins(loop, omega), slow),
        "control.disk_margins",
    ))

    # 10 s of the nonlinear motor model at 1 kHz, constant 1 V input, from a small tilt.
    f_torque, f_motor = numpy_models("small-bike-lateral")
    x0 = np.array([0.02, 0.1, 0.0, 0.0, 0.0])
    u = np.array([1.0])
    # The numpy model is the same model: check before timing it.
    np.testing.assert_allclose(f_motor(x0, u), motor.f(x0, u), rtol=1e-12, atol=1e-12)
    t_eval = np.arange(10001) * 1e-3
    adaptive = median_time(
        lambda: motor.simulate(x0, 10.0, 1e-3, u=u, method="dopri5", rtol=1e-8, atol=1e-10), slow)
    rows.append((
        "10 s nonlinear simulation, adaptive, rtol 1e-8, 1 kHz output", adaptive,
        median_time(lambda: solve_ivp(lambda t, x: f_motor(x, u), (0, 10), x0, method="RK45",
                                      t_eval=t_eval, rtol=1e-8, atol=1e-10), slow),
        "solve_ivp RK45, numpy model",
    ))
    rows.append((
        "the same, solve_ivp calling our compiled Model.f", adaptive,
        median_time(lambda: solve_ivp(lambda t, x: motor.f(x, u), (0, 10), x0, method="RK45",
                                      t_eval=t_eval, rtol=1e-8, atol=1e-10), slow),
        "solve_ivp RK45, Model.f",
    ))
    rows.append((
        "10 s nonlinear simulation, fixed-step RK4 at 1 ms",
        *side_by_side(lambda: motor.simulate(x0, 10.0, 1e-3, u=u),
                      lambda: python_rk4(f_motor, x0, u, 1e-3, 10000), slow),
        "RK4 loop in Python, numpy model",
    ))

    # A Python input law: the same run with u(t, x) returning the constant input.
    const_rk4 = median_time(lambda: motor.simulate(x0, 10.0, 1e-3, u=u), slow)
    law_rk4 = median_time(lambda: motor.simulate(x0, 10.0, 1e-3, u=lambda t, x: u), slow)
    rows.append((
        "10 s RK4 at 1 ms, input from a Python law u(t, x)", law_rk4,
        median_time(lambda: python_rk4(f_motor, x0, u, 1e-3, 10000), slow),
        "RK4 loop in Python, numpy model",
    ))
    law_overhead_us = (law_rk4 - const_rk4) / 10001 * 1e6

    # One GA generation on the paper's pole-placement problem.
    population = 20
    problem = ss.pole_design_problem("small-bike-lateral", duration=5.0)
    lower, upper = problem.bounds
    bike = ss.model("small-bike-lateral")
    a4, b4 = bike.linearize()
    x0_study = np.array([0.0, np.radians(30.0), 0.0, 0.0])
    # Designs near the paper's (its poles scaled by 0.8-1.2), as a GA's later generations
    # are: most of them balance, so each run covers the whole 5 s.
    rng = np.random.default_rng(0)
    paper = problem.paper_design
    poles = paper[3:] * rng.uniform(0.8, 1.2, size=(population, 4))
    designs = [list(paper[:3]) + list(p) for p in poles]
    unrecovered = sum(
        not ss.closed_loop(bike, ss.place(a4, b4, p), x0_study, input_limit=6.0).recovered
        for p in poles)

    def fell(t, x):
        return abs(x[0]) - np.radians(45.0)

    fell.terminal = True

    def python_generation():
        costs = []
        for p in poles:
            k = control.place(a4, b4, p)
            run = solve_ivp(lambda t, x: f_torque(x, np.clip(-(k @ x), -6.0, 6.0)), (0, 5),
                            x0_study, t_eval=np.arange(5001) * 1e-3, rtol=1e-6, atol=1e-9,
                            events=fell)
            costs.append(np.trapezoid(np.abs(run.y[0]), run.t) + np.trapezoid(np.abs(run.y[3]), run.t))
        return costs

    settings = {"population": population, "generations": 1, "elite_count": 1, "seed": 0,
                "initial_points": designs}
    rows.append((
        f"one GA generation ({population} designs, 5 s closed loop each)",
        *side_by_side(lambda: ss.ga(problem, settings=settings, progress=False),
                      python_generation, max(1, slow // 2)),
        "control.place + solve_ivp loop",
    ))

    print(f"(GA generation: {unrecovered} of {population} designs are not recovered within 5 s, "
          "that is balanced and settled; the GA's cost counts every run whole)")
    print(f"(input law: {law_overhead_us:.2f} us per call of u(t, x) over the compiled "
          f"constant input, {const_rk4 * 1e3:.3f} ms -> {law_rk4 * 1e3:.3f} ms for 10 001 calls)\n")
    print("| operation | standstill | python-control / scipy | baseline | speed-up |")
    print("|---|---:|---:|---|---:|")
    for name, ours, theirs, what in rows:
        print(f"| {name} | {duration(ours)} | {duration(theirs)} | {what} | {theirs / ours:.0f}x |")


def duration(seconds):
    """A time as the table gives it: microseconds below a millisecond."""
    return f"{seconds * 1e6:.1f} us" if seconds < 1e-3 else f"{seconds * 1e3:.3f} ms"


if __name__ == "__main__":
    main()
