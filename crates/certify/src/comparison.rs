//! How much can each mechanism recover? The physical bound beside what our controllers
//! reach, per mechanism: the lateral pendulum on the paper's two bicycles, the vertical
//! pendulum on the small one (all three on their motor models, 30 V), and on the
//! Whipple benchmark bicycle at standstill the handlebar alone, the large bicycle's
//! lateral pendulum added to its rear frame ([`WhipplePendulum`]), and both together
//! (torque inputs, the paper's 6 N m each).
//!
//! Per row ([`MechanismRow`]):
//! - **bound**: the null-controllable region of the linearization under the input limit,
//!   along the roll rate and the roll
//!   ([`standstill_control::bounds::null_controllable_strip`] for one unstable mode,
//!   [`standstill_control::bounds::null_controllable_plane`] for two);
//! - **certified**, per controller, along the roll rate: what is proven, not simulated.
//!   Twice: the closed-form invariant ellipsoid of the unsaturated loop (weight `I`, the
//!   loop never saturates on it), and the SDP's ellipsoid of the saturated loop
//!   ([`crate::certified_ellipsoid_with`], one input only, kept inside |roll| <= 10 deg
//!   and |pendulum| <= 30 deg where the linearization holds);
//! - **simulated**, per controller ([`ControllerRecovery`]): the largest roll-rate push
//!   recovered on the nonlinear model, by "settled" (upright within 5 s, the paper's
//!   sense) and by "converges" (does not fall and ends in the certified region after
//!   the slowest pole's decay time), with the peak input, the peak pendulum rate and the
//!   energy of the run at the "converges" edge. Each figure is also a fraction of the
//!   bound.
//!
//! The DLQR weights are Bryson's, with maxima read off the paper's figures (roll 5 deg,
//! roll rate 30 deg/s, pendulum 90 deg and 330 deg/s, torque 6 N m, 30 V; for the
//! handlebar steer 30 deg and 300 deg/s, 6 N m), at the paper's 0.01 s; "paper DLQR" is
//! the paper's own weights where its preset has them; "region-maximizing (SDP)" is the
//! gain whose SDP ellipsoid is largest along the roll rate
//! ([`crate::region_maximizing_gain_with`], one input only). Where a certificate cannot
//! be had, the row's notes say why. Everything runs at upright from
//! rest plus the push, RK4 at 1 ms, fallen at 45 deg.

use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use serde::Serialize;
use standstill_control::bounds::{
    NullControllablePlane, NullControllableStrip, null_controllable_plane, null_controllable_strip,
};
use standstill_control::digital::{bryson_weights, digital_lqr};
use standstill_control::recovery::{
    ConvergenceCriterion, Disturbance, RecoveryCriteria, RecoverySearch, SimResult,
    max_recoverable, max_recoverable_converging, max_recoverable_converging_along, simulate_judged,
};
use standstill_control::simulation::{SimSettings, StateFeedback};

use crate::{
    CertifiedEllipsoid, CertifyError, CertifyOptions, certified_ellipsoid_with,
    region_maximizing_gain_with,
};
use standstill_dynamics::{
    BikeParams, LateralBike, Model, VerticalBike, WhippleActuator, WhippleBike, WhippleParams,
    WhipplePendulum, WithMotor, builtin_preset, c2d, linearize, state,
};

/// The controllers' period, s (the paper's).
const PERIOD_S: f64 = 0.01;
/// The torque limit of the benchmark bicycle's inputs, N m: the paper's torque limit of
/// its torque-model studies, for the handlebar and the pendulum alike.
const STEER_TORQUE_LIMIT_NM: f64 = 6.0;
/// The benchmark bicycle's row label.
const BENCHMARK: &str = "Whipple benchmark, standstill";
/// The steer rate's index in [`WhipplePendulum`]'s state.
const STEER_RATE_OF_SIX: usize = 5;

