//! How far the controller's model may be wrong: the largest push (initial roll rate)
//! the shipped configuration's DLQR recovers from, on the offline closed loop, when the
//! simulated bicycle (`[sim.plant]`) differs from the preset the gains and the
//! estimator were designed on in one parameter, 10 % and 20 % either way; on the exact
//! state (delayed) and on raw sensors with the estimator. Bisected to 0.5 deg/s; a push
//! counts as recovered as [`OfflineRun::recovered`] says (not fallen, never safe, the
//! last second's roll in the balanced band).
//!
//! `cargo run --release -p standstill-daemon --example robustness_table [-- CONFIG.toml]`
//!
//! [`OfflineRun::recovered`]: standstill_daemon::offline::OfflineRun::recovered

use standstill_control::recovery::RecoverySearch;
use standstill_controller::config::SensorMode;
use standstill_controller::gains;
use standstill_daemon::config::{DaemonConfig, PlantConfig};
use standstill_daemon::offline::{OfflineOptions, largest_recovered_kick};
use standstill_dynamics::BikeParams;

/// The errors of each parameter, as factors of the preset's value.
const FACTORS: [f64; 4] = [0.8, 0.9, 1.1, 1.2];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1);
    let base = DaemonConfig::load(path.as_deref().map(std::path::Path::new))?;
    let preset = gains::load_preset(&base.controller)?;
    let BikeParams::Lateral(bike) = preset.bike else {
        return Err("the table needs a lateral-pendulum preset".into());
    };
    let parameters = [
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
        "preset {}, controller {:?}; largest recovered push, deg/s (0: not even {} deg/s)\n",
        preset.name, base.controller.config.controller, search.min_magnitude
    );
    for mode in [SensorMode::Ideal, SensorMode::Raw] {
        let options = OfflineOptions {
            duration_s: 6.0,
            mode: Some(mode),
            ..OfflineOptions::default()
        };
        let largest = |plant: &str| -> Result<f64, Box<dyn std::error::Error>> {
            let mut config = base.clone();
            config.sim.plant = PlantConfig::from_toml_str(plant, "robustness_table")?;
            let limit = largest_recovered_kick(&config, &options, &search)?;
            Ok(limit.recovered)
        };
        println!(
            "sensors.mode = {mode:?}: the model itself {:.1}",
            largest("")?
        );
        print!("| parameter |");
        for f in FACTORS {
            print!(" x{f} |");
        }
        println!("\n|---|{}", "---:|".repeat(FACTORS.len()));
        for (table, key, value) in parameters {
            print!("| {table}.{key} |");
            for factor in FACTORS {
                let kick = largest(&format!("{table} = {{ {key} = {} }}", value * factor))?;
                print!(" {kick:.1} |");
            }
            println!();
        }
        println!();
    }
    Ok(())
}
