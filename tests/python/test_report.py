"""The report of a demo log: the command and the wheel give the same page, and headless
Chromium (Debian's ``chromium``) loads it without a script error, with its figures, and
draws a screenshot that is not blank.

``STANDSTILL_UPDATE_SCREENSHOT=1`` writes the screenshot to ``docs/report-demo.png``
(the README's), otherwise it goes to a temporary directory.
"""

import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ElementTree

import matplotlib.image
import numpy as np
import pytest

import standstill as ss

from conftest import REPO

TIME_FIGURES = ["roll", "roll_rate", "pendulum_angle", "pendulum_rate", "voltage", "current"]
HISTOGRAMS = ["wake_latency", "controller_time", "sample_age"]
WINDOW = (1200, 1600)


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory, standstilld):
    """``$STANDSTILL_TEST_LOG`` (the 6 s demo log scripts/test makes), or a new one."""
    given = os.environ.get("STANDSTILL_TEST_LOG")
    if given:
        return given
    path = tmp_path_factory.mktemp("demo") / "demo.mcap"
    done = subprocess.run([standstilld, "demo", "--duration", "6", "--log", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return str(path)


@pytest.fixture(scope="module")
def page(tmp_path_factory, standstilld, demo_log):
    """The page ``standstilld report`` writes for the demo log."""
    out = tmp_path_factory.mktemp("report") / "demo.html"
    done = subprocess.run([standstilld, "report", demo_log, "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert str(out) in done.stdout
    return out


@pytest.fixture(scope="module")
def chromium():
    """Debian's chromium. Missing is a failure, not a skip: scripts/test installs it."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("chromium is not installed (apt-get install -y chromium; scripts/test "
                "installs it)")


def run_chromium(chromium, tmp_path, *args):
    """Headless Chromium as root: no sandbox, a profile of its own, no GPU."""
    profile = tmp_path / "chromium-profile"
    command = [chromium, "--headless", "--no-sandbox", "--disable-gpu",
               "--disable-dev-shm-usage", "--no-first-run", "--hide-scrollbars",
               f"--user-data-dir={profile}", *args]
    done = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]
    return done


def test_the_command_and_the_wheel_give_the_same_page(page, demo_log):
    report = ss.report(demo_log)
    assert report.html == page.read_text(encoding="utf-8")
    assert list(report.figures) == TIME_FIGURES + HISTOGRAMS
    for name, svg in report.figures.items():
        assert svg.startswith("<svg") and f'data-figure="{name}"' in svg
    # A whole demo log: nothing missing, its identity from the startup event.
    assert report.missing == []
    identity = report.identity[0]
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d+Z", identity["when"])
    assert identity["version"] == ss.__version__
    assert identity["preset"] == "small-bike-lateral"
    assert identity["sensor mode"].startswith("raw")
    # Every event of the log, in order: the demo's arm request is on /events (kind
    # `request`: accepted, in the tick the controller started balancing) and the report
    # names it by its action; and the timing over every tick.
    log = ss.read_log(demo_log)
    kinds = [e["kind"] for e in log.events]
    assert kinds.count("request") == 1 and "refusal" not in kinds, kinds
    assert [e["kind"] for e in report.events] == ["arm" if k == "request" else k for k in kinds]
    assert report.events[0]["kind"] == "startup" and report.events[-1]["kind"] == "shutdown"
    arms = [e for e in report.events if e["kind"] == "arm"]
    assert len(arms) == 1 and arms[0]["summary"].endswith(": accepted"), arms
    balancing = next(e for e in report.events if e["summary"].startswith("waiting -> balancing"))
    # The same tick: the request at its deadline, the mode event at the tick's wake.
    assert 0 <= balancing["t_s"] - arms[0]["t_s"] < 0.01
    assert report.events.index(arms[0]) < report.events.index(balancing)
    timing = report.timing[0]
    assert timing["ticks"] == len(log["/timing"]["tick"])
    wake = timing["distributions"][0]
    assert wake["name"] == "wake_latency"
    latency_us = np.sort(log["/timing"]["wake_latency_ns"]) / 1e3
    assert wake["max_us"] == pytest.approx(latency_us[-1])
    assert wake["p50_us"] == pytest.approx(latency_us[int(np.ceil(0.5 * len(latency_us))) - 1])
    assert timing["missed_deadlines"] == int(log["/timing"]["missed_ticks"].sum())
    assert timing["stats"]["windows"] == len(log["/stats"]["ticks"])
    assert "<iframe srcdoc=" in report._repr_html_()


def test_the_default_output_is_beside_the_log(tmp_path, standstilld, demo_log):
    log = tmp_path / "ride.mcap"
    shutil.copy(demo_log, log)
    done = subprocess.run([standstilld, "report", str(log)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "ride.html").read_text(encoding="utf-8") == ss.report(log).html
    # save() writes the same page.
    ss.report(log).save(tmp_path / "saved.html")
    assert (tmp_path / "saved.html").read_bytes() == (tmp_path / "ride.html").read_bytes()


def test_wrong_input_is_a_clear_error(tmp_path, standstilld):
    foreign = tmp_path / "notes.mcap"
    foreign.write_text("not a log\n")
    absent = tmp_path / "absent.mcap"
    for path, words in [(foreign, "not an MCAP file"), (absent, "No such file")]:
        done = subprocess.run([standstilld, "report", str(path)], capture_output=True,
                              text=True, timeout=60)
        assert done.returncode == 1, done.stderr
        assert str(path) in done.stderr and words in done.stderr, done.stderr
        assert "panicked" not in done.stderr
    with pytest.raises(ValueError, match="not an MCAP file"):
        ss.report(foreign)
    with pytest.raises(OSError, match="absent.mcap"):
        ss.report(absent)
    with pytest.raises(ValueError, match="must be a path"):
        ss.report(42)


def test_a_truncated_log_says_what_is_missing(tmp_path, demo_log):
    data = open(demo_log, "rb").read()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    report = ss.report(cut)
    missing = " | ".join(report.missing)
    assert report.missing[0].startswith("truncated: its last whole tick is at t = "), missing
    assert "no shutdown event" in missing
    assert "What is missing" in report.html
    assert report.events[-1]["kind"] != "shutdown"


def test_a_replay_beside_its_log(tmp_path, standstilld, demo_log):
    replayed = tmp_path / "replay.mcap"
    done = subprocess.run([standstilld, "replay", demo_log, "--out", str(replayed)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    report = ss.report(demo_log, compare=replayed)
    for name in TIME_FIGURES:
        svg = report.figures[name]
        assert 'class="series run-0"' in svg and 'class="series run-1"' in svg, name
        assert "replay.mcap (modes: bottom strip)" in svg, name
    # The replay's commands are the log's, bit for bit: the two voltage traces coincide.
    voltage = report.figures["voltage"]
    traces = re.findall(r'<polyline class="series run-(\d)"[^>]* points="([^"]*)"', voltage)
    by_run = {run: points for run, points in traces}
    assert by_run["0"] == by_run["1"]
    assert {e["run"] for e in report.events} == {0, 1}
    assert len(report.timing) == 2


def _dump_dom(chromium, tmp_path, page, fragment=""):
    done = run_chromium(chromium, tmp_path, "--virtual-time-budget=3000", "--dump-dom",
                        page.as_uri() + fragment)
    return done.stdout


def test_chromium_loads_the_page_without_script_errors(chromium, tmp_path, page, demo_log):
    report = ss.report(demo_log)
    mode = next(e for e in report.events if e["kind"] == "mode")
    dom = _dump_dom(chromium, tmp_path, page, "#" + mode["id"])
    root = re.search(r"<html[^>]*>", dom).group(0)
    assert 'data-ready="1"' in root, root
    assert "data-errors" not in root, root
    for name in TIME_FIGURES + HISTOGRAMS:
        assert f'data-figure="{name}"' in dom, name
    # Opened at an event, the page's script marked it in every time figure: a cursor
    # line each, the event's markers and its row highlighted.
    assert f'data-cursor="{mode["id"]}"' in root
    cursors = re.findall(r'<line class="cursor" data-event="([^"]+)"', dom)
    assert cursors == [mode["id"]] * len(TIME_FIGURES)
    active_markers = re.findall(
        rf'<line class="event-marker[^"]*active" data-event="{mode["id"]}"', dom)
    assert len(active_markers) == len(TIME_FIGURES)
    assert re.search(rf'<tr id="{mode["id"]}"[^>]*class="active"', dom)


def test_chromium_screenshot_is_not_blank(chromium, tmp_path, page):
    if os.environ.get("STANDSTILL_UPDATE_SCREENSHOT") == "1":
        shot = REPO / "docs" / "report-demo.png"
    else:
        shot = tmp_path / "report-demo.png"
    run_chromium(chromium, tmp_path, f"--window-size={WINDOW[0]},{WINDOW[1]}",
                 f"--screenshot={shot}", page.as_uri())
    assert shot.stat().st_size > 20_000
    pixels = matplotlib.image.imread(shot)
    assert pixels.shape[:2] == (WINDOW[1], WINDOW[0])
    rgb = pixels[..., :3].reshape(-1, 3)
    colours = np.unique(np.round(rgb * 255).astype(np.uint8), axis=0)
    # Text, traces, shading and limits: far more than a blank or one-colour page.
    assert len(colours) > 50, len(colours)
    # Mostly the white page, but not only.
    white = np.all(rgb > 0.98, axis=1).mean()
    assert 0.2 < white < 0.98, white


def test_a_figure_stands_on_its_own(chromium, tmp_path, demo_log):
    """A figure taken out of the page (a notebook's ``SVG(report.figures[...])``) is
    well-formed SVG that carries its own style: drawn alone it looks as in the page."""
    report = ss.report(demo_log)
    for name, svg in report.figures.items():
        root = ElementTree.fromstring(svg)
        assert root.tag == "{http://www.w3.org/2000/svg}svg", name
    roll = tmp_path / "roll.svg"
    roll.write_text(report.figures["roll"], encoding="utf-8")
    shot = tmp_path / "roll.png"
    run_chromium(chromium, tmp_path, "--window-size=1100,210", f"--screenshot={shot}",
                 roll.as_uri())
    rgb = matplotlib.image.imread(shot)[..., :3].reshape(-1, 3)
    # Unstyled, the trace would be a black-filled polygon and the bands black.
    dark = np.all(rgb < 0.2, axis=1).mean()
    assert dark < 0.03, dark
    # Styled, the trace is blue: a thin line, nearly flat once the bicycle stands still
    # (0.095 % of the pixels on a quiet raw-sensor demo), never none.
    blue = ((rgb[:, 2] > 0.6) & (rgb[:, 0] < 0.3)).mean()
    assert blue > 0.0003, blue
