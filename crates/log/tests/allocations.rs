//! What the writer allocates per tick: drawing the scene adds nothing (its message is
//! moved in place and encoded into the reused buffer), so a tick allocates only when
//! mcap grows a buffer of the open chunk. This file holds one test, so nothing else
//! runs in its process while it counts.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use standstill_log::{Compression, FsyncPolicy, LogWriter, WriterOptions};

/// The system allocator, counting allocations and reallocations.
struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded to `System` unchanged; the counter is a relaxed
// atomic, which neither allocates nor blocks.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is `System`'s.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Allocations while writing ticks `warm..n` into one open chunk (no chunk closes),
/// after ticks `0..warm` have grown the buffers once.
fn allocations(scene: bool, n: u64, warm: u64) -> u64 {
    let dir = common::scratch_dir(if scene { "alloc-scene" } else { "alloc-plain" });
    let options = WriterOptions {
        compression: Compression::None,
        chunk_size_bytes: u64::MAX,
        max_chunk_duration_ns: None,
        fsync: FsyncPolicy::Never,
        clock: Some(common::pattern::clock()),
        scene: scene.then(common::pattern::scene),
    };
    let ticks: Vec<_> = (0..n).map(common::pattern::tick_record).collect();
    let mut writer = LogWriter::create(&dir.join("log.mcap"), &options).expect("create");
    for tick in &ticks[..warm as usize] {
        writer.write_tick(tick).expect("write");
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for tick in &ticks[warm as usize..] {
        writer.write_tick(tick).expect("write");
    }
    let counted = ALLOCATIONS.load(Ordering::Relaxed) - before;
    writer.finish().expect("finish");
    std::fs::remove_dir_all(&dir).ok();
    counted
}

#[test]
fn a_tick_allocates_only_when_the_open_chunk_grows() {
    let (n, warm) = (20_000, 100);
    let plain = allocations(false, n, warm);
    let drawn = allocations(true, n, warm);
    eprintln!(
        "allocations over {} ticks: {plain} plain, {drawn} with the scene",
        n - warm
    );
    // Amortized buffer growth inside mcap (the chunk's bytes, its message indexes):
    // logarithmic in the chunk's size, far below one per tick, with the scene or not.
    assert!(plain < 100, "{plain}");
    assert!(drawn < 100, "{drawn}");
}
