//! The paper's claims 1-4 on our models: prints a table and writes the records as JSON.
//!
//! `cargo run --release -p standstill-paper --example paper_claims [-- [--reduced] [OUT.json]]`
//! (default output `paper_claims.json` in the current directory).

use std::process::ExitCode;

use standstill_paper::{ClaimsSettings, claims_table, paper_claims};

fn main() -> ExitCode {
    let mut reduced = false;
    let mut out = String::from("paper_claims.json");
    for arg in std::env::args().skip(1) {
        if arg == "--reduced" {
            reduced = true;
        } else {
            out = arg;
        }
    }
    let settings = if reduced {
        ClaimsSettings::reduced()
    } else {
        ClaimsSettings::full()
    };
    let started = std::time::Instant::now();
    let records = match paper_claims(&settings) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("paper_claims failed: {e}");
            return ExitCode::FAILURE;
        }
    };
    println!("{}", claims_table(&records));
    println!(
        "({} records in {:.1} s)",
        records.len(),
        started.elapsed().as_secs_f64()
    );
    let json = match serde_json::to_string_pretty(&records) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("cannot serialize the records: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = std::fs::write(&out, json + "\n") {
        eprintln!("cannot write {out}: {e}");
        return ExitCode::FAILURE;
    }
    println!("wrote {out}");
    ExitCode::SUCCESS
}
