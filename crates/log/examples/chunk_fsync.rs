//! The cost of closing one chunk with and without `fdatasync` (`FsyncPolicy`).
//!
//! `cargo run --release -p standstill-log --example chunk_fsync -- [DIR] [CHUNKS]`
//! writes CHUNKS chunks (default 50) of 100 ticks each (one second of a 100 Hz log,
//! what the daemon puts in a chunk) into a new file in DIR (default: the working
//! directory, which should be on the disk the daemon logs to; a tmpfs makes the sync
//! free), and prints the median, p90 and maximum time of the tick that closes a chunk
//! (encoding, zstd, the write and, with `chunk`, the sync) for each policy.

use std::path::PathBuf;
use std::time::Instant;

use standstill_log::{FsyncPolicy, LogError, LogWriter, TickRecord, WriterOptions};

fn tick(i: u64) -> TickRecord {
    let mut record = TickRecord::default();
    record.timing.tick = i;
    record.timing.deadline_ns = 1_000_000_000 + i * 10_000_000;
    record.sensor.roll_rad = (i as f64 * 0.37).sin();
    record.controller.state = [(i as f64).cos(), 0.1, 0.2, 0.3, 0.4];
    record
}

fn main() -> Result<(), LogError> {
    let mut args = std::env::args().skip(1);
    let dir = args
        .next()
        .map_or_else(|| PathBuf::from("."), PathBuf::from);
    let chunks: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(50);
    for (name, fsync) in [("chunk", FsyncPolicy::Chunk), ("never", FsyncPolicy::Never)] {
        let path = dir.join(format!("chunk-fsync-{}-{name}.mcap", std::process::id()));
        let options = WriterOptions {
            fsync,
            // Chunks close on the one-second bound only, as in the daemon at 100 Hz.
            chunk_size_bytes: u64::MAX,
            ..WriterOptions::default()
        };
        let mut writer = LogWriter::create(&path, &options)?;
        let mut closing_us = Vec::new();
        let mut i = 0;
        while writer.chunks_closed() < chunks {
            let before = writer.chunks_closed();
            let start = Instant::now();
            writer.write_tick(&tick(i))?;
            let elapsed = start.elapsed();
            if writer.chunks_closed() > before {
                closing_us.push(elapsed.as_secs_f64() * 1e6);
            }
            i += 1;
        }
        writer.finish()?;
        std::fs::remove_file(&path).ok();
        closing_us.sort_by(f64::total_cmp);
        let at =
            |q: f64| closing_us[((q * closing_us.len() as f64) as usize).min(closing_us.len() - 1)];
        println!(
            "fsync = {name:5}: closing a chunk of 100 ticks: median {:8.1} us, p90 {:8.1} us, max {:8.1} us ({} chunks, {})",
            at(0.5),
            at(0.9),
            closing_us[closing_us.len() - 1],
            closing_us.len(),
            dir.display()
        );
    }
    Ok(())
}
