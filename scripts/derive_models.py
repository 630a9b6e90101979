#!/usr/bin/env python3
"""Derive the bicycle models from their Lagrangians and write a test fixture.

This is the independent oracle for `crates/dynamics`: it does not read the Rust code
and does not use the paper's printed equations of motion. It

- builds the lateral-pendulum bicycle's Lagrangian from the kinetic energy (4) of the
  paper (term by term as printed, plus the bicycle's own 1/2 I_r x_r'^2 of eq. 1) and the
  corrected potential energy of docs/paper.md,
      PE = g (M H + m_n h_n) cos x_r + m_n g L sin n sin x_r,
- builds the vertical-pendulum bicycle's Lagrangian from its geometry (two links pivoting
  on the ground line, the pendulum hinged at height L1 on the frame) -- not from the
  paper's printed mass matrix,
- forms the Euler-Lagrange equations with the generalized force [0, U] (the torque acts
  on the pendulum's own coordinate), solves them for the accelerations, adds the DC
  motor state `U' = -(R/L) U + (k_t/L) V - (k_t^2/L) n'` for the motor variants,
- evaluates f, df/dx, df/du and the energy in 40-digit arithmetic at fixed
  pseudo-random states and inputs for every preset in `presets/`, and writes them to
  `crates/dynamics/tests/fixtures/euler_lagrange.json`.

Usage:
    python3 scripts/derive_models.py           # (re)write the fixture
    python3 scripts/derive_models.py --check   # recompute; exit 1 if the fixture is stale

Needs sympy (and its mpmath); Python >= 3.11 for tomllib.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tomllib
from pathlib import Path

import mpmath
import sympy as sp

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = ROOT / "crates" / "dynamics" / "tests" / "fixtures" / "euler_lagrange.json"
PRESETS = ["small-bike-lateral", "large-bike-lateral", "small-bike-vertical"]
POINTS_PER_MODEL = 6
SEED = 20261215
DIGITS = 40
# --check accepts this relative difference (the arithmetic is 40-digit, the fixture
# holds doubles; only a change of the derivation or the presets moves more).
CHECK_RTOL = 1e-13

# Generalized coordinates, velocities and accelerations.
q1, q2, w1, w2, a1, a2 = sp.symbols("q1 q2 w1 w2 a1 a2", real=True)
torque, volts, motor_torque = sp.symbols("U V Ut", real=True)


def time_derivative(expr):
    """d/dt along a trajectory: q' = w, w' = a."""
    return (
        sp.diff(expr, q1) * w1
        + sp.diff(expr, q2) * w2
        + sp.diff(expr, w1) * a1
        + sp.diff(expr, w2) * a2
    )


def accelerations(kinetic, potential):
    """Solve d/dt dL/dw - dL/dq = [0, U] for [a1, a2]."""
    lagrangian = kinetic - potential
    equations = []
    for q, w, force in ((q1, w1, 0), (q2, w2, torque)):
        equations.append(
            sp.expand(time_derivative(sp.diff(lagrangian, w)) - sp.diff(lagrangian, q) - force)
        )
    solution = sp.solve(equations, [a1, a2], dict=True)
    if len(solution) != 1:
        raise RuntimeError("the Euler-Lagrange equations are not uniquely solvable")
    return solution[0][a1], solution[0][a2]


def lateral_model(p):
    """KE (4) + corrected PE, parameters as exact values of the preset's doubles."""
    P = {k: sp.Float(mpmath.mpf(v), DIGITS) for k, v in p.items() if k != "kind"}
    M, H, Ir = P["bike_mass_kg"], P["bike_com_height_m"], P["bike_roll_inertia_kg_m2"]
    mn, hn, L = P["pendulum_mass_kg"], P["pendulum_hinge_height_m"], P["pendulum_length_m"]
    Ixx, Iyy, Izz = (
        P["pendulum_inertia_xx_kg_m2"],
        P["pendulum_inertia_yy_kg_m2"],
        P["pendulum_inertia_zz_kg_m2"],
    )
    g = P["gravity_m_s2"]
    x, n, xd, nd = q1, q2, w1, w2
    # Eq. (4), term by term, plus the bicycle's own rotation about the ground line (eq. 1).
    kinetic = (
        sp.Rational(1, 2) * mn * hn**2 * xd**2 * sp.cos(n) ** 2
        + sp.Rational(1, 2) * mn * L**2 * nd**2
        - mn * L * hn * xd * nd * sp.cos(n)
        + sp.Rational(1, 2) * mn * hn**2 * xd**2 * sp.sin(n) ** 2
        + sp.Rational(1, 2) * mn * L**2 * xd**2 * sp.sin(n) ** 2
        + sp.Rational(1, 2) * Ixx * xd**2 * sp.sin(n) ** 2
        + sp.Rational(1, 2) * Iyy * xd**2 * sp.cos(n) ** 2
        + sp.Rational(1, 2) * Izz * nd**2
        + sp.Rational(1, 2) * Ir * xd**2
    )
    potential = g * (M * H + mn * hn) * sp.cos(x) + mn * g * L * sp.sin(n) * sp.sin(x)
    return kinetic, potential


