//! Writes a log of `N` ticks of the deterministic test pattern (and its events) to
//! `PATH`, with the pattern's wall-clock anchor and scene, for `tests/python/test_log_mcap.py`, which recomputes the pattern on its own
//! and checks the file with the official Python `mcap` reader.
//!
//! ```text
//! cargo run -p standstill-log --example write_sample_log -- PATH N
//! ```

#[path = "../tests/common/pattern.rs"]
mod pattern;

use std::{path::PathBuf, process::ExitCode};

use standstill_log::{LogWriter, WriterOptions};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, ticks] = args.as_slice() else {
        eprintln!("usage: write_sample_log PATH N");
        return ExitCode::from(2);
    };
    let Ok(ticks) = ticks.parse::<u64>() else {
        eprintln!("write_sample_log: N must be a tick count, got {ticks:?}");
        return ExitCode::from(2);
    };
    let path = PathBuf::from(path);
    // Small chunks, so that even a short sample has several and the readers cross
    // chunk boundaries; anchored to the wall clock and drawn, as the daemon writes.
    let options = WriterOptions {
        chunk_size_bytes: 8 * 1024,
        clock: Some(pattern::clock()),
        scene: Some(pattern::scene()),
        ..WriterOptions::default()
    };
    let result = LogWriter::create(&path, &options).and_then(|mut writer| {
        pattern::write_pattern(&mut writer, ticks)?;
        writer.finish()
    });
    match result {
        Ok(summary) => {
            println!(
                "{}: {} ticks, {} chunks, {} bytes",
                path.display(),
                ticks,
                summary.chunks,
                summary.bytes
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("write_sample_log: {e}");
            ExitCode::FAILURE
        }
    }
}