/// The physical bound of a row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bound {
    /// `"strip"` (one unstable mode) or `"plane"` (two).
    pub kind: &'static str,
    /// The unstable eigenvalues, 1/s.
    pub unstable_eigenvalues: Vec<f64>,
    /// Extent along the roll rate, deg/s.
    pub roll_rate_deg_s: f64,
    /// Extent along the roll, deg.
    pub roll_deg: f64,
}

/// One controller's simulated recovery on a row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerRecovery {
    /// Which controller.
    pub controller: String,
    /// Largest push settled within the horizon, deg/s.
    pub settled_deg_s: f64,
    /// Largest push from which it does not fall and converges, deg/s.
    pub converges_deg_s: f64,
    /// `settled_deg_s` over the bound along the roll rate.
    pub settled_fraction: f64,
    /// `converges_deg_s` over the bound along the roll rate.
    pub converges_fraction: f64,
    /// The certified ellipsoid of this controller along the roll rate, deg/s.
    pub certified_deg_s: f64,
    /// `certified_deg_s` over the bound.
    pub certified_fraction: f64,
    /// The SDP-certified ellipsoid of the saturated loop (inside the row's state
    /// bounds) along the roll rate, deg/s; `None` where there is no SDP figure.
    pub certified_sdp_deg_s: Option<f64>,
    /// `certified_sdp_deg_s` over the bound.
    pub certified_sdp_fraction: Option<f64>,
    /// Why there is no SDP figure, when there is none.
    pub sdp_note: Option<String>,
    /// At the "converges" edge: the largest |input| (V or N m).
    pub peak_input: f64,
    /// At the "converges" edge: the largest |pendulum (or steer) rate|, deg/s.
    pub peak_pendulum_rate_deg_s: f64,
    /// At the "converges" edge: the mechanical energy the actuator put in, J.
    pub energy_j: f64,
}

/// One mechanism on one bicycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MechanismRow {
    /// `"lateral pendulum"`, `"vertical pendulum"` or `"handlebar"`.
    pub mechanism: &'static str,
    /// The bicycle (preset name, or the benchmark).
    pub bicycle: String,
    /// The actuator and its limit.
    pub input: String,
    /// The bound.
    pub bound: Bound,
    /// The controllers.
    pub controllers: Vec<ControllerRecovery>,
    /// The (roll, roll-rate) plane through upright: the bound, the first controller's
    /// certified ellipse and its simulated ("converges") recoverable set.
    pub plane: PlaneSlice,
    /// What is missing from the row and why (an SDP that did not solve, a certificate
    /// for one input only).
    pub notes: Vec<String>,
}

/// Three closed curves in the (roll, roll-rate) plane, the other states at zero: each a
/// list of `[roll_deg, roll_rate_deg_s]` points, one per direction, all around (the
/// sets are symmetric about the origin, so the second half mirrors the first).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlaneSlice {
    /// The null-controllable region's edge, capped at [`PLANE_CAP`] times the bound's
    /// axis extents where the region is unbounded (a strip).
    pub bound: Vec<[f64; 2]>,
    /// The certified ellipse's edge.
    pub certified: Vec<[f64; 2]>,
    /// The largest push recovered ("converges") along each direction, capped likewise.
    pub simulated: Vec<[f64; 2]>,
    /// Which controller the ellipse and the simulated set are of.
    pub controller: String,
    /// Which certificate the ellipse is: the SDP's where there is one, else the
    /// closed-form ellipsoid of the unsaturated loop.
    pub certified_by: &'static str,
}

/// How far out (in multiples of the bound's axis extents) the plane's curves go.
pub const PLANE_CAP: f64 = 3.0;
/// Directions per half turn of the plane's simulated curve.
const PLANE_DIRECTIONS: usize = 36;
/// Directions per half turn of the bound's and the ellipse's curves.
const CLOSED_FORM_DIRECTIONS: usize = 360;

/// The whole comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MechanismComparison {
    /// The rows.
    pub rows: Vec<MechanismRow>,
    /// What is not in the table yet, said once.
    pub missing: Vec<&'static str>,
}

/// A lateral pendulum's bicycle with the handlebar's states reordered to the crate's
/// convention `[roll, roll_rate, steer, steer_rate]`, so that the recovery criteria (and
/// the "pendulum rate" of the metrics, here the steer rate) read the right states.
struct HandlebarBike(WhippleBike);

