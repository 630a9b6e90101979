//! The DLQR with voltage clipping against the constrained MPC, on the nonlinear
//! motor-driven lateral-pendulum bicycle, from a roll-rate kick.
//!
//! Both controllers are designed on the same plant (the nonlinear model linearized
//! upright and discretized with zero-order hold at the controller period) with the same
//! weights `Q`, `R`; the MPC's terminal weight is the DLQR's Riccati solution, so the two
//! differ only where the 30 V limit (or a state box) is active. The loop is written here
//! on purpose, small and fixed: RK4 at `integrator_dt_s`, the controller sampling the
//! exact state every `controller_dt_s` and holding its voltage (ZOH), the voltage
//! clipped to the supply limit before it reaches the motor.
//!
//! A run counts as **recovered** with the criteria of the crate's recovery search
//! (same defaults): it never exceeds `max_roll_rad` (45 deg), the state stays finite,
//! and over the last `final_window_s` (1 s) of the horizon every controller sample has
//! `|roll| <= 0.5 deg` and `|roll rate| <= 2 deg/s`.

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector1, Vector5};
use standstill_dynamics::{BikeParams, LateralBike, Preset, WithMotor, rk4_step, state};

use crate::ControlError;
use crate::constrained::invariant::{InvariantEllipsoid, invariant_ellipsoid};
use crate::constrained::mpc::{Mpc, MpcSettings, StateBound};
use crate::digital::{bryson_weights, digital_lqr};

/// Where the weights `Q` (diagonal) and `R` of both controllers come from.
#[derive(Debug, Clone, PartialEq)]
pub enum WeightRule {
    /// The paper's DLQR weights, as the preset records them
    /// (`Q = diag(5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7)`, `R = 2.2404`).
    Paper,
    /// Bryson's rule: `Q_ii = 1 / max_i^2`, `R = 1 / max_voltage^2`, with the maxima
    /// given in the state's units (rad, rad/s, N m).
    Bryson {
        /// Acceptable magnitude of each state `[roll, roll_rate, pendulum_angle,
        /// pendulum_rate, motor_torque]`.
        state_maxima: [f64; 5],
        /// Acceptable voltage, V.
        voltage_max_v: f64,
    },
}

impl WeightRule {
    /// Bryson's rule with maxima read off the paper's own figures: roll 5 deg, roll rate
    /// 30 deg/s (its largest kick), pendulum angle 90 deg (pendulum across the frame),
    /// pendulum rate 330 deg/s (its reported peak), motor torque 6 N m (its torque
    /// limit), voltage 30 V (the supply).
    pub fn bryson_from_paper_figures() -> Self {
        WeightRule::Bryson {
            state_maxima: [
                5f64.to_radians(),
                30f64.to_radians(),
                90f64.to_radians(),
                330f64.to_radians(),
                6.0,
            ],
            voltage_max_v: 30.0,
        }
    }
}

/// The plant, the weights and the loop of a comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct ComparisonSettings {
    /// The bicycle (must be a lateral-pendulum preset with a motor).
    pub preset: Preset,
    /// The weights of both controllers.
    pub weights: WeightRule,
    /// Controller period, s (the paper: 0.01 s).
    pub controller_dt_s: f64,
    /// RK4 step of the plant, s (must divide the controller period).
    pub integrator_dt_s: f64,
    /// Simulated time, s.
    pub horizon_s: f64,
    /// MPC horizon, ticks.
    pub mpc_horizon: usize,
    /// State boxes of the MPC (empty: the voltage box alone).
    pub mpc_state_bounds: Vec<StateBound>,
    /// |roll| beyond which the bicycle has fallen, rad.
    pub max_roll_rad: f64,
    /// Final window that must be upright, s.
    pub final_window_s: f64,
    /// |roll| allowed in the final window, rad.
    pub roll_tolerance_rad: f64,
    /// |roll rate| allowed in the final window, rad/s.
    pub roll_rate_tolerance_rad_s: f64,
    /// Upper end of the kick search, rad/s.
    pub max_kick_rad_s: f64,
    /// Width at which the kick bisection stops, rad/s.
    pub kick_tolerance_rad_s: f64,
}

