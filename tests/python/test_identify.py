"""standstill.identify on logs of simulated rides of a bicycle off its preset: the
oracle is the simulated bicycle's own parameters (written into a preset file), and the
fitted preset must load as a preset; bad input is a ValueError naming it."""

import math
import pathlib

import pytest

import standstill as ss

PRESET = "small-bike-lateral"


def truth_preset(tmp_path):
    """The built-in small bike with its centre of mass 12 % lower and its motor's
    resistance 15 % higher, as a preset file."""
    source = pathlib.Path(__file__).resolve().parents[2] / "presets" / f"{PRESET}.toml"
    body = source.read_text()
    body = body.replace("bike_com_height_m = 0.2667", f"bike_com_height_m = {0.2667 * 0.88!r}")
    body = body.replace("resistance_ohm = 14.5657", f"resistance_ohm = {14.5657 * 1.15!r}")
    path = tmp_path / "truth.toml"
    path.write_text(body)
    return path


@pytest.fixture(scope="module")
def ride(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("identify")
    truth = truth_preset(tmp)
    log = tmp / "ride.mcap"
    ss._core._simulated_ride_log(str(log), str(truth), PRESET, duration_s=16.0, push_deg_s=8.0)
    return log


def test_the_fit_finds_the_true_bicycle_within_its_intervals(ride):
    fit = ss.identify(ride, preset=PRESET, imu_height_m=0.5)
    combinations = {c["name"]: c for c in fit["combinations"]}
    # The roll's pole with the pendulum locked, from the true parameters by hand.
    m, h, ir, mn, hn, iyy, g = 9.0, 0.2667 * 0.88, 0.9, 6.6, 0.13, 0.0055, 9.81
    pole = math.sqrt(g * (m * h + mn * hn) / (ir + mn * hn**2 + iyy))
    lo, hi = combinations["unstable_pole_locked_1_s"]["interval"]
    assert lo <= pole <= hi
    lo, hi = combinations["resistance_ohm"]["interval"]
    assert lo <= 14.5657 * 1.15 <= hi
    for c in fit["combinations"]:
        assert c["identifiable"] and c["relative_width"] < 0.5, c
    # Mass and centre-of-mass height: not apart.
    parameters = {p["name"]: p for p in fit["parameters"]}
    assert not parameters["bike.bike_mass_kg"]["identifiable"]
    assert parameters["bike.bike_mass_kg"]["interval"] is None
    assert {r["channel"] for r in fit["residuals"]} == {"gyro_x", "accel_y", "encoder", "current"}
    assert fit["start"] == PRESET
    assert "unstable_pole_locked_1_s" in fit["text"]


def test_the_fitted_preset_is_a_preset_and_a_fit_from_it_stays(ride, tmp_path):
    fit = ss.identify([ride], preset=PRESET, imu_height_m=0.5)
    path = tmp_path / "identified.toml"
    path.write_text(fit["preset_toml"])
    # It loads as a preset (validated as any preset file), and a fit started from it
    # lands where the first one did.
    again = ss.identify([ride], preset=str(path), imu_height_m=0.5)
    first = {c["name"]: c for c in fit["combinations"]}
    for c in again["combinations"]:
        lo, hi = first[c["name"]]["interval"]
        assert lo <= c["value"] <= hi, c


def test_a_still_ride_is_refused_saying_to_push(tmp_path):
    log = tmp_path / "still.mcap"
    ss._core._simulated_ride_log(str(log), PRESET, PRESET, duration_s=4.0, push_deg_s=0.0)
    with pytest.raises(ValueError, match="do not excite.*push"):
        ss.identify(log, preset=PRESET, imu_height_m=0.5)


def test_wrong_input_is_a_value_error_naming_it(ride, tmp_path):
    with pytest.raises(ValueError, match="logs"):
        ss.identify([])
    with pytest.raises(ValueError, match="logs"):
        ss.identify(42)
    with pytest.raises(ValueError, match="imu_height_m"):
        ss.identify(ride, preset=PRESET, imu_height_m=-1.0)
    with pytest.raises(ValueError, match="imu_height_m"):
        ss.identify(ride, preset=PRESET)
    with pytest.raises(ValueError, match="no-such-bike"):
        ss.identify(ride, preset="no-such-bike", imu_height_m=0.5)
    with pytest.raises(OSError):
        ss.identify(tmp_path / "missing.mcap", preset=PRESET, imu_height_m=0.5)