def vertical_model(p):
    """Two links from the geometry: positions of both centres of mass, then KE and PE."""
    P = {k: sp.Float(mpmath.mpf(v), DIGITS) for k, v in p.items() if k != "kind"}
    m1, lg1, i1 = P["bike_mass_kg"], P["bike_com_height_m"], P["bike_inertia_com_kg_m2"]
    m2, l1, lg2, i2 = (
        P["pendulum_mass_kg"],
        P["pendulum_hinge_height_m"],
        P["pendulum_length_m"],
        P["pendulum_inertia_kg_m2"],
    )
    g = P["gravity_m_s2"]
    # Lateral position y and height z; angles from the vertical, theta2 relative to the frame.
    bike_com = sp.Matrix([lg1 * sp.sin(q1), lg1 * sp.cos(q1)])
    hinge = sp.Matrix([l1 * sp.sin(q1), l1 * sp.cos(q1)])
    pendulum_com = hinge + sp.Matrix([lg2 * sp.sin(q1 + q2), lg2 * sp.cos(q1 + q2)])
    v1 = bike_com.applyfunc(time_derivative)
    v2 = pendulum_com.applyfunc(time_derivative)
    kinetic = (
        sp.Rational(1, 2) * m1 * v1.dot(v1)
        + sp.Rational(1, 2) * i1 * w1**2
        + sp.Rational(1, 2) * m2 * v2.dot(v2)
        + sp.Rational(1, 2) * i2 * (w1 + w2) ** 2
    )
    potential = g * (m1 * bike_com[1] + m2 * pendulum_com[1])
    return kinetic, potential


def model_functions(kinetic, potential, motor):
    """Lambdified f, df/dx, df/du, energy; with `motor`, the 5-state voltage model."""
    acc1, acc2 = accelerations(kinetic, potential)
    energy = kinetic + potential
    if motor is None:
        state = [q1, w1, q2, w2]
        inputs = [torque]
        f = sp.Matrix([w1, acc1, w2, acc2])
    else:
        R = sp.Float(mpmath.mpf(motor["resistance_ohm"]), DIGITS)
        Lm = sp.Float(mpmath.mpf(motor["inductance_h"]), DIGITS)
        kt = sp.Float(mpmath.mpf(motor["torque_constant_nm_per_a"]), DIGITS)
        state = [q1, w1, q2, w2, motor_torque]
        inputs = [volts]
        torque_rate = -(R / Lm) * motor_torque + (kt / Lm) * volts - (kt**2 / Lm) * w2
        f = sp.Matrix([w1, acc1, w2, acc2]).subs(torque, motor_torque)
        f = f.col_join(sp.Matrix([torque_rate]))
    jac_x = f.jacobian(state)
    jac_u = f.jacobian(inputs)
    args = state + inputs
    mods = "mpmath"
    return (
        sp.lambdify(args, f, mods),
        sp.lambdify(args, jac_x, mods),
        sp.lambdify(args, jac_u, mods),
        sp.lambdify(args, energy, mods),
        len(state),
    )