impl ComparisonSettings {
    /// The paper's loop (0.01 s ZOH, RK4 at 1 ms, 5 s), an MPC horizon of 20 ticks, no
    /// state boxes, the recovery criteria's defaults, kicks searched up to 200 deg/s to
    /// 0.1 deg/s.
    pub fn new(preset: Preset, weights: WeightRule) -> Self {
        Self {
            preset,
            weights,
            controller_dt_s: 0.01,
            integrator_dt_s: 1e-3,
            horizon_s: 5.0,
            mpc_horizon: 20,
            mpc_state_bounds: Vec::new(),
            max_roll_rad: 45f64.to_radians(),
            final_window_s: 1.0,
            roll_tolerance_rad: 0.5f64.to_radians(),
            roll_rate_tolerance_rad_s: 2f64.to_radians(),
            max_kick_rad_s: 200f64.to_radians(),
            kick_tolerance_rad_s: 0.1f64.to_radians(),
        }
    }
}

/// What one closed-loop run did.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopRun {
    /// The initial roll rate, rad/s.
    pub kick_rad_s: f64,
    /// Largest |roll|, rad.
    pub peak_roll_rad: f64,
    /// |roll| at the end (or when the run stopped), rad.
    pub final_roll_rad: f64,
    /// Largest |pendulum rate|, rad/s.
    pub peak_pendulum_rate_rad_s: f64,
    /// Largest |applied voltage|, V.
    pub peak_voltage_v: f64,
    /// Whether the run recovered (see the module docs).
    pub recovered: bool,
    /// When the bicycle fell or the state blew up, s.
    pub fell_at_s: Option<f64>,
    /// Controller ticks at which the MPC was not solved and its fallback was applied
    /// (always 0 for the DLQR).
    pub fallback_ticks: usize,
}

/// One controller's figures in a comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerComparison {
    /// The run from the preset's study kick.
    pub study_run: ClosedLoopRun,
    /// The largest kick found to recover, rad/s.
    pub largest_recovered_kick_rad_s: f64,
    /// The smallest kick found to fail, rad/s (`None`: even `max_kick_rad_s` recovered).
    pub smallest_failed_kick_rad_s: Option<f64>,
    /// The run from the largest recovered kick.
    pub largest_run: ClosedLoopRun,
    /// The run from the smallest failed kick (it says whether the bicycle fell or only
    /// did not settle within the horizon).
    pub failed_run: Option<ClosedLoopRun>,
}

/// The result of [`compare_mpc_dlqr`].
#[derive(Debug, Clone, PartialEq)]
pub struct MpcDlqrComparison {
    /// The study kick, rad/s (the preset's DLQR study, 20 deg/s for the paper's bike).
    pub study_kick_rad_s: f64,
    /// The DLQR gain `K` (1 x 5).
    pub gain: DMatrix<f64>,
    /// The DLQR with clipping.
    pub dlqr: ControllerComparison,
    /// The MPC.
    pub mpc: ControllerComparison,
    /// The certified invariant ellipsoid of the clipped DLQR on the linearized plant
    /// (with `Q_p = Q + K' R K`, so `P` is the DARE solution).
    pub ellipsoid: InvariantEllipsoid,
    /// The ellipsoid's largest roll rate alone, rad/s.
    pub certified_roll_rate_rad_s: f64,
    /// The ellipsoid's largest roll angle alone, rad.
    pub certified_roll_rad: f64,
    /// The largest roll rate alone from which the linearized loop never saturates (the
    /// maximal output-admissible set along the roll rate; it contains the ellipsoid's),
    /// rad/s.
    pub admissible_roll_rate_rad_s: f64,
}

/// The discretized linear plant and weights of a comparison.
#[derive(Debug, Clone)]
struct Design {
    plant: WithMotor<LateralBike>,
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    /// The DLQR gain on `(ad, bd)`, from [`digital_lqr`].
    k: DMatrix<f64>,
    voltage_limit_v: f64,
    ticks_per_control: usize,
}