/// `[roll, roll_rate, steer, steer_rate]` from the benchmark's `[roll, steer, roll_rate,
/// steer_rate]` and back (the permutation is its own inverse).
fn reorder(x: &SVector<f64, 4>) -> SVector<f64, 4> {
    SVector::<f64, 4>::new(x[0], x[2], x[1], x[3])
}

impl Model<4, 1> for HandlebarBike {
    fn f(&self, x: &SVector<f64, 4>, u: &SVector<f64, 1>) -> SVector<f64, 4> {
        reorder(&self.0.f(&reorder(x), u))
    }

    fn jacobians(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 1>) {
        let (a, b) = self.0.jacobians(&reorder(x), u);
        let p = SMatrix::<f64, 4, 4>::from_fn(|i, j| {
            let map = [0, 2, 1, 3];
            if map[i] == j { 1.0 } else { 0.0 }
        });
        (p * a * p, p * b)
    }

    fn energy(&self, x: &SVector<f64, 4>) -> f64 {
        self.0.energy(&reorder(x))
    }

    fn state_names(&self) -> [&'static str; 4] {
        ["roll", "roll_rate", "steer", "steer_rate"]
    }

    fn input_names(&self) -> [&'static str; 1] {
        ["steer_torque"]
    }
}

/// The bound of `model` at upright under `limit`.
fn bound_of<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
    limit: f64,
) -> Result<(Bound, Region), CertifyError> {
    let (a, b) = linearize(model, &SVector::zeros(), &SVector::zeros());
    let a = DMatrix::from_fn(NX, NX, |i, j| a[(i, j)]);
    let b = DMatrix::from_fn(NX, NU, |i, j| b[(i, j)]);
    // The strip takes one input; a plant of one unstable mode with several would need
    // the sum of the inputs' gains, which no row here is.
    let strip = if NU == 1 {
        null_controllable_strip(&a, &b, limit).ok()
    } else {
        None
    };
    if let Some(strip) = strip {
        let bound = Bound {
            kind: "strip",
            unstable_eigenvalues: vec![strip.unstable_eigenvalue],
            roll_rate_deg_s: strip.extent_along_axis(state::ROLL_RATE).to_degrees(),
            roll_deg: strip.extent_along_axis(state::ROLL).to_degrees(),
        };
        return Ok((bound, Region::Strip(strip)));
    }
    let plane = null_controllable_plane(&a, &b, limit)?;
    let bound = Bound {
        kind: "plane",
        unstable_eigenvalues: plane.unstable_eigenvalues.to_vec(),
        roll_rate_deg_s: plane.extent_along_axis(state::ROLL_RATE).to_degrees(),
        roll_deg: plane.extent_along_axis(state::ROLL).to_degrees(),
    };
    Ok((bound, Region::Plane(plane)))
}

/// The null-controllable region of a row, of either shape.
enum Region {
    Strip(NullControllableStrip),
    Plane(NullControllablePlane),
}

impl Region {
    fn extent_along(&self, direction: &DVector<f64>) -> f64 {
        match self {
            Self::Strip(strip) => strip.extent_along(direction),
            Self::Plane(plane) => plane.extent_along(direction),
        }
    }
}

/// A controller's loop: the gain as the simulator runs it, the closed-form certified
/// region of its unsaturated loop, and the SDP's ellipsoid of the saturated loop (or why
/// there is none).
struct Design<const NX: usize, const NU: usize> {
    feedback: StateFeedback<NX, NU>,
    criterion: ConvergenceCriterion,
    sdp: Result<CertifiedEllipsoid, String>,
}

/// The linearization at upright, sampled at [`PERIOD_S`] with zero-order hold.
struct SampledPlant {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
}

fn sampled_plant<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
) -> Result<SampledPlant, CertifyError> {
    let (a, b) = linearize(model, &SVector::zeros(), &SVector::zeros());
    let (a, b) = c2d(
        &DMatrix::from_fn(NX, NX, |i, j| a[(i, j)]),
        &DMatrix::from_fn(NX, NU, |i, j| b[(i, j)]),
        PERIOD_S,
    )?;
    Ok(SampledPlant { a, b })
}