def random_point(rng, nx, motor):
    roll = rng.uniform(-0.6, 0.6)
    roll_rate = rng.uniform(-3.0, 3.0)
    pendulum = rng.uniform(-1.2, 1.2)
    pendulum_rate = rng.uniform(-6.0, 6.0)
    x = [roll, roll_rate, pendulum, pendulum_rate]
    if motor:
        x.append(rng.uniform(-6.0, 6.0))
        u = [rng.uniform(-30.0, 30.0)]
    else:
        u = [rng.uniform(-6.0, 6.0)]
    assert len(x) == nx
    return x, u


def to_floats(matrix):
    return [[float(matrix[i, j]) for j in range(matrix.cols)] for i in range(matrix.rows)]


def build():
    mpmath.mp.dps = DIGITS
    rng = random.Random(SEED)
    cases = []
    for name in PRESETS:
        preset = tomllib.loads((ROOT / "presets" / f"{name}.toml").read_text())
        bike = preset["bike"]
        kind = bike["kind"]
        kinetic, potential = (lateral_model if kind == "lateral" else vertical_model)(bike)
        for motor in (None, preset["motor"]):
            f, jx, ju, energy, nx = model_functions(kinetic, potential, motor)
            points = []
            for _ in range(POINTS_PER_MODEL):
                x, u = random_point(rng, nx, motor is not None)
                args = [mpmath.mpf(v) for v in x + u]
                points.append(
                    {
                        "x": x,
                        "u": u,
                        "f": [row[0] for row in to_floats(f(*args))],
                        "dfdx": to_floats(jx(*args)),
                        "dfdu": [row[0] for row in to_floats(ju(*args))],
                        "energy": float(energy(*args[:4], *([0] * (len(args) - 4)))),
                    }
                )
            parameters = {k: v for k, v in bike.items() if k != "kind"}
            if motor is not None:
                parameters.update({f"motor.{k}": v for k, v in motor.items()})
            cases.append(
                {
                    "preset": name,
                    "model": kind + ("" if motor is None else "+motor"),
                    # The values derived with, so that a Rust test notices an edited
                    # preset even where this script is not run.
                    "parameters": parameters,
                    "points": points,
                }
            )
    return {
        "generator": "scripts/derive_models.py",
        "about": "f, df/dx, df/du and energy from the Euler-Lagrange equations "
        "(lateral: KE (4) + corrected PE; vertical: two-link geometry), 40-digit arithmetic",
        "seed": SEED,
        "cases": cases,
    }


def numbers(value, path=""):
    """Flatten a JSON value into (path, number) pairs, for --check."""
    if isinstance(value, dict):
        for key in sorted(value):
            yield from numbers(value[key], f"{path}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from numbers(item, f"{path}[{i}]")
    else:
        yield path, value


def stale_entries(fresh, committed):
    a, b = list(numbers(fresh)), list(numbers(committed))
    if [p for p, _ in a] != [p for p, _ in b]:
        return ["the fixture's layout differs from a fresh derivation"]
    bad = []
    for (path, x), (_, y) in zip(a, b):
        if isinstance(x, float) or isinstance(y, float):
            if abs(x - y) > CHECK_RTOL * max(abs(x), abs(y), 1e-300) and x != y:
                bad.append(f"{path}: fresh {x!r}, committed {y!r}")
        elif x != y:
            bad.append(f"{path}: fresh {x!r}, committed {y!r}")
    return bad


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="fail if the fixture is stale")
    args = parser.parse_args()
    fresh = build()
    if args.check:
        if not FIXTURE.exists():
            print(f"{FIXTURE} is missing; run scripts/derive_models.py", file=sys.stderr)
            return 1
        bad = stale_entries(fresh, json.loads(FIXTURE.read_text()))
        if bad:
            print(f"{FIXTURE} is stale ({len(bad)} entries):", file=sys.stderr)
            for line in bad[:20]:
                print("  " + line, file=sys.stderr)
            return 1
        print(f"{FIXTURE.relative_to(ROOT)} is up to date")
        return 0
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    FIXTURE.write_text(json.dumps(fresh, indent=1) + "\n")
    print(f"wrote {FIXTURE.relative_to(ROOT)} ({FIXTURE.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