fn design(settings: &ComparisonSettings) -> Result<Design, ControlError> {
    let BikeParams::Lateral(params) = settings.preset.bike else {
        return Err(ControlError::InvalidArgument {
            what: "preset",
            reason: format!(
                "`{}` is not a lateral-pendulum bicycle",
                settings.preset.name
            ),
        });
    };
    for (what, v) in [
        ("controller_dt_s", settings.controller_dt_s),
        ("integrator_dt_s", settings.integrator_dt_s),
        ("horizon_s", settings.horizon_s),
        ("max_roll_rad", settings.max_roll_rad),
        ("max_kick_rad_s", settings.max_kick_rad_s),
        ("kick_tolerance_rad_s", settings.kick_tolerance_rad_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ControlError::InvalidArgument {
                what,
                reason: format!("must be positive and finite, got {v}"),
            });
        }
    }
    let ratio = settings.controller_dt_s / settings.integrator_dt_s;
    let ticks_per_control = ratio.round() as usize;
    if ticks_per_control == 0 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
        return Err(ControlError::InvalidArgument {
            what: "integrator_dt_s",
            reason: format!(
                "must divide the controller period {} s, got {} s",
                settings.controller_dt_s, settings.integrator_dt_s
            ),
        });
    }
    let plant = WithMotor::new(LateralBike::new(params), settings.preset.motor);
    let (q_diag, r) = match &settings.weights {
        WeightRule::Paper => {
            let study = settings
                .preset
                .dlqr
                .as_ref()
                .ok_or(ControlError::InvalidArgument {
                    what: "weights",
                    reason: format!(
                        "preset `{}` has no DLQR study to take the paper's weights from",
                        settings.preset.name
                    ),
                })?;
            if study.q_diag.len() != 5 {
                return Err(ControlError::Shape {
                    what: format!(
                        "the preset's q_diag has {} entries, need 5",
                        study.q_diag.len()
                    ),
                });
            }
            (study.q_diag.clone(), study.r)
        }
        WeightRule::Bryson {
            state_maxima,
            voltage_max_v,
        } => {
            if state_maxima.len() != 5 {
                return Err(ControlError::Shape {
                    what: format!(
                        "Bryson state maxima: {} entries, need 5",
                        state_maxima.len()
                    ),
                });
            }
            let (q, r) = bryson_weights(state_maxima, &[*voltage_max_v])?;
            (q, r[0])
        }
    };
    let q = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from_column_slice(&q_diag));
    let r = SMatrix::<f64, 1, 1>::new(r);
    let lqr = digital_lqr(
        &plant,
        &Vector5::zeros(),
        &Vector1::zeros(),
        settings.controller_dt_s,
        &q,
        &r,
    )?;
    let dynamic = |m: &[f64], rows: usize, cols: usize| DMatrix::from_column_slice(rows, cols, m);
    Ok(Design {
        plant,
        ad: dynamic(lqr.a.as_slice(), 5, 5),
        bd: dynamic(lqr.b.as_slice(), 5, 1),
        q: dynamic(q.as_slice(), 5, 5),
        r: dynamic(r.as_slice(), 1, 1),
        k: dynamic(lqr.k.as_slice(), 1, 5),
        voltage_limit_v: settings.preset.motor.voltage_limit_v,
        ticks_per_control,
    })
}

/// A control law of the loop: sampled state to (voltage, whether it is a fallback).
type Law<'a> = dyn FnMut(&SVector<f64, 5>) -> Result<(f64, bool), ControlError> + 'a;

/// The fixed loop: returns the run's figures. `law` maps the sampled state to a
/// voltage and whether that voltage is a fallback.
fn run(
    settings: &ComparisonSettings,
    d: &Design,
    kick_rad_s: f64,
    law: &mut Law<'_>,
) -> Result<ClosedLoopRun, ControlError> {
    let mut x = Vector5::new(0.0, kick_rad_s, 0.0, 0.0, 0.0);
    let ticks = (settings.horizon_s / settings.controller_dt_s).round() as usize;
    let window_start = settings.horizon_s - settings.final_window_s;
    let mut out = ClosedLoopRun {
        kick_rad_s,
        peak_roll_rad: 0.0,
        final_roll_rad: 0.0,
        peak_pendulum_rate_rad_s: 0.0,
        peak_voltage_v: 0.0,
        recovered: false,
        fell_at_s: None,
        fallback_ticks: 0,
    };
    let mut upright_in_window = true;
    let h = settings.integrator_dt_s;
    for tick in 0..=ticks {
        let t = tick as f64 * settings.controller_dt_s;
        let roll = x[state::ROLL].abs();
        out.peak_roll_rad = out.peak_roll_rad.max(roll);
        out.final_roll_rad = roll;
        out.peak_pendulum_rate_rad_s = out
            .peak_pendulum_rate_rad_s
            .max(x[state::PENDULUM_RATE].abs());
        if !x.iter().all(|v| v.is_finite()) || roll > settings.max_roll_rad {
            out.fell_at_s = Some(t);
            return Ok(out);
        }
        if t >= window_start - 1e-12
            && (roll > settings.roll_tolerance_rad
                || x[state::ROLL_RATE].abs() > settings.roll_rate_tolerance_rad_s)
        {
            upright_in_window = false;
        }
        if tick == ticks {
            break;
        }
        let (v, fallback) = law(&x)?;
        let v = v.clamp(-d.voltage_limit_v, d.voltage_limit_v);
        if fallback {
            out.fallback_ticks += 1;
        }
        out.peak_voltage_v = out.peak_voltage_v.max(v.abs());
        let u = Vector1::new(v);
        for _ in 0..d.ticks_per_control {
            x = rk4_step(&d.plant, &x, &u, h);
        }
    }
    out.recovered = upright_in_window;
    Ok(out)
}