/// The unit vector of the roll rate, the direction every certificate is maximized along.
fn roll_rate_axis(n: usize) -> DVector<f64> {
    let mut d = DVector::zeros(n);
    d[state::ROLL_RATE] = 1.0;
    d
}

/// The design of the discrete law `gain` at [`PERIOD_S`]: its closed-form region and,
/// for one input, its SDP certificate under `options` (`sdp`, if already solved, is
/// taken as it is).
fn design_of_gain<const NX: usize, const NU: usize>(
    plant: &SampledPlant,
    gain: SMatrix<f64, NU, NX>,
    limit: f64,
    options: &CertifyOptions,
    sdp: Option<CertifiedEllipsoid>,
) -> Result<Design<NX, NU>, CertifyError> {
    let k = DMatrix::from_fn(NU, NX, |i, j| gain[(i, j)]);
    let criterion =
        ConvergenceCriterion::for_linear_loop(&plant.a, &plant.b, &k, &[limit; NU], PERIOD_S)?;
    let sdp = match sdp {
        Some(e) => Ok(e),
        None if NU == 1 => {
            certified_ellipsoid_with(&plant.a, &plant.b, &k, limit, &roll_rate_axis(NX), options)
                .map_err(|e| e.to_string())
        }
        None => Err("the SDP certificate is for one input".to_owned()),
    };
    Ok(Design {
        feedback: StateFeedback::discrete(gain, PERIOD_S),
        criterion,
        sdp,
    })
}

/// The DLQR at [`PERIOD_S`] with diagonal weights.
fn dlqr_design<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
    plant: &SampledPlant,
    (q_diag, r_diag): (&[f64], &[f64]),
    limit: f64,
    options: &CertifyOptions,
) -> Result<Design<NX, NU>, CertifyError> {
    let q = SMatrix::<f64, NX, NX>::from_diagonal(&SVector::from_column_slice(q_diag));
    let r = SMatrix::<f64, NU, NU>::from_diagonal(&SVector::from_column_slice(r_diag));
    let lqr = digital_lqr(
        model,
        &SVector::zeros(),
        &SVector::zeros(),
        PERIOD_S,
        &q,
        &r,
    )?;
    design_of_gain(plant, lqr.k, limit, options, None)
}

/// The gain whose SDP-certified ellipsoid is largest along the roll rate, for one
/// input; `None` with more inputs, or when the SDP fails (the reason is printed in the
/// table's notes by the caller).
fn region_maximizing_design<const NX: usize, const NU: usize>(
    plant: &SampledPlant,
    limit: f64,
    options: &CertifyOptions,
) -> Result<Result<Design<NX, NU>, String>, CertifyError> {
    if NU != 1 {
        return Ok(Err("the SDP certificate is for one input".to_owned()));
    }
    let e = match region_maximizing_gain_with(
        &plant.a,
        &plant.b,
        limit,
        &roll_rate_axis(NX),
        options,
    ) {
        Ok(e) => e,
        Err(e) => return Ok(Err(e.to_string())),
    };
    let gain = SMatrix::<f64, NU, NX>::from_fn(|i, j| e.gain[(i, j)]);
    design_of_gain(plant, gain, limit, options, Some(e)).map(Ok)
}

