//! How far the controller's model may be wrong: the largest push (initial roll rate)
//! each controller recovers from, on the offline closed loop, when the simulated
//! bicycle (`[sim.plant]`) differs from the preset the gains and the estimator were
//! designed on: one parameter at a time, 10 % and 20 % either way, and the worst
//! combination (every parameter 20 % off in the direction that hurt it most alone); on
//! the exact state (delayed) and on raw sensors with the estimator; for the DLQR and
//! the MPC (N = 50). Bisected to 0.5 deg/s; a push counts as recovered as
//! [`OfflineRun::recovered`] says (not fallen, never safe, the last second's roll in the
//! balanced band).
//!
//! `cargo run --release -p standstill-daemon --example robustness_table [-- CONFIG.toml
//! [SVG_DIR]]` prints one Markdown table per controller and sensing, and with `SVG_DIR`
//! writes one figure each (`robustness-<controller>-<mode>.svg`: the largest push
//! against each parameter's error).
//!
//! [`OfflineRun::recovered`]: standstill_daemon::offline::OfflineRun::recovered

use std::fmt::Write as _;
use std::path::PathBuf;

use standstill_control::recovery::RecoverySearch;
use standstill_controller::config::{ControllerKind, SensorMode};
use standstill_controller::gains;
use standstill_daemon::config::{DaemonConfig, PlantConfig};
use standstill_daemon::offline::{OfflineOptions, largest_recovered_kick};
use standstill_dynamics::BikeParams;
use standstill_report::svg::{Frame, Range, Svg, escape, tick_label, ticks};

/// The errors of each parameter, as factors of the preset's value (1.0: the model).
const FACTORS: [f64; 5] = [0.8, 0.9, 1.0, 1.1, 1.2];
/// The line styles of the figure's parameters, in order.
const STYLES: [&str; 7] = [
    "stroke:#1f77b4",
    "stroke:#aec7e8;stroke-dasharray:4 3",
    "stroke:#ff7f0e",
    "stroke:#2ca02c",
    "stroke:#d62728",
    "stroke:#9467bd",
    "stroke:#8c564b",
];

/// One parameter of the table: its section, key and the preset's value.
type Parameter = (&'static str, &'static str, f64);

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).filter(|p| !p.is_empty());
    let svg_dir = std::env::args().nth(2).map(PathBuf::from);
    let base = DaemonConfig::load(path.as_deref().map(std::path::Path::new))?;
    let preset = gains::load_preset(&base.controller)?;
    let BikeParams::Lateral(bike) = preset.bike else {
        return Err("the table needs a lateral-pendulum preset".into());
    };
    let parameters: [Parameter; 7] = [
        ("bike", "bike_mass_kg", bike.bike_mass_kg),
        ("bike", "bike_com_height_m", bike.bike_com_height_m),
        (
            "bike",
            "bike_roll_inertia_kg_m2",
            bike.bike_roll_inertia_kg_m2,
        ),
        ("bike", "pendulum_mass_kg", bike.pendulum_mass_kg),
        ("bike", "pendulum_length_m", bike.pendulum_length_m),
        (
            "motor",
            "torque_constant_nm_per_a",
            preset.motor.torque_constant_nm_per_a,
        ),
        ("motor", "resistance_ohm", preset.motor.resistance_ohm),
    ];
    let search = RecoverySearch {
        initial_guess: 10.0,
        max_magnitude: 100.0,
        min_magnitude: 0.5,
        tolerance: 0.5,
        max_simulations: 40,
    };
    println!(
        "preset {}; largest recovered push, deg/s (0: not even {} deg/s)\n",
        preset.name, search.min_magnitude
    );
    for kind in [ControllerKind::Dlqr, ControllerKind::Mpc] {
        for mode in [SensorMode::Ideal, SensorMode::Raw] {
            let mut config = base.clone();
            config.controller.config.controller = kind;
            let options = OfflineOptions {
                duration_s: 6.0,
                mode: Some(mode),
                ..OfflineOptions::default()
            };
            let largest = |plant: &str| -> Result<f64, Box<dyn std::error::Error>> {
                let mut config = config.clone();
                config.sim.plant = PlantConfig::from_toml_str(plant, "robustness_table")?;
                Ok(largest_recovered_kick(&config, &options, &search)?.recovered)
            };
            let nominal = largest("")?;
            println!("controller = {kind:?}, sensors.mode = {mode:?}:\n");
            print!("| parameter |");
            for f in FACTORS {
                print!(" x{f} |");
            }
            println!("\n|---|{}", "---:|".repeat(FACTORS.len()));
            let mut rows = Vec::new();
            for (table, key, value) in parameters {
                let mut row = Vec::new();
                for factor in FACTORS {
                    row.push(if factor == 1.0 {
                        nominal
                    } else {
                        largest(&format!("{table} = {{ {key} = {} }}", value * factor))?
                    });
                }
                println!(
                    "| {table}.{key} |{}",
                    row.iter().map(|k| format!(" {k:.1} |")).collect::<String>()
                );
                rows.push(row);
            }
            let (worst_plant, worst_text) = worst_combination(&parameters, &rows);
            println!(
                "\nworst combination ({worst_text}): {:.1}\n",
                largest(&worst_plant)?
            );
            if let Some(dir) = &svg_dir {
                let name = format!(
                    "robustness-{}-{}.svg",
                    format!("{kind:?}").to_lowercase(),
                    format!("{mode:?}").to_lowercase()
                );
                let title = format!(
                    "{}, {kind:?} on {mode:?} sensors: one parameter off",
                    preset.name
                );
                std::fs::write(dir.join(&name), figure(&title, &parameters, &rows))?;
                println!("wrote {}\n", dir.join(&name).display());
            }
        }
    }
    Ok(())
}