fn run_dlqr_with(
    settings: &ComparisonSettings,
    d: &Design,
    k: &DMatrix<f64>,
    kick_rad_s: f64,
) -> Result<ClosedLoopRun, ControlError> {
    let mut law = |x: &SVector<f64, 5>| {
        let v: f64 = -(0..5).map(|j| k[(0, j)] * x[j]).sum::<f64>();
        Ok((v, false))
    };
    run(settings, d, kick_rad_s, &mut law)
}

fn new_mpc(settings: &ComparisonSettings, d: &Design) -> Result<Mpc, ControlError> {
    let mut mpc_settings = MpcSettings::new(settings.mpc_horizon, vec![d.voltage_limit_v]);
    mpc_settings.state_bounds = settings.mpc_state_bounds.clone();
    Mpc::new(&d.ad, &d.bd, &d.q, &d.r, &mpc_settings)
}

fn run_mpc_with(
    settings: &ComparisonSettings,
    d: &Design,
    mpc: &mut Mpc,
    kick_rad_s: f64,
) -> Result<ClosedLoopRun, ControlError> {
    let mut sample = DVector::zeros(5);
    let mut law = |x: &SVector<f64, 5>| {
        sample.copy_from_slice(x.as_slice());
        let step = mpc.control(&sample)?;
        Ok((step.input[0], !step.status.is_solved()))
    };
    run(settings, d, kick_rad_s, &mut law)
}

/// One run of the clipped DLQR from a roll-rate kick (rad/s).
///
/// # Errors
/// [`ControlError::InvalidArgument`] for bad settings (a preset that is not a lateral
/// bike, non-positive periods, an integrator step that does not divide the controller
/// period), and what [`digital_lqr`] returns for the weights.
pub fn run_dlqr(
    settings: &ComparisonSettings,
    kick_rad_s: f64,
) -> Result<ClosedLoopRun, ControlError> {
    let d = design(settings)?;
    let k = d.k.clone();
    run_dlqr_with(settings, &d, &k, kick_rad_s)
}

/// One run of the MPC from a roll-rate kick (rad/s).
///
/// # Errors
/// As [`run_dlqr`], and what [`Mpc::new`] returns.
pub fn run_mpc(
    settings: &ComparisonSettings,
    kick_rad_s: f64,
) -> Result<ClosedLoopRun, ControlError> {
    let d = design(settings)?;
    let mut mpc = new_mpc(settings, &d)?;
    run_mpc_with(settings, &d, &mut mpc, kick_rad_s)
}

/// Largest recovered kick, smallest failed kick, and their runs.
type KickSearch = (f64, Option<f64>, ClosedLoopRun, Option<ClosedLoopRun>);