/// The (roll, roll-rate) slice of a row for one controller's design (see
/// [`PlaneSlice`]): along each direction of the plane, scaled by the bound's axis
/// extents, the bound's, the ellipse's and the simulated extent.
fn plane_slice<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
    controller: &str,
    design: &Design<NX, NU>,
    bound: &Bound,
    region: &Region,
    settings: &SimSettings<NX>,
) -> Result<PlaneSlice, CertifyError> {
    let (roll, rate) = (
        bound.roll_deg.to_radians(),
        bound.roll_rate_deg_s.to_radians(),
    );
    let search = RecoverySearch {
        initial_guess: 0.5,
        max_magnitude: PLANE_CAP,
        min_magnitude: 1e-3,
        tolerance: 0.005,
        max_simulations: 40,
    };
    let point = |s: f64, d: &SVector<f64, NX>| {
        [
            (s * d[state::ROLL]).to_degrees(),
            (s * d[state::ROLL_RATE]).to_degrees(),
        ]
    };
    let direction = |theta: f64| {
        let mut d = SVector::<f64, NX>::zeros();
        d[state::ROLL] = roll * theta.cos();
        d[state::ROLL_RATE] = rate * theta.sin();
        d
    };
    // The closed forms on a fine grid (the certified ellipse can be thin), the
    // simulations on a coarser one.
    let (mut bound_half, mut certified_half, mut simulated_half) =
        (Vec::new(), Vec::new(), Vec::new());
    for k in 0..CLOSED_FORM_DIRECTIONS {
        let d = direction(std::f64::consts::PI * k as f64 / CLOSED_FORM_DIRECTIONS as f64);
        let dv = DVector::from_column_slice(d.as_slice());
        bound_half.push(point(region.extent_along(&dv).min(PLANE_CAP), &d));
        let certified = match &design.sdp {
            Ok(e) => e.extent_along(&dv)?,
            Err(_) => design.criterion.region.extent_along(&dv)?,
        };
        certified_half.push(point(certified, &d));
    }
    for k in 0..PLANE_DIRECTIONS {
        let d = direction(std::f64::consts::PI * k as f64 / PLANE_DIRECTIONS as f64);
        let simulated = max_recoverable_converging_along(
            model,
            &design.feedback,
            &SVector::zeros(),
            &d,
            settings,
            &design.criterion,
            &search,
        )?;
        simulated_half.push(point(simulated.recovered, &d));
    }
    let around = |half: Vec<[f64; 2]>| -> Vec<[f64; 2]> {
        let mirrored: Vec<[f64; 2]> = half.iter().map(|p| [-p[0], -p[1]]).collect();
        half.into_iter().chain(mirrored).collect()
    };
    Ok(PlaneSlice {
        bound: around(bound_half),
        certified: around(certified_half),
        simulated: around(simulated_half),
        controller: controller.to_owned(),
        certified_by: if design.sdp.is_ok() {
            "SDP (saturated loop)"
        } else {
            "closed form (unsaturated loop)"
        },
    })
}

/// How a row's inputs do work, for the effort figures of the edge run.
#[derive(Clone, Copy)]
enum Actuation<const NU: usize> {
    /// The motor model: the crate's metrics (peak voltage, motor torque times pendulum
    /// rate).
    Motor,
    /// Torque inputs, each driving the rate at the given state index: the peak torque
    /// over all of them, the energy summed.
    Torques([usize; NU]),
}

/// The effort of a run: peak |input|, peak |rate of the first actuated coordinate|, J.
fn effort<const NX: usize, const NU: usize>(
    edge: &SimResult<NX, NU>,
    actuation: Actuation<NU>,
) -> (f64, f64, f64) {
    let m = &edge.metrics;
    match actuation {
        Actuation::Motor => (
            m.peak_voltage_v.unwrap_or(m.peak_torque_nm),
            m.peak_pendulum_rate_rad_s,
            m.energy_j,
        ),
        Actuation::Torques(rates) => {
            let t = &edge.trajectory;
            let power =
                |k: usize| -> f64 { (0..NU).map(|j| (t.u[k][j] * t.x[k][rates[j]]).abs()).sum() };
            let n = t.t_s.len().min(t.x.len()).min(t.u.len());
            let energy = (1..n)
                .map(|k| 0.5 * (power(k - 1) + power(k)) * (t.t_s[k] - t.t_s[k - 1]))
                .sum();
            let peak_input = t.u[..n].iter().map(|u| u.amax()).fold(0.0, f64::max);
            let peak_rate = t.x[..n]
                .iter()
                .map(|x| x[rates[0]].abs())
                .fold(0.0, f64::max);
            (peak_input, peak_rate, energy)
        }
    }
}

