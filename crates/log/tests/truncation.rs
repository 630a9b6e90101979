//! A log cut short, as a killed daemon leaves it, reads up to its last whole chunk.
//!
//! The oracle for "how much should be recovered" is the mcap crate's own index of the
//! complete file: at a cut at byte `c`, exactly the messages of the chunks that end at
//! or before `c` must come back, bit for bit, and nothing else.

mod common;

use common::pattern::{self, tick_record};
use standstill_log::{
    CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_LOG, CHANNEL_SCENE, CHANNEL_SENSOR, CHANNEL_STATS,
    CHANNEL_TIMING, LogContents, LogWriter, WriterOptions, read_log, read_log_bytes,
};

/// A column's name and the pattern's value of it at tick `i`.
type FloatColumn = (&'static str, fn(u64) -> f64);
/// As [`FloatColumn`], for an integer column.
type IntegerColumn = (&'static str, fn(u64) -> u64);

/// Checks that every recovered column is a prefix of the pattern, exact to the bit.
fn assert_exact_prefix(log: &LogContents, n: u64, context: &str) {
    // A log with messages has its clock anchor: the metadata record precedes the first
    // chunk of messages.
    let offset = match log.clock_offset_ns {
        Some(offset) => offset,
        None => {
            assert_eq!(
                log.recovery.messages, 0,
                "{context}: messages but no anchor"
            );
            0
        }
    };
    let wall = |monotonic: u64| monotonic.saturating_add_signed(offset);
    for (topic, columns) in &log.channels {
        let k = columns.len() as u64;
        if topic == "/raw" || topic == "/estimate" || topic == "/raw_samples" {
            // Raw mode only: the pattern has none.
            assert_eq!(k, 0, "{context}: {topic}");
            continue;
        }
        if topic == CHANNEL_STATS {
            assert!(
                k <= n / pattern::STATS_EVERY,
                "{context}: {k} stats records"
            );
            let want: Vec<u64> = (0..k)
                .map(|j| wall(pattern::stats_record(j).window_end_ns))
                .collect();
            assert_eq!(columns.log_time_ns, want, "{context}: /stats log time");
            let want: Vec<u64> = (0..k)
                .map(|j| pattern::stats_record(j).controller.max_ns)
                .collect();
            assert_eq!(
                columns.integers["controller_max_ns"], want,
                "{context}: /stats.controller_max_ns"
            );
            continue;
        }
        assert!(k <= n, "{context}: {topic} has {k} > {n} messages");
        for (i, log_time) in columns.log_time_ns.iter().enumerate() {
            let r = tick_record(i as u64);
            assert_eq!(
                *log_time,
                wall(r.timing.deadline_ns),
                "{context}: {topic} log time {i}"
            );
        }
        // One f64 and one integer field per channel cover the decoding path; the
        // round-trip test checks every field.
        let (float, integer): (Option<FloatColumn>, IntegerColumn) = match topic.as_str() {
            CHANNEL_SENSOR => (
                Some(("roll_rad", |i| tick_record(i).sensor.roll_rad)),
                ("stamp_ns", |i| tick_record(i).sensor.stamp_ns),
            ),
            CHANNEL_COMMAND => (
                Some(("voltage_v", |i| tick_record(i).command.voltage_v)),
                ("seq", |i| tick_record(i).command.seq),
            ),
            CHANNEL_CONTROLLER => (
                Some(("motor_torque_n_m", |i| tick_record(i).controller.state[4])),
                ("tick", |i| tick_record(i).controller.tick),
            ),
            CHANNEL_TIMING => (
                None,
                ("dropped_records", |i| tick_record(i).timing.dropped_records),
            ),
            other => panic!("{context}: unexpected channel {other}"),
        };
        if let Some((name, expected)) = float {
            let got: Vec<u64> = columns.fields[name].iter().map(|v| v.to_bits()).collect();
            let want: Vec<u64> = (0..k).map(|i| expected(i).to_bits()).collect();
            assert_eq!(got, want, "{context}: {topic}.{name}");
        }
        let (name, expected) = integer;
        let want: Vec<u64> = (0..k).map(expected).collect();
        assert_eq!(columns.integers[name], want, "{context}: {topic}.{name}");
    }
    let events = pattern::events(n);
    assert!(
        log.events.len() <= events.len(),
        "{context}: too many events"
    );
    for (read, (after, kind, detail)) in log.events.iter().zip(&events) {
        assert_eq!(read.stamp_ns, pattern::event_stamp_ns(*after), "{context}");
        assert_eq!(read.kind, *kind, "{context}");
        let parsed: serde_json::Value = serde_json::from_str(&read.json).expect("event json");
        assert_eq!(&parsed, detail, "{context}");
    }
}

/// (end offset, messages) of every chunk of a complete file, from its summary; only
/// the messages `read_log` decodes count (not Foxglove's `/scene` and `/log`).
fn chunk_ends(bytes: &[u8]) -> Vec<(u64, u64)> {
    let summary = mcap::Summary::read(bytes)
        .expect("summary of the complete file")
        .expect("the complete file has a summary");
    let mut ends: Vec<(u64, u64)> = summary
        .chunk_indexes
        .iter()
        .map(|index| {
            let messages = summary
                .stream_chunk(bytes, index)
                .expect("chunk")
                .filter(|m| {
                    m.as_ref().is_ok_and(|m| {
                        ![CHANNEL_SCENE, CHANNEL_LOG].contains(&m.channel.topic.as_str())
                    })
                })
                .count() as u64;
            (index.chunk_start_offset + index.chunk_length, messages)
        })
        .collect();
    ends.sort_unstable();
    ends
}

#[test]
fn a_log_cut_anywhere_reads_up_to_its_last_whole_chunk() {
    let n = 1_000;
    let dir = common::scratch_dir("truncate");
    let full_path = dir.join("full.mcap");
    // Anchored and drawn, as the daemon writes: the scene's and the log lines'
    // messages share the chunks (and so the cuts) with the rest.
    let options = WriterOptions {
        chunk_size_bytes: 1024,
        clock: Some(pattern::clock()),
        scene: Some(pattern::scene()),
        ..WriterOptions::default()
    };
    let mut writer = LogWriter::create(&full_path, &options).expect("create");
    pattern::write_pattern(&mut writer, n).expect("write");
    writer.finish().expect("finish");
    let bytes = std::fs::read(&full_path).expect("read full");
    let ends = chunk_ends(&bytes);
    assert!(ends.len() > 100, "small chunks: {} of them", ends.len());
    eprintln!("{} bytes in {} chunks", bytes.len(), ends.len());
    let total_messages: u64 = ends.iter().map(|e| e.1).sum();
    assert_eq!(
        total_messages,
        4 * n + n / pattern::STATS_EVERY + pattern::events(n).len() as u64
    );

    // Every KiB, plus the edges: inside the magic, at and around record boundaries
    // near the start and the end, in the summary, just before the closing magic.
    let len = bytes.len();
    let mut cuts: Vec<usize> = (0..len).step_by(1024).collect();
    cuts.extend(0..40);
    cuts.extend((1..200).map(|back| len - back));
    // Around the end of every 5th chunk (all of them would make the test slow).
    cuts.extend(ends.iter().step_by(5).flat_map(|(end, _)| {
        let end = *end as usize;
        [end - 1, end, end + 1]
    }));
    cuts.sort_unstable();
    cuts.dedup();

    let cut_path = dir.join("cut.mcap");
    let mut previous_messages = 0;
    for (k, &cut) in cuts.iter().enumerate() {
        std::fs::write(&cut_path, &bytes[..cut]).expect("write cut");
        let log = read_log(&cut_path).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        let context = format!("cut at {cut} of {len}");
        if k % 4 == 0 {
            // The in-memory reader is the same reader.
            let from_memory = read_log_bytes(&bytes[..cut], "memory").expect("bytes");
            // Debug text, not `==`: the pattern has NaNs, and NaN != NaN. f64's Debug
            // form round-trips, so equal text is equal values, -0.0 included.
            assert_eq!(format!("{from_memory:?}"), format!("{log:?}"), "{context}");
        }
        let r = &log.recovery;
        assert!(!r.complete, "{context}: {r}");
        assert!(r.stop_reason.is_some(), "{context}");
        assert_eq!(r.bytes_total, cut as u64, "{context}");
        assert!(r.bytes_read <= cut as u64, "{context}: {r}");

        let whole: Vec<&(u64, u64)> = ends.iter().filter(|(end, _)| *end <= cut as u64).collect();
        let expected: u64 = whole.iter().map(|e| e.1).sum();
        assert_eq!(r.messages, expected, "{context}: {r}");
        if let Some((last_end, _)) = whole.last() {
            assert!(r.bytes_read >= *last_end, "{context}: {r}");
        }
        let counted: u64 =
            log.channels.values().map(|c| c.len() as u64).sum::<u64>() + log.events.len() as u64;
        assert_eq!(counted, r.messages, "{context}");
        assert!(
            r.messages >= previous_messages,
            "{context}: fewer than a shorter cut"
        );
        previous_messages = r.messages;
        assert_exact_prefix(&log, n, &context);
    }
    // The last cuts hold every chunk: everything is recovered though the file is not
    // complete.
    assert_eq!(previous_messages, total_messages);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_writer_that_dies_without_finishing_leaves_its_closed_chunks_readable() {
    // `forget` skips every destructor, as SIGKILL does: the open chunk and the
    // BufWriter's buffer never reach the file, exactly as when the daemon is killed.
    let dir = common::scratch_dir("killed");
    let path = dir.join("killed.mcap");
    let options = WriterOptions {
        clock: Some(pattern::clock()),
        ..WriterOptions::default()
    };
    let mut writer = LogWriter::create(&path, &options).expect("create");
    pattern::write_pattern(&mut writer, 350).expect("write");
    std::mem::forget(writer);

    let log = read_log(&path).expect("read");
    let r = &log.recovery;
    assert!(!r.complete);
    assert_eq!(
        log.clock,
        Some(pattern::clock()),
        "the anchor precedes the chunks"
    );
    // Chunks close 1 s of log time after their first tick: after ticks 100, 201 and
    // 302 (100 Hz). Ticks 0..=302 are on disk, 303..350 were in the open chunk.
    for (topic, columns) in &log.channels {
        // The stats records follow ticks 99, 199 and 299.
        let expected = match topic.as_str() {
            CHANNEL_STATS => 3,
            "/raw" | "/estimate" | "/raw_samples" => 0,
            _ => 303,
        };
        assert_eq!(columns.len(), expected, "{topic}: {r}");
    }
    // The startup event and the mode events of ticks 0, 25, ..., 300.
    assert_eq!(log.events.len(), 1 + 13, "{r}");
    assert_exact_prefix(&log, 350, "killed writer");
    let statement = r.to_string();
    assert!(statement.contains("recovered 1229 messages"), "{statement}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_writer_killed_before_its_first_chunk_leaves_an_empty_readable_log() {
    let dir = common::scratch_dir("killed-early");
    let path = dir.join("early.mcap");
    let mut writer = LogWriter::create(&path, &WriterOptions::default()).expect("create");
    for i in 0..10 {
        writer.write_tick(&tick_record(i)).expect("write");
    }
    std::mem::forget(writer);
    let log = read_log(&path).expect("read");
    assert!(!log.recovery.complete);
    assert_eq!(log.recovery.messages, 0);
    // The channels were declared in the first chunk, written by `create`.
    assert_eq!(log.channels.len(), 8);
    assert!(log.channels.values().all(|c| c.is_empty()));
    std::fs::remove_dir_all(&dir).ok();
}
