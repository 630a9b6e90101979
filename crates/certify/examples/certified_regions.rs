//! The certified regions of attraction, on every preset, of the paper's gains and of
//! the region-maximizing gain under the same limit:
//!
//! - the motor models (5 states, voltage input, |V| <= 30 V, 10 ms ZOH): the DLQR of
//!   the paper's weights (`small-bike-lateral`'s `[dlqr]` study; the other presets have
//!   none, so the same weights are used there) and the region-maximizing gain;
//! - the torque models (4 states, |torque| <= 6 N m): the paper's genetic poles, placed
//!   on the continuous model and run at 1 ms (ZOH), and the region-maximizing gain.
//!
//! Beside them, our GA designs as `docs/paper_claims.json` records them (rounded there to
//! four digits, copied here): the GA + pattern-search DLQR weights of the motor model
//! (`small-bike-lateral`), and our GA's poles with the paper's mechanism (torque models).
//!
//! Each gain gets two ellipsoids: one maximized along the roll rate, one along the roll
//! (each extent with the other states zero), without and with the boxes |roll| <= 10 deg
//! and |pendulum angle| <= 30 deg that keep it where the linearization holds. The
//! certificate is for the linearized, discretized plant; the tests check the boxed
//! ellipsoids of `small-bike-lateral` on the nonlinear model.
//!
//! cargo run --release -p standstill-certify --example certified_regions
#![allow(missing_docs)]

use nalgebra::{DMatrix, DVector, SVector};
use standstill_certify::{
    CertifyError, CertifyOptions, certified_ellipsoid_with, dlqr_gain, region_maximizing_gain_with,
};
use standstill_control::Complex64;
use standstill_control::placement::place;
use standstill_dynamics::{
    BikeParams, DynamicsError, LateralBike, Model, VerticalBike, WithMotor, builtin_preset,
    discrete_linearization, linearize, state,
};

/// The discrete linearization of a model at rest, as dynamic matrices.
fn discrete<M: Model<NX, 1>, const NX: usize>(
    model: &M,
    dt_s: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), DynamicsError> {
    let (a, b) = discrete_linearization(model, &SVector::zeros(), &SVector::zeros(), dt_s)?;
    Ok((
        DMatrix::from_column_slice(NX, NX, a.as_slice()),
        DMatrix::from_column_slice(NX, 1, b.as_slice()),
    ))
}

/// The continuous linearization of a 4-state torque model.
fn continuous<M: Model<4, 1>>(model: &M) -> (DMatrix<f64>, DMatrix<f64>) {
    let (a, b) = linearize(model, &SVector::zeros(), &SVector::zeros());
    (
        DMatrix::from_column_slice(4, 4, a.as_slice()),
        DMatrix::from_column_slice(4, 1, b.as_slice()),
    )
}

fn unit(n: usize, i: usize) -> DVector<f64> {
    let mut d = DVector::zeros(n);
    d[i] = 1.0;
    d
}

/// The certified extent along state `i` (others zero), deg or deg/s, of `gain` (or of
/// the region-maximizing gain for `None`), as text.
fn extent(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    gain: Option<&DMatrix<f64>>,
    u_max: f64,
    i: usize,
    options: &CertifyOptions,
) -> String {
    let d = unit(a.nrows(), i);
    let result = match gain {
        Some(k) => certified_ellipsoid_with(a, b, k, u_max, &d, options),
        None => region_maximizing_gain_with(a, b, u_max, &d, options),
    };
    match result {
        Ok(e) => format!("{:7.2}", e.alpha.to_degrees()),
        Err(CertifyError::NotSolved { status }) => format!("{status:>7}"),
        Err(e) => format!("error: {e}"),
    }
}

fn table(a: &DMatrix<f64>, b: &DMatrix<f64>, u_max: f64, rows: &[(&str, Option<DMatrix<f64>>)]) {
    println!(
        "  {:<28} {:>16} {:>16} | {:>16} {:>16}",
        "gain", "roll rate deg/s", "roll deg", "boxed rate deg/s", "boxed roll deg"
    );
    let plain = CertifyOptions::default();
    let boxed = CertifyOptions::within_linearization(true);
    for (name, gain) in rows {
        let g = gain.as_ref();
        println!(
            "  {:<28} {:>16} {:>16} | {:>16} {:>16}",
            name,
            extent(a, b, g, u_max, state::ROLL_RATE, &plain),
            extent(a, b, g, u_max, state::ROLL, &plain),
            extent(a, b, g, u_max, state::ROLL_RATE, &boxed),
            extent(a, b, g, u_max, state::ROLL, &boxed),
        );
    }
}

