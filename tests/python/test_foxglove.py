"""What Foxglove draws of a daemon log, read with the official Python ``mcap`` reader.

The log is the demo log ``scripts/test`` makes (``$STANDSTILL_TEST_LOG``) or, without
it, a 6 s demo run here. ``mcap`` + ``mcap-protobuf-support`` decode ``/scene``
(``foxglove.SceneUpdate``) and ``/log`` (``foxglove.Log``) from the schemas in the file,
and the checks recompute the drawing on their own from the preset the start-up event
records and the angles ``/controller`` logged at the same log time:

- the frame is rolled by the logged roll about the ground line (x), its top where the
  roll puts it; the pendulum's bob is where the model has it (lateral: in the frame's
  own plane; vertical: in the roll plane), to 1e-9 m;
- every event has its ``/log`` line, at the same log time, with its level;
- the log times are wall-clock: within a day of the start-up event's
  ``wall_clock_start.unix_ns``, and exactly the ``/timing`` deadlines plus the
  ``standstill.clock`` metadata record's constant.

``docs/foxglove-layout.json`` is checked too: valid JSON whose panels name only topics
(and fields) the log has.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest

mcap_reader = pytest.importorskip("mcap.reader")
mcap_protobuf_decoder = pytest.importorskip("mcap_protobuf.decoder")

REPO = Path(__file__).resolve().parents[2]
LAYOUT = REPO / "docs" / "foxglove-layout.json"
DAY_NS = 86_400 * 10**9
# foxglove.Log levels (the schema's enum): INFO, WARNING, ERROR.
INFO, WARNING, ERROR = 2, 3, 4


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory, standstilld) -> Path:
    recorded = os.environ.get("STANDSTILL_TEST_LOG")
    if recorded:
        path = Path(recorded)
        if not path.is_file():
            pytest.fail(f"STANDSTILL_TEST_LOG={recorded} is not a file")
        return path
    path = tmp_path_factory.mktemp("foxglove") / "demo.mcap"
    done = subprocess.run([standstilld, "demo", "--duration", "6", "--log", str(path)],
                          capture_output=True, text=True, timeout=120)
    # The log is what is checked, whether or not this run balanced.
    assert path.is_file(), done.stdout + done.stderr
    return path


class _Json:
    """Decodes the json ``/events`` channel (mcap-protobuf-support decodes protobuf only)."""

    @staticmethod
    def decoder_for(message_encoding, schema):
        return (lambda data: json.loads(data)) if message_encoding == "json" else None


@pytest.fixture(scope="module")
def official(demo_log):
    """``{topic: [(schema, channel, message, decoded)]}`` and the metadata records."""
    by_topic = defaultdict(list)
    with open(demo_log, "rb") as stream:
        reader = mcap_reader.make_reader(
            stream, decoder_factories=[mcap_protobuf_decoder.DecoderFactory(), _Json()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            by_topic[channel.topic].append((schema, channel, message, decoded))
    with open(demo_log, "rb") as stream:
        metadata = {m.name: m.metadata for m in mcap_reader.make_reader(stream).iter_metadata()}
    return by_topic, metadata


def _startup(by_topic):
    events = [d for _, _, _, d in by_topic["/events"]]
    assert events and events[0]["kind"] == "startup", [e["kind"] for e in events]
    return events[0]["detail"]


def _rolled(roll: float, p: tuple[float, float, float]) -> tuple[float, float, float]:
    """A point in the frame's axes, rolled about x (right-hand rule) into the scene."""
    x, y, z = p
    s, c = math.sin(roll), math.cos(roll)
    return (x, c * y - s * z, s * y + c * z)


def _bob(bike: dict, roll: float, angle: float) -> tuple[float, float, float]:
    """The pendulum's centre of mass as the model has it (see the module docstring)."""
    h, length = bike["pendulum_hinge_height_m"], bike["pendulum_length_m"]
    if bike["kind"] == "lateral":
        # Swinging in the frame's own plane: its lateral arm L sin n is what the roll
        # tilts (the model's potential energy m g L sin n sin roll).
        in_frame = (-length * math.cos(angle), length * math.sin(angle), h)
    else:
        # In the roll plane, at the angle from the frame's up axis, leaning with the roll.
        in_frame = (0.0, -length * math.sin(angle), h + length * math.cos(angle))
    return _rolled(roll, in_frame)


def _vec(v) -> tuple[float, float, float]:
    return (v.x, v.y, v.z)


def test_scene_and_log_use_foxglove_schemas(official):
    by_topic, _ = official
    for topic, name in (("/scene", "foxglove.SceneUpdate"), ("/log", "foxglove.Log")):
        assert by_topic[topic], f"no {topic} message"
        schema, channel, _, _ = by_topic[topic][0]
        assert (schema.name, schema.encoding, channel.message_encoding) == (
            name, "protobuf", "protobuf")