/// Bisection for the largest recovered kick in `[0, max_kick]`, assuming that recovery
/// is monotone in the kick (the search checks its two ends, not the whole interval).
fn largest_kick(
    settings: &ComparisonSettings,
    run_kick: &mut dyn FnMut(f64) -> Result<ClosedLoopRun, ControlError>,
) -> Result<KickSearch, ControlError> {
    let top = run_kick(settings.max_kick_rad_s)?;
    if top.recovered {
        return Ok((settings.max_kick_rad_s, None, top, None));
    }
    let mut lo_run = run_kick(0.0)?;
    if !lo_run.recovered {
        return Ok((0.0, Some(0.0), lo_run.clone(), Some(lo_run)));
    }
    let mut hi_run = top;
    let (mut lo, mut hi) = (0.0, settings.max_kick_rad_s);
    while hi - lo > settings.kick_tolerance_rad_s {
        let mid = 0.5 * (lo + hi);
        let r = run_kick(mid)?;
        if r.recovered {
            lo = mid;
            lo_run = r;
        } else {
            hi = mid;
            hi_run = r;
        }
    }
    Ok((lo, Some(hi), lo_run, Some(hi_run)))
}

/// Compares the clipped DLQR and the MPC on the nonlinear plant: the run from the
/// preset's DLQR study kick (20 deg/s for `small-bike-lateral`; the preset's pole-design
/// kick if it has no DLQR study), the largest recovered kick of each by bisection, and
/// the DLQR's certified invariant ellipsoid on the linearized plant.
///
/// # Example
/// ```no_run
/// use standstill_control::constrained::{ComparisonSettings, WeightRule, compare_mpc_dlqr};
/// let preset = standstill_dynamics::builtin_preset("small-bike-lateral")?;
/// let result = compare_mpc_dlqr(&ComparisonSettings::new(preset, WeightRule::Paper))?;
/// println!(
///     "largest kick: DLQR {:.1} deg/s, MPC {:.1} deg/s",
///     result.dlqr.largest_recovered_kick_rad_s.to_degrees(),
///     result.mpc.largest_recovered_kick_rad_s.to_degrees()
/// );
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// As [`run_dlqr`] and [`run_mpc`], and what [`invariant_ellipsoid`] returns.
pub fn compare_mpc_dlqr(settings: &ComparisonSettings) -> Result<MpcDlqrComparison, ControlError> {
    let d = design(settings)?;
    let k = d.k.clone();
    let study_kick_rad_s = settings
        .preset
        .dlqr
        .as_ref()
        .map(|s| s.initial_roll_rate_deg_s)
        .unwrap_or(settings.preset.design.initial_roll_rate_deg_s)
        .to_radians();

    let dlqr_study = run_dlqr_with(settings, &d, &k, study_kick_rad_s)?;
    let (dlqr_lo, dlqr_hi, dlqr_run, dlqr_failed) =
        largest_kick(settings, &mut |kick| run_dlqr_with(settings, &d, &k, kick))?;

    let mut mpc = new_mpc(settings, &d)?;
    let mpc_study = run_mpc_with(settings, &d, &mut mpc, study_kick_rad_s)?;
    let (mpc_lo, mpc_hi, mpc_run, mpc_failed) = largest_kick(settings, &mut |kick| {
        run_mpc_with(settings, &d, &mut mpc, kick)
    })?;

    let qp = &d.q + k.transpose() * &d.r * &k;
    let ellipsoid = invariant_ellipsoid(&d.ad, &d.bd, &k, &qp, &[d.voltage_limit_v], &[])?;
    let certified_roll_rate_rad_s = ellipsoid.extent_along_state(state::ROLL_RATE)?;
    let certified_roll_rad = ellipsoid.extent_along_state(state::ROLL)?;
    let mut roll_rate_direction = DVector::zeros(5);
    roll_rate_direction[state::ROLL_RATE] = 1.0;
    // 100 000 ticks (1000 s at 0.01 s) is far beyond any stable design's settling.
    let admissible_roll_rate_rad_s =
        ellipsoid.admissible_extent_along(&roll_rate_direction, 100_000)?;
    Ok(MpcDlqrComparison {
        study_kick_rad_s,
        gain: k,
        dlqr: ControllerComparison {
            study_run: dlqr_study,
            largest_recovered_kick_rad_s: dlqr_lo,
            smallest_failed_kick_rad_s: dlqr_hi,
            largest_run: dlqr_run,
            failed_run: dlqr_failed,
        },
        mpc: ControllerComparison {
            study_run: mpc_study,
            largest_recovered_kick_rad_s: mpc_lo,
            smallest_failed_kick_rad_s: mpc_hi,
            largest_run: mpc_run,
            failed_run: mpc_failed,
        },
        ellipsoid,
        certified_roll_rate_rad_s,
        certified_roll_rad,
        admissible_roll_rate_rad_s,
    })
}
