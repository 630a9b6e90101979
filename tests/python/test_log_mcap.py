"""The daemon's MCAP log, read by the official Python ``mcap`` reader.

The log under test is written by ``standstill-log``'s ``write_sample_log`` example with
a deterministic pattern that this file recomputes on its own (plain IEEE arithmetic,
the same in Rust and Python), so the values decoded by ``mcap`` + ``mcap-protobuf-support``
from the schema embedded in the file are checked bit for bit against an independent
computation, not against the Rust reader.

The sample is anchored to a fixed wall clock (a ``standstill.clock`` metadata record)
and carries the Foxglove channels ``/scene`` and ``/log``; ``test_foxglove.py`` checks
what they draw.

When ``STANDSTILL_TEST_LOG`` names a log (for example one the daemon's demo wrote), it
is checked too: every message decodes and every tick is on every per-tick channel.

When the ``standstill`` wheel is importable, ``standstill.read_log`` (decoded in Rust)
must agree with the official reader on both logs.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import struct
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

mcap_reader = pytest.importorskip("mcap.reader")
mcap_decoder = pytest.importorskip("mcap.decoder")
mcap_protobuf_decoder = pytest.importorskip("mcap_protobuf.decoder")

REPO = Path(__file__).resolve().parents[2]
SAMPLE_TICKS = 600

BASE_NS = 1_000_000_000_000
PERIOD_NS = 10_000_000
# The pattern's wall-clock anchor: both clocks read 5 s before tick 0, at
# 2025-12-09T00:00:00Z. Every MCAP log and publish time is its monotonic time plus
# OFFSET_NS; the messages' own stamps stay monotonic.
WALL_CLOCK_START_UNIX_NS = 1_765_238_400_000_000_000
WALL_CLOCK_START_MONOTONIC_NS = BASE_NS - 5_000_000_000
OFFSET_NS = WALL_CLOCK_START_UNIX_NS - WALL_CLOCK_START_MONOTONIC_NS
FOXGLOVE = {"/scene": "foxglove.SceneUpdate", "/log": "foxglove.Log"}
U32_MAX = 2**32 - 1
U64_MAX = 2**64 - 1

PER_TICK = {
    "/sensor": "standstill.log.SensorSample",
    "/command": "standstill.log.MotorCommand",
    "/controller": "standstill.log.ControllerState",
    "/timing": "standstill.log.Timing",
}


# --- the pattern, recomputed independently of the Rust code ------------------------


def _special(i: int) -> float | None:
    return {
        3: -0.0,
        5: sys.float_info.max,
        6: 5e-324,
        7: math.inf,
        8: -math.inf,
        9: math.nan,
    }.get(i % 50)


def expected_tick(i: int) -> dict[str, dict[str, float | int]]:
    """Tick ``i`` of the pattern, per channel and protobuf field."""
    x = float(i)
    mpc_ns = 150_000 + (i % 17) * 1_000 if i % 4 == 1 else 0
    deadline = BASE_NS + i * PERIOD_NS
    special = _special(i)
    return {
        "/sensor": {
            "seq": i + 1_000,
            "stamp_ns": deadline - 250_000 + (i % 13) * 1_000,
            "roll_rad": special if special is not None else 0.001 * x - 0.25,
            "roll_rate_rad_s": x / 3.0 - 7.5,
            "pendulum_angle_rad": -x * 0.0625,
            "pendulum_rate_rad_s": (x + 0.5) / 7.0,
            "motor_current_a": 1.0 / (x + 1.0),
            "status_flags": U32_MAX if i % 17 == 0 else i % 4,
        },
        "/command": {
            "seq": i,
            "stamp_ns": deadline + 40_000 + (i % 5) * 100,
            "voltage_v": 12.0 - x / 11.0,
            "mode": i % 2,
        },
        "/controller": {
            "tick": i,
            "roll_rad": x * 0.5 - 3.0,
            "roll_rate_rad_s": x / 5.0,
            "pendulum_angle_rad": -x / 9.0,
            "pendulum_rate_rad_s": x * 1e-3,
            "motor_torque_n_m": x / 3.0 * 1e-3,
            "voltage_unsaturated_v": -(x * x) / 9.0,
            "mode": i % 3,
            "sample_age_ticks": i % 4,
            # An arm request and its result on a few ticks, 0 (absent) elsewhere.
            "request": (1 + i % 2) if i % 7 == 3 else 0,
            "request_result": (1 + i % 6) if i % 7 == 3 else 0,
            "seq_regressions": U64_MAX if i % 50 == 48 else i // 30,
            # The acting law and the MPC's proposal.
            "law": i % 6,
            "proposal": i % 4,
            "proposed_voltage_v": 7.5 - x / 13.0 if i % 4 == 1 else 0.0,
        },
        "/timing": {
            "tick": i,
            "deadline_ns": deadline,
            "wake_latency_ns": 20_000 + (i * 7_919) % 50_000,
            "compute_ns": 3_000 + (i * 104_729) % 9_000,
            "missed_ticks": 1 if i % 10 == 9 else 0,
            "dropped_records": U64_MAX if i % 50 == 49 else i // 100,
            "ipc_ns": 1_500 + (i * 613) % 4_000,
            "controller_ns": U64_MAX if i % 50 == 47 else 40 + i % 23,
            "sample_age_ns": (i % 11) * 90_000,
            "mpc_ns": mpc_ns,
            "command_latency_ns": U64_MAX if i % 50 == 46 else mpc_ns + 30_000 + i % 29,
        },
    }


STATS_EVERY = 100
FIGURES = ("wake_latency", "ipc", "controller", "sample_age")


def expected_stats(k: int) -> dict[str, object]:
    """The ``/stats`` record written after tick ``(k + 1) * STATS_EVERY - 1``."""
    first = k * STATS_EVERY
    last = first + STATS_EVERY - 1

    def figure(f: int) -> dict[str, int]:
        p50 = 1_000 * (f + 1) + k
        return {
            "count": STATS_EVERY - f,
            "p50_ns": p50,
            "p99_ns": 10 * p50,
            "p999_ns": 20 * p50,
            "max_ns": U64_MAX if k % 5 == 4 else 30 * p50,
        }

    record: dict[str, object] = {
        "window_start_ns": BASE_NS + first * PERIOD_NS,
        "window_end_ns": BASE_NS + last * PERIOD_NS,
        "ticks": STATS_EVERY,
        "missed_ticks": k % 3,
        "dropped_records": k,
        "loop_allocations": k if k % 2 == 0 else 0,
        "send_allocations": 2 * STATS_EVERY + k,
    }
    for f, name in enumerate(FIGURES):
        record[name] = figure(f)
    return record


def expected_events(n: int) -> list[tuple[int, str, object]]:
    """``(stamp_ns, kind, detail)`` of the pattern's events, in order."""

    def stamp(after: int) -> int:
        return BASE_NS + after * PERIOD_NS + 1_000

    events: list[tuple[int, str, object]] = [
        (stamp(0), "startup", {"rate_hz": 100, "gains": [1.5, -2.25, 0.125, 3.0, -0.5]})
    ]
    for i in range(0, n, 25):
        events.append(
            (
                stamp(i),
                "mode",
                {"tick": i, "from": "waiting", "to": "balancing", "reason": f"tick {i}"},
            )
        )
    events.append((stamp(n), "shutdown", {"ticks": n}))
    return events


