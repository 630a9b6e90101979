//! What survives: a log is never overwritten, a closed chunk is in the file before the
//! writer is finished, and a file that cannot be written gives errors, not panics.

mod common;

use common::pattern::{PERIOD_NS, tick_record};
use standstill_log::{FsyncPolicy, LogError, LogWriter, WriterOptions, read_log, read_log_bytes};

#[test]
fn an_existing_file_is_refused_and_left_as_it_was() {
    let dir = common::scratch_dir("exists");
    let path = dir.join("old.mcap");
    std::fs::write(&path, b"the log of the run that crashed").expect("write");
    match LogWriter::create(&path, &WriterOptions::default()) {
        Err(e @ LogError::AlreadyExists { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("old.mcap") && text.contains("never overwritten"),
                "{text}"
            );
        }
        other => panic!("expected AlreadyExists, got {other:?}"),
    }
    assert_eq!(
        std::fs::read(&path).expect("read"),
        b"the log of the run that crashed"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Every closed chunk is in the file while the writer still runs, under both policies:
/// a reader of the unfinished file recovers exactly the ticks of the closed chunks.
#[test]
fn closed_chunks_are_in_the_file_before_finish() {
    for (name, fsync) in [("chunk", FsyncPolicy::Chunk), ("never", FsyncPolicy::Never)] {
        let dir = common::scratch_dir(&format!("through-{name}"));
        let path = dir.join("log.mcap");
        let options = WriterOptions {
            fsync,
            ..WriterOptions::default()
        };
        let mut writer = LogWriter::create(&path, &options).expect("create");
        // The ticks are PERIOD_NS apart; a chunk closes after the first tick that is at
        // least 1 s (the default bound) after the chunk's first tick.
        let per_chunk = 1_000_000_000_u64.div_ceil(PERIOD_NS) + 1;
        let n = 2 * per_chunk + per_chunk / 2;
        let mut closed_after = Vec::new();
        for i in 0..n {
            writer.write_tick(&tick_record(i)).expect("write");
            closed_after.push(writer.chunks_closed());
        }
        assert_eq!(writer.chunks_closed(), 2, "{name}");
        // The file on disk holds what the writer says it flushed (and the header of the
        // chunk just opened, which mcap writes straight through).
        let bytes = std::fs::read(&path).expect("read the unfinished file");
        let flushed = usize::try_from(writer.bytes_flushed()).expect("small");
        assert!(
            bytes.len() >= flushed,
            "{name}: {} < {flushed}",
            bytes.len()
        );
        let expected: Vec<u64> = (0..2 * per_chunk).collect();
        for (what, data) in [("file", &bytes[..]), ("flushed prefix", &bytes[..flushed])] {
            let log = read_log_bytes(data, what).expect("read");
            assert!(!log.recovery.complete);
            let ticks = &log.channels["/timing"].integers["tick"];
            assert_eq!(
                ticks, &expected,
                "{name}, {what}: the ticks of the closed chunks"
            );
        }
        // The chunk closed in the tick the bound was reached, not later.
        assert_eq!(closed_after[per_chunk as usize - 2], 0);
        assert_eq!(closed_after[per_chunk as usize - 1], 1);
        writer.finish().expect("finish");
        assert!(read_log(&path).expect("read").recovery.complete);
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[test]
fn chunks_close_on_size_and_are_flushed_too() {
    let dir = common::scratch_dir("through-size");
    let path = dir.join("log.mcap");
    let options = WriterOptions {
        chunk_size_bytes: 4096,
        max_chunk_duration_ns: None,
        ..WriterOptions::default()
    };
    let mut writer = LogWriter::create(&path, &options).expect("create");
    for i in 0..500 {
        writer.write_tick(&tick_record(i)).expect("write");
    }
    let closed = writer.chunks_closed();
    assert!(closed >= 5, "{closed} chunks for 500 ticks of 4 KiB chunks");
    let log = read_log(&path).expect("read");
    let recovered = log.channels["/timing"].len() as u64;
    assert_eq!(
        log.recovery.chunks,
        closed + 1,
        "the schema chunk and the closed ones"
    );
    assert!(recovered > 0 && recovered < 500, "{recovered}");
    assert!(std::fs::metadata(&path).expect("stat").len() >= writer.bytes_flushed());
    writer.finish().expect("finish");
    std::fs::remove_dir_all(&dir).ok();
}

/// `/dev/full` accepts the open and fails every write with ENOSPC: the writer reports
/// it as an error naming the file, and nothing panics.
#[test]
fn a_full_device_is_an_error_not_a_panic() {
    let full = std::path::Path::new("/dev/full");
    let Ok(file) = std::fs::OpenOptions::new().write(true).open(full) else {
        eprintln!("no /dev/full here; skipped");
        return;
    };
    match LogWriter::from_file(file, full, &WriterOptions::default()) {
        Err(e) => assert!(e.to_string().contains("/dev/full"), "{e}"),
        Ok(_) => panic!("writing the header to /dev/full succeeded"),
    }
}
