//! Watches a daemon's live view from the command line: connects to `standstilld run
//! --live ADDR:PORT` over the Foxglove WebSocket protocol (behind a token: give
//! `ADDR:PORT/?token=TOKEN`), subscribes to every channel
//! and prints, once a second, the messages and bytes received per topic and how long
//! after its time stamp (wall clock, so on the same machine or a synchronized one) the
//! newest message arrived. A check that the view works without Foxglove, and the client
//! of the live view's benchmark (`BENCHMARKS.md`).
//!
//! ```sh
//! cargo run --release -p standstill-daemon --example live_watch -- 127.0.0.1:8765 [SECONDS]
//! ```

#[path = "../tests/common/foxglove_client.rs"]
mod foxglove_client;

use std::collections::BTreeMap;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use foxglove_client::{LiveClient, Received};

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let address = args.next().ok_or("usage: live_watch ADDR:PORT [SECONDS]")?;
    let seconds: f64 = match args.next() {
        Some(s) => s.parse().map_err(|e| format!("SECONDS {s:?}: {e}"))?,
        None => f64::INFINITY,
    };
    let mut client = LiveClient::connect(&address, Duration::from_secs(30))?;
    let start = Instant::now();
    let mut last_print = Instant::now();
    let mut counts: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    let mut delay_ms = f64::NAN;
    while start.elapsed().as_secs_f64() < seconds {
        match client.next() {
            Received::Data {
                topic,
                stamp_ns,
                payload,
            } => {
                let entry = counts.entry(topic).or_default();
                entry.0 += 1;
                entry.1 += payload.len() as u64;
                let now_ns = SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos());
                delay_ms = (now_ns as f64 - stamp_ns as f64) * 1e-6;
            }
            Received::Other => {}
            Received::Closed => break,
        }
        if last_print.elapsed() >= Duration::from_secs(1) {
            last_print = Instant::now();
            println!(
                "{:.0} s: {}; newest {delay_ms:.1} ms after its stamp",
                start.elapsed().as_secs_f64(),
                summary(&counts)
            );
        }
    }
    println!(
        "total after {:.1} s on {}: {}",
        start.elapsed().as_secs_f64(),
        client.topics().join(" "),
        summary(&counts)
    );
    for topic in client.topics() {
        if let Some(channel) = client.advertised(&topic) {
            println!(
                "{topic}: {} ({}, schema {})",
                channel["schemaName"].as_str().unwrap_or("?"),
                channel["encoding"].as_str().unwrap_or("?"),
                channel["schemaEncoding"].as_str().unwrap_or("?")
            );
        }
    }
    // The live view declares none: it is read-only.
    match client.capabilities() {
        Some([]) => println!("server capabilities: none"),
        Some(capabilities) => println!("server capabilities: {}", capabilities.join(" ")),
        None => println!("server capabilities: no serverInfo received"),
    }
    Ok(())
}

/// Messages and bytes per topic, on one line.
fn summary(counts: &BTreeMap<String, (u64, u64)>) -> String {
    counts
        .iter()
        .map(|(topic, (messages, bytes))| format!("{topic} {messages} msgs {bytes} B"))
        .collect::<Vec<_>>()
        .join(", ")
}