def test_the_scene_follows_the_logged_angles(official):
    by_topic, _ = official
    bike = _startup(by_topic)["preset"]["bike"]
    controller = {m.log_time: d for _, _, m, d in by_topic["/controller"]}
    scenes = by_topic["/scene"]
    # The demo runs at 100 Hz: a scene every tick.
    assert len(scenes) == len(controller)
    for _, _, message, update in scenes:
        state = controller[message.log_time]
        roll, angle = state.roll_rad, state.pendulum_angle_rad
        (entity,) = update.entities
        assert (entity.id, entity.frame_id) == ("bicycle", "world")
        stamp = entity.timestamp.seconds * 10**9 + entity.timestamp.nanos
        assert stamp == message.log_time

        frame = entity.cubes[0]
        q = frame.pose.orientation
        assert abs(q.x - math.sin(roll / 2)) < 1e-9 and abs(q.w - math.cos(roll / 2)) < 1e-9
        assert (q.y, q.z) == (0.0, 0.0)
        # The cube stands on the ground line: its centre is half its top.
        height = frame.size.z
        top = _rolled(roll, (0.0, 0.0, height))
        centre = _vec(frame.pose.position)
        assert all(abs(2 * c - t) < 1e-9 for c, t in zip(centre, top)), (centre, top)

        bob = _vec(entity.spheres[1].pose.position)
        want = _bob(bike, roll, angle)
        assert all(abs(b - w) < 1e-9 for b, w in zip(bob, want)), (bob, want, roll, angle)
        # The rod runs from the hinge on the frame to the bob.
        hinge = _rolled(roll, (0.0, 0.0, bike["pendulum_hinge_height_m"]))
        rod = [_vec(p) for p in entity.lines[0].points]
        assert all(abs(a - b) < 1e-9 for a, b in zip(rod[0] + rod[1], hinge + want))
        com = _rolled(roll, (0.0, 0.0, bike["bike_com_height_m"]))
        assert all(abs(a - b) < 1e-9 for a, b in zip(_vec(entity.spheres[0].pose.position), com))


def test_every_event_has_its_log_line(official):
    by_topic, _ = official
    events = [(m.log_time, d) for _, _, m, d in by_topic["/events"]]
    lines = [(m.log_time, d) for _, _, m, d in by_topic["/log"]]
    assert len(lines) == len(events) >= 2
    for (event_time, event), (line_time, line) in zip(events, lines):
        assert line_time == event_time
        assert line.timestamp.seconds * 10**9 + line.timestamp.nanos == line_time
        assert line.name == "standstilld"
        kind, _, detail = line.message.partition(": ")
        assert kind == event["kind"]
        assert json.loads(detail) == event["detail"]
        if kind == "fault":
            level = ERROR
        elif kind == "safe" or (kind == "mode" and event["detail"].get("to") == "safe"):
            level = WARNING
        else:
            level = INFO
        assert line.level == level, (kind, event["detail"])


def test_log_times_are_wall_clock_by_one_constant(official):
    by_topic, metadata = official
    clock = metadata["standstill.clock"]
    offset = int(clock["realtime_minus_monotonic_ns"])
    start = _startup(by_topic)["wall_clock_start"]
    # The anchor is the start-up event's own reading of both clocks.
    assert offset == start["unix_ns"] - start["monotonic_ns"]
    assert int(clock["wall_clock_start_unix_ns"]) == start["unix_ns"]
    assert int(clock["wall_clock_start_monotonic_ns"]) == start["monotonic_ns"]
    timing = by_topic["/timing"]
    assert timing
    for _, _, message, decoded in timing:
        assert message.log_time - decoded.deadline_ns == offset
        assert abs(message.log_time - start["unix_ns"]) < DAY_NS
    for topic in ("/sensor", "/command", "/controller", "/scene", "/log", "/events", "/stats"):
        for _, _, message, _ in by_topic[topic]:
            assert abs(message.log_time - start["unix_ns"]) < DAY_NS, topic
    # The events' own stamps stay monotonic.
    for _, _, message, decoded in by_topic["/events"]:
        assert message.log_time == decoded["stamp_ns"] + offset


def _panels(node):
    """The panel ids of a layout tree."""
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def test_the_layout_names_only_what_the_log_has(official):
    by_topic, _ = official
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    panels = layout["configById"]
    assert sorted(_panels(layout["layout"])) == sorted(panels)
    kinds = {panel_id.split("!")[0] for panel_id in panels}
    assert {"3D", "Plot", "RosOut"} <= kinds, kinds
    named = []
    for panel_id, config in panels.items():
        kind = panel_id.split("!")[0]
        if kind == "3D":
            named += [(topic, None) for topic in config["topics"]]
            assert config["followTf"] == "world"
        elif kind == "Plot":
            for path in config["paths"]:
                topic, _, field = path["value"].partition(".")
                named.append((topic, field))
        elif kind == "RosOut":
            named.append((config["topicToRender"], None))
    assert {t for t, _ in named} >= {"/scene", "/log", "/controller", "/command"}
    for topic, field in named:
        assert by_topic.get(topic), f"the layout names {topic}, which the log lacks"
        if field:
            decoded = by_topic[topic][0][3]
            assert field in {f.name for f in decoded.DESCRIPTOR.fields}, (topic, field)
    plotted = {f for t, f in named if f}
    assert {"roll_rad", "pendulum_angle_rad", "voltage_v"} <= plotted


def test_the_wheel_reads_the_anchor(demo_log, official):
    standstill = pytest.importorskip("standstill")
    _, metadata = official
    log = standstill.read_log(demo_log)
    offset = int(metadata["standstill.clock"]["realtime_minus_monotonic_ns"])
    assert log.clock_offset_ns == offset
    deadlines = log["/timing"]["deadline_ns"]
    times = log["/timing"]["log_time_ns"]
    assert len(times) and all(int(t) - int(d) == offset for t, d in zip(times, deadlines))
