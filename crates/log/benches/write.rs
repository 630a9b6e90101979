//! How fast the logger thread can write ticks, and the wheel read them back.
//!
//! `cargo bench -p standstill-log --bench write`. A tick is four protobuf messages,
//! and with the scene (`zstd_scene`, `none_scene`) a fifth, the `/scene` SceneUpdate
//! (every tick: the pattern runs at 100 Hz); the timed part includes encoding,
//! chunking and zstd compression (on this thread), and the writes to the page cache,
//! but not `finish` and no `fdatasync` (`FsyncPolicy::Never`). Each variant prints the
//! file's bytes per tick.
// criterion_group! generates an undocumented public function.
#![allow(missing_docs)]

#[path = "../tests/common/pattern.rs"]
mod pattern;

use std::{
    hint::black_box,
    path::PathBuf,
    time::{Duration, Instant},
};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use standstill_log::{Compression, FsyncPolicy, LogWriter, WriterOptions, read_log};

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "standstill-log-bench-{}-{name}.mcap",
        std::process::id()
    ))
}

fn write_ticks(c: &mut Criterion) {
    // Ticks computed up front, so that the pattern's arithmetic is not timed.
    let ticks: Vec<_> = (0..100_000).map(pattern::tick_record).collect();
    let mut group = c.benchmark_group("write_tick");
    group.throughput(Throughput::Elements(1));
    for (name, compression, scene) in [
        ("zstd", Compression::Zstd, None),
        ("none", Compression::None, None),
        ("zstd_scene", Compression::Zstd, Some(pattern::scene())),
        ("none_scene", Compression::None, Some(pattern::scene())),
    ] {
        let path = scratch(name);
        let options = WriterOptions {
            compression,
            clock: Some(pattern::clock()),
            scene,
            // The CPU cost alone: with `fdatasync` per chunk the figure is the disk's
            // sync latency (a chunk per 100 ticks here), which varies with whatever
            // else uses the disk; `examples/chunk_fsync.rs` measures that part.
            fsync: FsyncPolicy::Never,
            ..WriterOptions::default()
        };
        // The size of a 10 000-tick file (100 s at 100 Hz), outside the timing.
        let result = LogWriter::create(&path, &options).and_then(|mut writer| {
            ticks[..10_000]
                .iter()
                .try_for_each(|t| writer.write_tick(t))?;
            writer.finish()
        });
        match result {
            Ok(summary) => eprintln!(
                "write_tick/{name}: {:.0} bytes per tick, {:.2} MB per minute at 100 Hz",
                summary.bytes as f64 / 10_000.0,
                summary.bytes as f64 / 10_000.0 * 6_000.0 / 1e6
            ),
            Err(e) => panic!("{e}"),
        }
        std::fs::remove_file(&path).ok();
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                let mut left = iters;
                while left > 0 {
                    let batch = left.min(ticks.len() as u64);
                    // A log is never overwritten: remove the previous batch's.
                    std::fs::remove_file(&path).ok();
                    let Ok(mut writer) = LogWriter::create(&path, &options) else {
                        panic!("cannot create {}", path.display());
                    };
                    let start = Instant::now();
                    for tick in &ticks[..batch as usize] {
                        if let Err(e) = writer.write_tick(black_box(tick)) {
                            panic!("{e}");
                        }
                    }
                    total += start.elapsed();
                    if let Err(e) = writer.finish() {
                        panic!("{e}");
                    }
                    left -= batch;
                }
                total
            });
        });
        std::fs::remove_file(&path).ok();
    }
    group.finish();
}

fn read_ticks(c: &mut Criterion) {
    let n = 10_000;
    let path = scratch("read");
    let result = LogWriter::create(&path, &WriterOptions::default()).and_then(|mut writer| {
        pattern::write_pattern(&mut writer, n)?;
        writer.finish()
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let mut group = c.benchmark_group("read_log");
    group.throughput(Throughput::Elements(n));
    group.bench_function("10k_ticks", |b| {
        b.iter(|| match read_log(black_box(&path)) {
            Ok(log) => log.recovery.messages,
            Err(e) => panic!("{e}"),
        });
    });
    group.finish();
    std::fs::remove_file(&path).ok();
}

criterion_group!(benches, write_ticks, read_ticks);
criterion_main!(benches);
