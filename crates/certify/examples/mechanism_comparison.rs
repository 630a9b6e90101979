//! How much can each mechanism recover: prints the comparison as Markdown and writes it
//! as JSON.
//!
//! `cargo run --release -p standstill-certify --example mechanism_comparison [-- OUT.json [FIGURES_DIR]]`
//! (default output `mechanism_comparison.json` in the current directory); with
//! `FIGURES_DIR`, one SVG per mechanism of its (roll, roll-rate) plane goes there (the
//! README's are in `docs/figures`).

use std::process::ExitCode;

use standstill_certify::{mechanism_comparison, plane_file_name, plane_svg};

fn main() -> ExitCode {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| String::from("mechanism_comparison.json"));
    let figures = std::env::args().nth(2).map(std::path::PathBuf::from);
    let started = std::time::Instant::now();
    let comparison = match mechanism_comparison() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("mechanism_comparison failed: {e}");
            return ExitCode::FAILURE;
        }
    };
    println!("{}", comparison.to_markdown());
    println!("(in {:.1} s)", started.elapsed().as_secs_f64());
    let json = match serde_json::to_string_pretty(&comparison) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("cannot serialize the comparison: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = std::fs::write(&out, json) {
        eprintln!("cannot write {out}: {e}");
        return ExitCode::FAILURE;
    }
    println!("wrote {out}");
    if let Some(dir) = figures {
        if let Err(e) = std::fs::create_dir_all(&dir) {
            eprintln!("cannot create {}: {e}", dir.display());
            return ExitCode::FAILURE;
        }
        for row in &comparison.rows {
            let path = dir.join(plane_file_name(row));
            if let Err(e) = std::fs::write(&path, plane_svg(row)) {
                eprintln!("cannot write {}: {e}", path.display());
                return ExitCode::FAILURE;
            }
            println!("wrote {}", path.display());
        }
    }
    ExitCode::SUCCESS
}