/// Our GA + pattern search's DLQR weights on `small-bike-lateral`'s motor model
/// (`docs/paper_claims.json`, claim 4): `Q` diagonal, then `R`.
const GA_DLQR: ([f64; 5], f64) = ([2.512e7, 3.943e2, 1.779e3, 3.249e-1, 5.957e0], 4.454e0);

/// Our GA's poles with the paper's mechanism (`docs/paper_claims.json`, claims 1-2), 1/s.
fn ga_poles(preset: &str) -> Option<[f64; 4]> {
    match preset {
        "small-bike-lateral" => Some([-25.425, -1.406, -25.714, -34.732]),
        "large-bike-lateral" => Some([-31.446, -28.936, -12.286, -22.018]),
        "small-bike-vertical" => Some([-1.000, -3.237, -40.000, -40.000]),
        _ => None,
    }
}

fn placed(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[f64]) -> Result<DMatrix<f64>, CertifyError> {
    let poles: Vec<Complex64> = poles.iter().map(|p| Complex64::new(*p, 0.0)).collect();
    Ok(place(a, b, &poles)?)
}

fn main() -> Result<(), CertifyError> {
    let paper = builtin_preset("small-bike-lateral")?;
    let weights = paper.dlqr.clone().ok_or(DynamicsError::UnknownPreset {
        name: "small-bike-lateral [dlqr]".into(),
        known: String::new(),
    })?;
    for name in [
        "small-bike-lateral",
        "large-bike-lateral",
        "small-bike-vertical",
    ] {
        let preset = builtin_preset(name)?;
        let dt_s = preset.dlqr.as_ref().map_or(weights.dt_s, |s| s.dt_s);
        let (motor, torque) = match preset.bike {
            BikeParams::Lateral(p) => (
                discrete(&WithMotor::new(LateralBike::new(p), preset.motor), dt_s)?,
                (
                    discrete(&LateralBike::new(p), 1e-3)?,
                    continuous(&LateralBike::new(p)),
                ),
            ),
            BikeParams::Vertical(p) => (
                discrete(&WithMotor::new(VerticalBike::new(p), preset.motor), dt_s)?,
                (
                    discrete(&VerticalBike::new(p), 1e-3)?,
                    continuous(&VerticalBike::new(p)),
                ),
            ),
        };
        let (a, b) = motor;
        let own = if preset.dlqr.is_some() {
            "DLQR, paper's weights"
        } else {
            "DLQR, small bike's weights"
        };
        let k = dlqr_gain(&a, &b, &weights.q_diag, weights.r)?;
        println!(
            "{name}: motor model, {dt_s} s, |V| <= {} V",
            preset.motor.voltage_limit_v
        );
        let mut rows = vec![(own, Some(k))];
        if name == "small-bike-lateral" {
            let ga = dlqr_gain(&a, &b, &GA_DLQR.0, GA_DLQR.1)?;
            rows.push(("DLQR, our GA's weights", Some(ga)));
        }
        rows.push(("region-maximizing", None));
        table(&a, &b, preset.motor.voltage_limit_v, &rows);

        let ((ad, bd), (ac, bc)) = torque;
        let mut rows = vec![(
            "paper's poles",
            Some(placed(&ac, &bc, &preset.design.poles)?),
        )];
        if let Some(poles) = ga_poles(name) {
            rows.push(("our GA's poles", Some(placed(&ac, &bc, &poles)?)));
        }
        rows.push(("region-maximizing", None));
        println!(
            "{name}: torque model, 0.001 s, |torque| <= {} N m",
            preset.design.torque_limit_nm
        );
        table(&ad, &bd, preset.design.torque_limit_nm, &rows);
    }
    Ok(())
}