/// One controller's figures: both searches, the certified extent, the edge run.
fn recovery_of<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    name: &str,
    model: &M,
    design: &Design<NX, NU>,
    settings: &SimSettings<NX>,
    actuation: Actuation<NU>,
    bound_deg_s: f64,
) -> Result<ControllerRecovery, CertifyError> {
    let Design {
        feedback,
        criterion,
        sdp,
    } = design;
    let search = RecoverySearch {
        max_magnitude: 4.0,
        tolerance: 0.05f64.to_radians(),
        ..RecoverySearch::default()
    };
    let base = SVector::<f64, NX>::zeros();
    let recovery = RecoveryCriteria::default();
    let settled = max_recoverable(
        model,
        feedback,
        &base,
        Disturbance::RollRate,
        settings,
        &recovery,
        &search,
    )?;
    let converges = max_recoverable_converging(
        model,
        feedback,
        &base,
        Disturbance::RollRate,
        settings,
        criterion,
        &search,
    )?;
    let mut x0 = base;
    x0[state::ROLL_RATE] = converges.recovered;
    let edge_settings = SimSettings {
        duration_s: criterion.horizon_s(settings.duration_s),
        ..*settings
    };
    let edge = simulate_judged(model, feedback, &x0, &edge_settings, &recovery)?;
    let certified = criterion
        .region
        .extent_along_state(state::ROLL_RATE)?
        .to_degrees();
    let (peak_input, peak_rate, energy_j) = effort(&edge, actuation);
    let sdp_deg_s = sdp
        .as_ref()
        .ok()
        .and_then(|e| e.roll_rate_extent)
        .map(f64::to_degrees);
    Ok(ControllerRecovery {
        controller: name.to_owned(),
        settled_deg_s: settled.recovered.to_degrees(),
        converges_deg_s: converges.recovered.to_degrees(),
        settled_fraction: settled.recovered.to_degrees() / bound_deg_s,
        converges_fraction: converges.recovered.to_degrees() / bound_deg_s,
        certified_deg_s: certified,
        certified_fraction: certified / bound_deg_s,
        certified_sdp_deg_s: sdp_deg_s,
        certified_sdp_fraction: sdp_deg_s.map(|c| c / bound_deg_s),
        sdp_note: sdp.as_ref().err().cloned(),
        peak_input,
        peak_pendulum_rate_deg_s: peak_rate.to_degrees(),
        energy_j,
    })
}

/// Bryson's weights of the motor models (see the module docs).
fn motor_bryson() -> Result<(Vec<f64>, Vec<f64>), CertifyError> {
    Ok(bryson_weights(
        &[
            5f64.to_radians(),
            30f64.to_radians(),
            90f64.to_radians(),
            330f64.to_radians(),
            6.0,
        ],
        &[30.0],
    )?)
}

/// A pendulum row on a preset's motor model.
fn pendulum_row<B>(
    mechanism: &'static str,
    preset_name: &str,
    model: &WithMotor<B>,
    paper_weights: Option<(Vec<f64>, f64)>,
    limit: f64,
) -> Result<MechanismRow, CertifyError>
where
    WithMotor<B>: Model<5, 1>,
{
    let (bound, region) = bound_of(model, limit)?;
    let settings = SimSettings::motor_model(5.0, limit);
    let plant = sampled_plant(model)?;
    let options = CertifyOptions::within_linearization(true);
    let (q, r) = motor_bryson()?;
    let bryson = dlqr_design(model, &plant, (&q, &r), limit, &options)?;
    let mut designs = vec![("DLQR (Bryson)", bryson)];
    if let Some((q, r)) = paper_weights {
        designs.push((
            "paper DLQR",
            dlqr_design(model, &plant, (&q, &[r]), limit, &options)?,
        ));
    }
    let mut notes = Vec::new();
    match region_maximizing_design(&plant, limit, &options)? {
        Ok(d) => designs.push(("region-maximizing (SDP)", d)),
        Err(why) => notes.push(format!("no region-maximizing gain: {why}")),
    }
    finish_row(
        (mechanism, preset_name, format!("DC motor, {limit} V")),
        model,
        (bound, region),
        designs,
        &settings,
        Actuation::Motor,
        notes,
    )
}

