"""standstill.estimate on a raw-mode demo log: the deployed estimator again on every raw
sample the log holds, bit for bit against the estimates the step used, and the filter's
own figures as arrays (checked against the log's ``/estimate``, and against the official
mcap reader's count of ``/raw_samples``)."""

import subprocess

import numpy as np
import pytest

import standstill as ss

mcap_reader = pytest.importorskip("mcap.reader")


@pytest.fixture(scope="module")
def raw_log(tmp_path_factory, standstilld):
    path = tmp_path_factory.mktemp("estimate") / "demo.mcap"
    done = subprocess.run([standstilld, "demo", "--duration", "3", "--kick", "5",
                           "--log", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return path


def test_the_logs_estimator_reproduces_every_estimate_bit_for_bit(raw_log):
    log = ss.read_log(raw_log)
    result = ss.estimate(log)
    assert result.source == "log"
    assert result.complete
    assert result.mismatches == 0 and result.first_mismatch is None
    ticks = len(log["/sensor"]["roll_rad"])
    assert result.state.shape == (ticks, 5)
    assert result.std.shape == (ticks, 7)
    assert result.innovation.shape == result.normalized_innovation.shape == (ticks, 4)
    # The state the step used is the logged one (the current as a torque).
    sensor = log["/sensor"]
    np.testing.assert_array_equal(result.logged_state[:, 0], sensor["roll_rad"])
    np.testing.assert_array_equal(result.state[:, 0], sensor["roll_rad"])
    # Its figures are the ones the loop logged on /estimate.
    estimate = log["/estimate"]
    np.testing.assert_array_equal(result.gyro_bias_rad_s, estimate["gyro_bias_rad_s"])
    np.testing.assert_array_equal(result.nis_average, estimate["nis_average"])
    np.testing.assert_array_equal(result.std[:, 5], estimate["gyro_bias_std_rad_s"])
    np.testing.assert_array_equal(result.converged, estimate["converged"] == 1)
    # The bias's uncertainty shrinks from its prior while the bicycle is held.
    assert result.std[-1, 5] < 0.1 * result.std[1, 5]
    # Every raw sample is in the log, as the official reader counts them.
    with open(raw_log, "rb") as stream:
        reader = mcap_reader.make_reader(stream)
        logged = sum(1 for _ in reader.iter_messages(topics=["/raw_samples"]))
    assert logged == len(log["/raw_samples"]["seq"]) >= estimate["samples"].sum()


def test_another_estimator_estimates_otherwise_and_says_so(raw_log, tmp_path):
    config = tmp_path / "other.toml"
    config.write_text('[sensors]\nmode = "raw"\nmodel_roll_acc_noise_rad_s2_rt_hz = 0.01\n')
    result = ss.estimate(raw_log, config=config)
    assert result.source == str(config)
    assert result.mismatches > 0
    # The same ride: the estimates differ, but not by more than the ride's own roll.
    roll = result.logged_state[:, 0]
    assert np.max(np.abs(result.state[:, 0] - roll)) < np.max(np.abs(roll))


def test_an_ideal_log_or_a_missing_one_is_a_clear_error(tmp_path, standstilld):
    path = tmp_path / "ideal.mcap"
    done = subprocess.run([standstilld, "demo", "--duration", "2", "--ideal",
                           "--log", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    with pytest.raises(ValueError, match="estimator"):
        ss.estimate(path)
    with pytest.raises(OSError):
        ss.estimate(tmp_path / "missing.mcap")