def same(a: float | int, b: float | int) -> bool:
    """Equal, and for floats equal to the bit (so -0.0 != 0.0 and NaN == NaN)."""
    if isinstance(a, float) or isinstance(b, float):
        return struct.pack("<d", float(a)) == struct.pack("<d", float(b))
    return a == b


# --- reading with the official reader ------------------------------------------------


class JsonDecoderFactory(mcap_decoder.DecoderFactory):
    """Decodes the ``json`` events channel (mcap-protobuf-support decodes only protobuf)."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding != "json":
            return None
        return lambda data: json.loads(data)


def read_official(path: Path):
    """Every message of ``path`` via ``mcap``'s reader and the embedded schemas.

    Returns ``{topic: [(schema, channel, message, decoded), ...]}`` in file log-time order.
    """
    by_topic = defaultdict(list)
    with open(path, "rb") as stream:
        reader = mcap_reader.make_reader(
            stream,
            decoder_factories=[mcap_protobuf_decoder.DecoderFactory(), JsonDecoderFactory()],
        )
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            by_topic[channel.topic].append((schema, channel, message, decoded))
    return by_topic


def proto_fields(decoded) -> dict[str, float | int]:
    return {field.name: getattr(decoded, field.name) for field in decoded.DESCRIPTOR.fields}


@pytest.fixture(scope="module")
def sample_log(tmp_path_factory) -> Path:
    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.skip("cargo is needed to write the sample log")
    path = tmp_path_factory.mktemp("log") / "sample.mcap"
    subprocess.run(
        [
            cargo,
            "run",
            "--quiet",
            "-p",
            "standstill-log",
            "--example",
            "write_sample_log",
            "--",
            str(path),
            str(SAMPLE_TICKS),
        ],
        cwd=REPO,
        check=True,
        timeout=1_200,
    )
    return path


@pytest.fixture(scope="module")
def sample_official(sample_log):
    return read_official(sample_log)


# --- the sample log ------------------------------------------------------------------


def test_schemas_and_encodings_are_what_foxglove_expects(sample_official):
    assert set(sample_official) == set(PER_TICK) | {"/events", "/stats"} | set(FOXGLOVE)
    for topic, schema_name in FOXGLOVE.items():
        schema, channel, _, _ = sample_official[topic][0]
        assert (schema.name, schema.encoding, channel.message_encoding) == (
            schema_name,
            "protobuf",
            "protobuf",
        )
    schema, channel, _, _ = sample_official["/stats"][0]
    assert schema.name == "standstill.log.Stats"
    assert (schema.encoding, channel.message_encoding) == ("protobuf", "protobuf")
    for topic, schema_name in PER_TICK.items():
        schema, channel, _, _ = sample_official[topic][0]
        assert schema.name == schema_name
        assert schema.encoding == "protobuf"
        assert channel.message_encoding == "protobuf"
    schema, channel, _, _ = sample_official["/events"][0]
    assert schema.encoding == "jsonschema"
    assert channel.message_encoding == "json"
    json_schema = json.loads(schema.data)
    assert set(json_schema["required"]) == {"stamp_ns", "kind", "detail"}


def test_official_reader_decodes_every_tick_exactly(sample_official):
    for topic in PER_TICK:
        messages = sample_official[topic]
        assert len(messages) == SAMPLE_TICKS, topic
        for i, (_, _, message, decoded) in enumerate(messages):
            expected = expected_tick(i)
            deadline = expected["/timing"]["deadline_ns"]
            assert message.log_time == deadline + OFFSET_NS, (topic, i)
            assert message.sequence == i, (topic, i)
            publish = {
                "/sensor": expected["/sensor"]["stamp_ns"],
                "/command": expected["/command"]["stamp_ns"],
            }.get(topic, deadline)
            assert message.publish_time == publish + OFFSET_NS, (topic, i)
            got = proto_fields(decoded)
            want = expected[topic]
            assert set(got) == set(want), topic
            for name, value in want.items():
                assert same(got[name], value), (topic, i, name, got[name], value)
                if isinstance(value, float):
                    # Explicit presence: the writer sends every double, -0.0 included.
                    assert decoded.HasField(name), (topic, i, name)


def test_official_reader_decodes_every_stats_record(sample_official):
    messages = sample_official["/stats"]
    assert len(messages) == SAMPLE_TICKS // STATS_EVERY
    for k, (_, _, message, decoded) in enumerate(messages):
        want = expected_stats(k)
        assert message.log_time == want["window_end_ns"] + OFFSET_NS, k
        assert message.sequence == k
        for name, value in want.items():
            if isinstance(value, dict):
                got = getattr(decoded, name)
                assert {f: getattr(got, f) for f in value} == value, (k, name)
            else:
                assert getattr(decoded, name) == value, (k, name)


def test_official_reader_decodes_every_event(sample_official):
    events = [
        (decoded["stamp_ns"], decoded["kind"], decoded["detail"], message.log_time)
        for _, _, message, decoded in sample_official["/events"]
    ]
    expected = expected_events(SAMPLE_TICKS)
    assert [(s, k, d) for s, k, d, _ in events] == expected
    assert all(stamp + OFFSET_NS == log_time for stamp, _, _, log_time in events)
    # Each event is also a Foxglove log line at the same log time.
    lines = [(m.log_time, *d.message.partition(": ")) for _, _, m, d in sample_official["/log"]]
    assert [(t, kind, json.loads(detail)) for t, kind, _, detail in lines] == [
        (s + OFFSET_NS, k, d) for s, k, d in expected
    ]


def test_the_clock_anchor_is_a_metadata_record(sample_log):
    with open(sample_log, "rb") as stream:
        records = [m for m in mcap_reader.make_reader(stream).iter_metadata()]
    assert [m.name for m in records] == ["standstill.clock"]
    assert records[0].metadata == {
        "realtime_minus_monotonic_ns": str(OFFSET_NS),
        "wall_clock_start_unix_ns": str(WALL_CLOCK_START_UNIX_NS),
        "wall_clock_start_monotonic_ns": str(WALL_CLOCK_START_MONOTONIC_NS),
    }


def test_the_file_has_a_summary_with_chunk_indexes(sample_log):
    with open(sample_log, "rb") as stream:
        summary = mcap_reader.make_reader(stream).get_summary()
    assert summary is not None
    # Per tick four messages and the scene (the pattern's 100 Hz is the scene's
    # highest rate); per event its /events message and its /log line.
    assert summary.statistics.message_count == (
        5 * SAMPLE_TICKS + SAMPLE_TICKS // STATS_EVERY + 2 * len(expected_events(SAMPLE_TICKS))
    )
    assert len(summary.chunk_indexes) > 1
    assert {index.compression for index in summary.chunk_indexes} == {"zstd"}


# --- a log given by the environment (the daemon's demo) ------------------------------


@pytest.fixture(scope="module")
def recorded_log() -> Path:
    value = os.environ.get("STANDSTILL_TEST_LOG")
    if not value:
        pytest.skip("STANDSTILL_TEST_LOG is not set")
    path = Path(value)
    if not path.is_file():
        pytest.fail(f"STANDSTILL_TEST_LOG={value} is not a file")
    return path


def test_recorded_log_has_every_tick_on_every_channel(recorded_log):
    by_topic = read_official(recorded_log)
    counts = {topic: len(by_topic.get(topic, [])) for topic in PER_TICK}
    assert len(set(counts.values())) == 1, counts
    assert counts["/timing"] > 0, counts
    timing = [proto_fields(d) for _, _, _, d in by_topic["/timing"]]
    controller = [proto_fields(d) for _, _, _, d in by_topic["/controller"]]
    ticks = [t["tick"] for t in timing]
    assert ticks == [c["tick"] for c in controller]
    # Ticks advance by one plus the ticks skipped by an overrun: none is lost.
    for previous, current in zip(timing, timing[1:]):
        assert current["tick"] == previous["tick"] + 1 + current["missed_ticks"], current
    # The daemon anchors its log to the wall clock: one offset for the whole file.
    with open(recorded_log, "rb") as stream:
        clock = [m for m in mcap_reader.make_reader(stream).iter_metadata()
                 if m.name == "standstill.clock"]
    assert len(clock) == 1
    offset = int(clock[0].metadata["realtime_minus_monotonic_ns"])
    for topic in PER_TICK:
        for (_, _, message, _), t in zip(by_topic[topic], timing):
            assert message.log_time == t["deadline_ns"] + offset, topic
            assert message.sequence == t["tick"] % 2**32, topic
    kinds = [decoded["kind"] for _, _, _, decoded in by_topic.get("/events", [])]
    assert "startup" in kinds, kinds
    # The loop's timing once a second: the windows follow each other and count every
    # tick up to the last full second.
    stats = [d for _, _, _, d in by_topic.get("/stats", [])]
    assert stats, "no /stats record"
    for previous, current in zip(stats, stats[1:]):
        assert current.window_start_ns > previous.window_end_ns
    assert sum(s.ticks for s in stats) <= len(timing)
    assert sum(s.ticks for s in stats) >= len(timing) - 2 * max(s.ticks for s in stats)
    assert all(s.wake_latency.count == s.ticks for s in stats)


# --- the wheel's reader, when it is built ---------------------------------------------


def _wheel_column(log, topic: str, field: str):
    """``field`` of ``topic`` from ``standstill.read_log``'s result, as a numpy array."""
    import numpy as np

    container = getattr(log, "channels", log)
    channel = container[topic]
    for get in (
        lambda: channel[field],
        lambda: channel.fields[field],
        lambda: channel.integers[field],
        lambda: getattr(channel, field),
    ):
        try:
            return np.asarray(get())
        except (KeyError, AttributeError, TypeError, IndexError):
            continue
    raise AssertionError(f"standstill.read_log: no column {topic}.{field}")