/// Every parameter 20 % off in the direction whose single error recovered less (a
/// tie: high), as a plant, and the same in words.
fn worst_combination(parameters: &[Parameter], rows: &[Vec<f64>]) -> (String, String) {
    let mut bike = Vec::new();
    let mut motor = Vec::new();
    let mut words = Vec::new();
    for ((table, key, value), row) in parameters.iter().zip(rows) {
        let (low, high) = (row[0], row[FACTORS.len() - 1]);
        let factor = if low < high { 0.8 } else { 1.2 };
        let entry = format!("{key} = {}", value * factor);
        if *table == "bike" {
            bike.push(entry);
        } else {
            motor.push(entry);
        }
        words.push(format!("{key} x{factor}"));
    }
    (
        format!(
            "bike = {{ {} }}\nmotor = {{ {} }}",
            bike.join(", "),
            motor.join(", ")
        ),
        words.join(", "),
    )
}

/// The figure: one line per parameter, the largest push against its error in %.
fn figure(title: &str, parameters: &[Parameter], rows: &[Vec<f64>]) -> String {
    let x = Range {
        min: -22.0,
        max: 22.0,
    };
    let top = rows.iter().flatten().copied().fold(1.0, f64::max);
    let y = Range {
        min: 0.0,
        max: 1.1 * top,
    };
    let frame = Frame {
        top: 40.0,
        right: 470.0,
        ..Frame::new(680.0, 400.0, x, y)
    };
    let mut svg = Svg::open(frame, "robustness", title);
    let x_ticks = ticks(x, 5);
    let spacing = match x_ticks.as_slice() {
        [a, b, ..] => b - a,
        _ => 10.0,
    };
    svg.axes(
        &x_ticks,
        &|v| tick_label(v, spacing),
        "largest recovered push, deg/s",
    );
    svg.x_label("the parameter's error, % of the preset's value");
    // The legend, one line each, right of the plot (seven names do not fit above it).
    for (i, ((_, key, _), style)) in parameters.iter().zip(STYLES).enumerate() {
        let y = frame.top + 12.0 + 20.0 * i as f64;
        let x = frame.right + 16.0;
        svg.raw(&format!(
            r#"<line style="stroke-width:2;{style}" x1="{x:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}"/><text class="legend-label" x="{:.2}" y="{y:.2}">{}</text>"#,
            y - 4.0,
            x + 18.0,
            y - 4.0,
            x + 24.0,
            escape(key)
        ));
    }
    for (((_, _, _), row), style) in parameters.iter().zip(rows).zip(STYLES) {
        let points: Vec<(f64, f64)> = FACTORS
            .iter()
            .zip(row)
            .map(|(f, k)| (100.0 * (f - 1.0), *k))
            .collect();
        let attrs = format!(r#"class="line" style="fill:none;stroke-width:2;{style}""#);
        svg.polyline(&points, &attrs);
    }
    let mut out = svg.close();
    let _ = writeln!(out);
    out
}
