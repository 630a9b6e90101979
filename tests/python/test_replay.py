"""replay: a daemon log through the deployed controller's step, from Python.

The log is the one ``scripts/test`` makes (``$STANDSTILL_TEST_LOG``) or, without it, a
short demo run here. Replayed with the controller the log records, the commands are
the logged ones bit for bit; replayed through another configuration, they are what
python-control's ``dlqr`` of that configuration commands on the logged samples.
"""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import standstill as ss

control = pytest.importorskip("control")

REPO = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = REPO / "deploy" / "standstilld.toml"
PAPER_CONFIG = REPO / "deploy" / "standstilld-paper-weights.toml"
#: The paper's DLQR weights, as deploy/standstilld-paper-weights.toml gives them.
PAPER_Q = [5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7]
PAPER_R = 2.2404


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory, standstilld):
    recorded = os.environ.get("STANDSTILL_TEST_LOG")
    if recorded:
        return pathlib.Path(recorded)
    path = tmp_path_factory.mktemp("replay") / "demo.mcap"
    done = subprocess.run([standstilld, "demo", "--duration", "6", "--log", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return path


@pytest.fixture(scope="module")
def log(demo_log):
    return ss.read_log(demo_log)


def test_the_log_replays_bit_for_bit_with_its_own_controller(demo_log, log):
    run = ss.replay(demo_log)
    assert run.source == "log"
    assert run.mismatches == 0 and run.first_mismatch is None
    logged_v = log["/command"]["voltage_v"]
    assert len(run.voltage_v) == len(logged_v) > 100
    # Bit for bit: compare the IEEE patterns, not the values.
    assert np.array_equal(run.voltage_v.view(np.uint64), logged_v.view(np.uint64))
    assert np.array_equal(run.command_mode, log["/command"]["mode"])
    assert np.array_equal(run.mode, log["/controller"]["mode"])
    assert np.array_equal(run.voltage_unsaturated_v.view(np.uint64),
                          log["/controller"]["voltage_unsaturated_v"].view(np.uint64))
    assert np.array_equal(run.tick, log["/timing"]["tick"])
    # It balanced, so the replay is not trivially all zeros.
    assert np.count_nonzero(run.mode == 1) > 100
    assert np.max(np.abs(run.voltage_v)) > 0.1
    # The gains used are the ones the start-up event reports.
    startup = next(e for e in log.events if e["kind"] == "startup")
    assert run.params["gains"] == startup["detail"]["synthesis"]["gains"]
    # A Log object works as well as its path.
    again = ss.replay(log)
    assert again.mismatches == 0
    assert np.array_equal(again.voltage_v, run.voltage_v)


def test_the_default_config_synthesizes_the_controller_the_daemon_ran(demo_log):
    # scripts/test's demo runs the default configuration at 100 Hz; the same file
    # synthesized here gives the same gains, so the same commands.
    run = ss.replay(demo_log, config=DEFAULT_CONFIG)
    assert run.source == str(DEFAULT_CONFIG)
    assert run.mismatches == 0


def _paper_gain():
    bike = ss.model("small-bike-lateral", motor=True)
    a, b = bike.linearize()
    sysd = control.c2d(control.ss(a, b, np.eye(5), np.zeros((5, 1))), 0.01, method="zoh")
    k, _, _ = control.dlqr(sysd.A, sysd.B, np.diag(PAPER_Q), PAPER_R)
    return np.asarray(k).ravel(), bike.preset["motor"]


def test_another_config_commands_what_python_control_dlqr_says(demo_log, log):
    run = ss.replay(demo_log, config=PAPER_CONFIG)
    assert run.source == str(PAPER_CONFIG)
    k, motor = _paper_gain()
    assert np.allclose(run.params["gains"], k, rtol=1e-6, atol=0)

    # The commands differ from the logged ones...
    logged_v = log["/command"]["voltage_v"]
    assert run.mismatches > 0
    balancing = run.mode == 1
    assert np.max(np.abs(run.voltage_v - logged_v)[balancing]) > 0.1

    # ...and are -K x, saturated, with python-control's K on the logged samples. The
    # safety modes depend on the samples and limits only, so they are the logged ones.
    assert np.array_equal(run.mode, log["/controller"]["mode"])
    s = log["/sensor"]
    x = np.column_stack([s["roll_rad"], s["roll_rate_rad_s"], s["pendulum_angle_rad"],
                         s["pendulum_rate_rad_s"],
                         motor["torque_constant_nm_per_a"] * s["motor_current_a"]])
    limit = motor["voltage_limit_v"]
    expected = np.where(balancing, np.clip(-(x @ k), -limit, limit), 0.0)
    scale = max(np.max(np.abs(expected)), 1.0)
    assert np.max(np.abs(run.voltage_v - expected)) / scale < 1e-6
    assert np.array_equal(run.command_mode, balancing.astype(np.uint32))


def test_bad_inputs_raise_naming_the_problem(demo_log, tmp_path):
    with pytest.raises(OSError):
        ss.replay(tmp_path / "missing.mcap")
    not_a_log = tmp_path / "text.mcap"
    not_a_log.write_text("not an MCAP file")
    with pytest.raises(ValueError):
        ss.replay(not_a_log)
    with pytest.raises(ValueError, match="log must be a path"):
        ss.replay(42)
    bad = tmp_path / "bad.toml"
    bad.write_text("[limits]\nmax_rol_deg = 3.0\n")
    with pytest.raises(ValueError, match="max_rol_deg"):
        ss.replay(demo_log, config=bad)
    out_of_range = tmp_path / "range.toml"
    out_of_range.write_text("rate_hz = 5000.0\n")
    with pytest.raises(ValueError, match="`rate_hz`"):
        ss.replay(demo_log, config=out_of_range)
    unstable = tmp_path / "unstable.toml"
    unstable.write_text("[gains]\nk = [0.0, 0.0, 0.0, 0.0, 0.0]\n")
    with pytest.raises(ss.SolverError, match="unstable"):
        ss.replay(demo_log, config=unstable)
    with pytest.raises(OSError):
        ss.replay(demo_log, config=tmp_path / "no-such.toml")