def _compare_wheel_with_official(path: Path) -> None:
    standstill = pytest.importorskip("standstill")
    if not hasattr(standstill, "read_log"):
        pytest.skip("the standstill wheel has no read_log yet")
    import numpy as np

    official = read_official(path)
    log = standstill.read_log(str(path))
    with open(path, "rb") as stream:
        clock = [m for m in mcap_reader.make_reader(stream).iter_metadata()
                 if m.name == "standstill.clock"]
    assert log.clock_offset_ns == int(clock[0].metadata["realtime_minus_monotonic_ns"])
    for topic in PER_TICK:
        decoded = [proto_fields(d) for _, _, _, d in official[topic]]
        log_time = np.array([m.log_time for _, _, m, _ in official[topic]], dtype=np.uint64)
        assert np.array_equal(_wheel_column(log, topic, "log_time_ns"), log_time), topic
        for name in decoded[0] if decoded else []:
            column = _wheel_column(log, topic, name)
            assert column.shape == (len(decoded),), (topic, name)
            values = [d[name] for d in decoded]
            if isinstance(values[0], float):
                assert column.dtype == np.float64, (topic, name)
                want = np.array(values, dtype=np.float64)
                assert np.array_equal(column.view(np.uint64), want.view(np.uint64)), (
                    topic,
                    name,
                )
            else:
                assert np.array_equal(column.astype(np.uint64), np.array(values, np.uint64)), (
                    topic,
                    name,
                )
    # /stats: the wheel flattens each figure's percentiles into `<figure>_<field>`.
    stats = [d for _, _, _, d in official.get("/stats", [])]
    scalars = ("window_start_ns", "window_end_ns", "ticks", "missed_ticks", "loop_allocations")
    for name in scalars + ("send_allocations",):
        want = np.array([getattr(d, name) for d in stats], np.uint64)
        assert np.array_equal(_wheel_column(log, "/stats", name).astype(np.uint64), want), name
    for figure in FIGURES:
        for field in ("count", "p50_ns", "p99_ns", "p999_ns", "max_ns"):
            want = np.array([getattr(getattr(d, figure), field) for d in stats], np.uint64)
            column = _wheel_column(log, "/stats", f"{figure}_{field}").astype(np.uint64)
            assert np.array_equal(column, want), (figure, field)


def test_wheel_reader_agrees_with_official_reader_on_the_sample(sample_log):
    _compare_wheel_with_official(sample_log)


def test_wheel_reader_agrees_with_official_reader_on_the_recorded_log(recorded_log):
    _compare_wheel_with_official(recorded_log)