/// A row from its designs: each one's recovery, the plane of the first.
fn finish_row<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    (mechanism, bicycle, input): (&'static str, &str, String),
    model: &M,
    (bound, region): (Bound, Region),
    designs: Vec<(&str, Design<NX, NU>)>,
    settings: &SimSettings<NX>,
    actuation: Actuation<NU>,
    mut notes: Vec<String>,
) -> Result<MechanismRow, CertifyError> {
    let mut controllers = Vec::new();
    for (name, design) in &designs {
        controllers.push(recovery_of(
            name,
            model,
            design,
            settings,
            actuation,
            bound.roll_rate_deg_s,
        )?);
        if let Err(why) = &design.sdp {
            notes.push(format!("{name}: no SDP certificate: {why}"));
        }
    }
    let (first_name, first) = designs.first().ok_or(CertifyError::InvalidArgument {
        what: "designs",
        reason: "a row needs at least one controller".into(),
    })?;
    let plane = plane_slice(model, first_name, first, &bound, &region, settings)?;
    Ok(MechanismRow {
        mechanism,
        bicycle: bicycle.to_owned(),
        input,
        bound,
        controllers,
        plane,
        notes,
    })
}

/// A row on the benchmark bicycle at standstill, torque inputs of
/// [`STEER_TORQUE_LIMIT_NM`] each, the DLQR with Bryson's weights `max_state` and the
/// limit as each input's maximum.
fn benchmark_row<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    mechanism: &'static str,
    bicycle: &str,
    model: &M,
    max_state: &[f64],
    rates: [usize; NU],
    pendulum: bool,
) -> Result<MechanismRow, CertifyError> {
    let (bound, region) = bound_of(model, STEER_TORQUE_LIMIT_NM)?;
    let (q, r) = bryson_weights(max_state, &[STEER_TORQUE_LIMIT_NM; NU])?;
    let settings = SimSettings::torque_model(5.0, STEER_TORQUE_LIMIT_NM);
    let plant = sampled_plant(model)?;
    let options = CertifyOptions::within_linearization(pendulum);
    let limit = STEER_TORQUE_LIMIT_NM;
    let mut designs = vec![(
        "DLQR (Bryson)",
        dlqr_design(model, &plant, (&q, &r), limit, &options)?,
    )];
    let mut notes = Vec::new();
    match region_maximizing_design(&plant, limit, &options)? {
        Ok(d) => designs.push(("region-maximizing (SDP)", d)),
        Err(why) => notes.push(format!("no region-maximizing gain: {why}")),
    }
    finish_row(
        (
            mechanism,
            bicycle,
            format!("torque, {STEER_TORQUE_LIMIT_NM} N m on each input"),
        ),
        model,
        (bound, region),
        designs,
        &settings,
        Actuation::Torques(rates),
        notes,
    )
}

