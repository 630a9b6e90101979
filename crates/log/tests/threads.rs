//! Compression must not start threads that would compete with the control thread.
//! This file holds one test, so nothing else runs in its process while it counts.

mod common;

use std::collections::BTreeMap;

use standstill_log::{LogWriter, WriterOptions};

fn thread_count() -> usize {
    std::fs::read_dir("/proc/self/task")
        .expect("/proc/self/task (Linux)")
        .count()
}

#[test]
fn zstd_compresses_on_the_writing_thread() {
    let dir = common::scratch_dir("threads");
    let before = thread_count();

    // Control: the mcap crate asked for zstd workers does start threads, so the count
    // below can see them.
    let file = std::fs::File::create(dir.join("control.mcap")).expect("create");
    let mut control = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(2)
        .chunk_size(Some(4096))
        .create(std::io::BufWriter::new(file))
        .expect("mcap writer");
    let channel = control
        .add_channel(0, "/x", "application/octet-stream", &BTreeMap::new())
        .expect("channel");
    for i in 0..2_000_u32 {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i,
            log_time: u64::from(i),
            publish_time: u64::from(i),
        };
        control
            .write_to_known_channel(&header, &[i as u8; 64])
            .expect("write");
    }
    let with_workers = thread_count();
    control.finish().expect("finish");
    drop(control);
    assert!(
        with_workers > before,
        "zstd workers should show: {before} -> {with_workers}"
    );

    let before = thread_count();
    let options = WriterOptions {
        chunk_size_bytes: 4096,
        ..WriterOptions::default()
    };
    let mut writer = LogWriter::create(&dir.join("log.mcap"), &options).expect("create");
    for i in 0..2_000 {
        writer
            .write_tick(&common::pattern::tick_record(i))
            .expect("write");
        assert_eq!(thread_count(), before, "a thread appeared at tick {i}");
    }
    writer.finish().expect("finish");
    std::fs::remove_dir_all(&dir).ok();
}
