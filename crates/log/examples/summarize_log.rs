//! Prints what a standstilld MCAP log holds and how much of it could be read.
//!
//! ```text
//! cargo run -p standstill-log --example summarize_log -- PATH
//! ```

use std::{path::PathBuf, process::ExitCode};

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1).map(PathBuf::from) else {
        eprintln!("usage: summarize_log PATH");
        return ExitCode::from(2);
    };
    match standstill_log::read_log(&path) {
        Ok(log) => {
            println!("{}: {}", path.display(), log.recovery);
            for (topic, columns) in &log.channels {
                println!(
                    "  {topic}: {} messages, fields {:?}, integers {:?}",
                    columns.len(),
                    columns.fields.keys().collect::<Vec<_>>(),
                    columns.integers.keys().collect::<Vec<_>>()
                );
            }
            println!("  /events: {} events", log.events.len());
            for event in log.events.iter().take(5) {
                println!("    {} ns {}: {}", event.stamp_ns, event.kind, event.json);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("summarize_log: {e}");
            ExitCode::FAILURE
        }
    }
}
