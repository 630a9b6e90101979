"""read_log on a log the daemon's demo wrote, against the official mcap reader."""

import subprocess

import numpy as np
import pytest

import standstill as ss

mcap_reader = pytest.importorskip("mcap.reader")
mcap_protobuf_decoder = pytest.importorskip("mcap_protobuf.decoder")

PER_TICK = ["/sensor", "/command", "/controller", "/timing"]


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory, standstilld):
    path = tmp_path_factory.mktemp("demo") / "demo.mcap"
    done = subprocess.run([standstilld, "demo", "--duration", "6", "--log", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return path


def _official(path):
    by_topic = {t: [] for t in PER_TICK + ["/stats", "/raw", "/estimate", "/raw_samples"]}
    with open(path, "rb") as stream:
        reader = mcap_reader.make_reader(
            stream, decoder_factories=[mcap_protobuf_decoder.DecoderFactory()])
        topics = PER_TICK + ["/stats", "/raw", "/estimate", "/raw_samples"]
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=topics):
            by_topic[channel.topic].append((message.log_time, decoded))
    return by_topic


def test_every_tick_is_present_and_equal_to_the_official_reader(demo_log):
    log = ss.read_log(demo_log)
    assert log.recovery["complete"] and "complete log" in log.summary
    official = _official(demo_log)
    ticks = log["/controller"]["tick"]
    # 6 s (and the 3 s hold) at the demo's 100 Hz: every tick from the first, none missing or repeated.
    assert len(ticks) >= 190
    np.testing.assert_array_equal(ticks, np.arange(ticks[0], ticks[0] + len(ticks)))
    np.testing.assert_array_equal(log["/timing"]["tick"], ticks)
    # The log times are the deadlines on the wall clock, by the file's one offset.
    offset = log.clock_offset_ns
    assert isinstance(offset, int) and offset > 0
    np.testing.assert_array_equal(
        log["/timing"]["log_time_ns"].astype(np.int64) - offset,
        log["/timing"]["deadline_ns"].astype(np.int64))
    total = 0
    for topic in PER_TICK:
        ours = log[topic]
        messages = official[topic]
        assert len(ours["log_time_ns"]) == len(messages) == len(ticks), topic
        np.testing.assert_array_equal(ours["log_time_ns"], [t for t, _ in messages])
        for field in messages[0][1].DESCRIPTOR.fields:
            expected = np.array([getattr(d, field.name) for _, d in messages])
            column = ours[field.name]
            # Bit-equal: the same doubles and integers as the protobuf decoder gives.
            np.testing.assert_array_equal(column, expected, err_msg=f"{topic}.{field.name}")
            assert column.dtype == (np.float64 if expected.dtype.kind == "f" else np.uint64)
        total += len(messages)
    # /stats, one row a second, each figure's percentiles flattened.
    stats = official["/stats"]
    assert len(stats) >= 1
    np.testing.assert_array_equal(log["/stats"]["log_time_ns"], [t for t, _ in stats])
    np.testing.assert_array_equal(log["/stats"]["ticks"], [d.ticks for _, d in stats])
    for figure in ("wake_latency", "ipc", "controller", "sample_age"):
        for field in ("count", "p50_ns", "p99_ns", "p999_ns", "max_ns"):
            np.testing.assert_array_equal(
                log["/stats"][f"{figure}_{field}"],
                [getattr(getattr(d, figure), field) for _, d in stats],
                err_msg=f"{figure}_{field}")
    total += len(stats)
    # The demo balances on raw sensors: the raw samples and the estimates, one a tick.
    for topic in ("/raw", "/estimate"):
        messages = official[topic]
        assert len(messages) == len(ticks), topic
        np.testing.assert_array_equal(log[topic]["log_time_ns"], [t for t, _ in messages])
        for field in messages[0][1].DESCRIPTOR.fields:
            expected = np.array([getattr(d, field.name) for _, d in messages])
            column = log[topic][field.name]
            # The encoder's count is a signed integer in the message and a float64
            # column (exact to 2^53); everything else keeps its kind.
            np.testing.assert_array_equal(column, expected, err_msg=f"{topic}.{field.name}")
        total += len(messages)
    # Every raw sample the estimator was given, at its tick's log time: as many in each
    # tick as the estimate says it used, or more (a sample it dropped as a duplicate).
    samples = official["/raw_samples"]
    assert len(samples) >= log["/estimate"]["samples"].sum() > 5 * len(ticks)
    np.testing.assert_array_equal(log["/raw_samples"]["log_time_ns"], [t for t, _ in samples])
    np.testing.assert_array_equal(log["/raw_samples"]["seq"], [d.seq for _, d in samples])
    assert set(log["/raw_samples"]["log_time_ns"]) <= set(log["/timing"]["log_time_ns"])
    total += len(samples)
    estimate = log["/estimate"]
    assert (estimate["fault"] == 0).all()
    # The estimate is what the step used: /sensor's roll is the estimated roll.
    np.testing.assert_array_equal(log["/sensor"]["roll_rad"], estimate["roll_rad"])
    assert log.recovery["messages"] == total + len(log.events)
    kinds = [e["kind"] for e in log.events]
    assert kinds[0] == "startup" and "shutdown" in kinds


def test_truncated_log_reads_up_to_its_last_whole_chunk(demo_log, tmp_path):
    data = demo_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    log = ss.read_log(cut)
    full = ss.read_log(demo_log)
    assert not log.recovery["complete"]
    assert 0 < log.recovery["bytes_read"] < log.recovery["bytes_total"] == len(data) * 2 // 3
    n = len(log["/controller"]["tick"])
    assert 0 < n < len(full["/controller"]["tick"])
    # What was recovered is a prefix of the whole log, value for value.
    np.testing.assert_array_equal(log["/controller"]["roll_rad"], full["/controller"]["roll_rad"][:n])
    assert "incomplete log" in log.summary


def test_to_pandas(demo_log):
    pandas = pytest.importorskip("pandas")
    log = ss.read_log(demo_log)
    frames = log.to_pandas()
    assert set(frames) == set(log.keys())
    df = log.to_pandas("/controller")
    assert isinstance(df, pandas.DataFrame) and df.index.name == "log_time_ns"
    np.testing.assert_array_equal(df["roll_rad"].to_numpy(), log["/controller"]["roll_rad"])
    with pytest.raises(KeyError, match="no channel"):
        log["/nope"]