/// The comparison (see the module docs). Takes some seconds: two searches per
/// controller, each some tens of nonlinear runs.
///
/// # Errors
/// A preset that does not load, or any error of the models, designs and searches.
pub fn mechanism_comparison() -> Result<MechanismComparison, CertifyError> {
    let mut rows = Vec::new();
    for name in ["small-bike-lateral", "large-bike-lateral"] {
        let preset = builtin_preset(name)?;
        let BikeParams::Lateral(p) = preset.bike else {
            continue;
        };
        let model = WithMotor::new(LateralBike::new(p), preset.motor);
        let paper = preset.dlqr.as_ref().map(|d| (d.q_diag.clone(), d.r));
        rows.push(pendulum_row(
            "lateral pendulum",
            name,
            &model,
            paper,
            preset.motor.voltage_limit_v,
        )?);
    }
    let preset = builtin_preset("small-bike-vertical")?;
    if let BikeParams::Vertical(p) = preset.bike {
        let model = WithMotor::new(VerticalBike::new(p), preset.motor);
        rows.push(pendulum_row(
            "vertical pendulum",
            "small-bike-vertical",
            &model,
            None,
            preset.motor.voltage_limit_v,
        )?);
    }
    // The benchmark bicycle: the handlebar alone, the large bicycle's 17 kg lateral
    // pendulum added to its rear frame, and both.
    let benchmark = WhippleParams::benchmark();
    let handlebar = HandlebarBike(WhippleBike::new(benchmark, 0.0)?);
    let deg = f64::to_radians;
    rows.push(benchmark_row(
        "handlebar",
        BENCHMARK,
        &handlebar,
        &[deg(5.0), deg(30.0), deg(30.0), deg(300.0)],
        [3],
        false,
    )?);
    let BikeParams::Lateral(pendulum) = builtin_preset("large-bike-lateral")?.bike else {
        return Err(CertifyError::InvalidArgument {
            what: "large-bike-lateral",
            reason: "the preset is not a lateral-pendulum bicycle".into(),
        });
    };
    let six = [
        deg(5.0),
        deg(30.0),
        deg(90.0),
        deg(330.0),
        deg(30.0),
        deg(300.0),
    ];
    let with_pendulum =
        WhipplePendulum::standstill(&benchmark, &pendulum, [WhippleActuator::PendulumTorque])?;
    let bicycle = "Whipple benchmark + large-bike-lateral's pendulum, standstill";
    rows.push(benchmark_row(
        "lateral pendulum",
        bicycle,
        &with_pendulum,
        &six,
        [state::PENDULUM_RATE],
        true,
    )?);
    let both = WhipplePendulum::standstill(
        &benchmark,
        &pendulum,
        [
            WhippleActuator::PendulumTorque,
            WhippleActuator::SteerTorque,
        ],
    )?;
    rows.push(benchmark_row(
        "lateral pendulum + handlebar",
        bicycle,
        &both,
        &six,
        [state::PENDULUM_RATE, STEER_RATE_OF_SIX],
        true,
    )?);
    Ok(MechanismComparison {
        rows,
        missing: vec![
            "the MPC's column (the daemon's MPC is measured on its own, see BENCHMARKS.md)",
        ],
    })
}

impl MechanismComparison {
    /// The table as Markdown: one line per (mechanism, controller), then each row's
    /// notes and what is not in the table.
    pub fn to_markdown(&self) -> String {
        let mut out = String::from(
            "| mechanism | bicycle | input | bound (roll rate / roll) | controller | certified: linear region / SDP | settled | converges | at the edge: peak input, pendulum rate, energy |\n|---|---|---|---|---|---:|---:|---:|---|\n",
        );
        let percent = |v: f64, f: f64| format!("{v:.2} deg/s ({:.0} %)", 100.0 * f);
        for row in &self.rows {
            for c in &row.controllers {
                let sdp = match (c.certified_sdp_deg_s, c.certified_sdp_fraction) {
                    (Some(v), Some(f)) => percent(v, f),
                    _ => "-".to_owned(),
                };
                out.push_str(&format!(
                    "| {} | {} | {} | {:.1} deg/s / {:.2} deg ({}) | {} | {} / {} | {} | {} | {:.1}, {:.0} deg/s, {:.2} J |\n",
                    row.mechanism,
                    row.bicycle,
                    row.input,
                    row.bound.roll_rate_deg_s,
                    row.bound.roll_deg,
                    row.bound.kind,
                    c.controller,
                    percent(c.certified_deg_s, c.certified_fraction),
                    sdp,
                    percent(c.settled_deg_s, c.settled_fraction),
                    percent(c.converges_deg_s, c.converges_fraction),
                    c.peak_input,
                    c.peak_pendulum_rate_deg_s,
                    c.energy_j,
                ));
            }
        }
        out.push('\n');
        for row in &self.rows {
            for note in &row.notes {
                out.push_str(&format!("- {}, {}: {note}\n", row.mechanism, row.bicycle));
            }
        }
        for m in &self.missing {
            out.push_str(&format!("- Not in the table yet: {m}.\n"));
        }
        out
    }
}
