//! The estimator's design at start-up: the augmented model (the plant's five states,
//! the gyro's bias and the current sense's offset), the measurement model of the
//! sensors, their noise per sample at the driver's rate, the model's noise, and the
//! evidence that the filter and the loop around it work: the steady-state Kalman gain
//! at the sample rate (from the control crate's Riccati solver on the dual problem),
//! the time the bias and offset take to converge from a still bicycle, and the check
//! that plant, estimator and gain together are stable (the separation principle says
//! the closed loop's eigenvalues are the controller's and the estimator's; the check
//! computes them from the whole loop, sample by sample within each tick, rather than
//! trusting that).

use nalgebra::{DMatrix, SMatrix, Vector1, Vector5};
use standstill_control::Complex64;
use standstill_control::analysis::{eigenvalues, spectral_radius};
use standstill_control::estimation::dlqe;
use standstill_control::margins::LoopTransfer;
use standstill_dynamics::{GRAVITY_M_S2, expm, linearize};

use crate::ControllerError;
use crate::config::{LoadedConfig, SensorsConfig};
use crate::estimator::{
    BIAS, CURRENT_OFFSET, ESTIMATED_STATES, EstimatorParams, MEASUREMENTS, measurement,
};
use crate::gains::{Synthesis, eigenvalue_lines, plant};

/// The pendulum rate's standard deviation at the first sample, rad/s (the bicycle is
/// near rest when the daemon starts).
const INITIAL_PENDULUM_RATE_STD: f64 = 0.2;
/// The roll's standard deviation at the first sample, rad (from the accelerometer's
/// direction, which a roll acceleration tilts).
const INITIAL_ROLL_STD: f64 = 0.05;

/// The designed estimator and the evidence that the loop around it is stable.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorDesign {
    /// What the loop runs.
    pub params: EstimatorParams,
    /// The standard deviations of one sample's measurement noise the design assumed,
    /// in the order of [`measurement`] (SI units; the current's 0 when not measured).
    pub noise_std: [f64; MEASUREMENTS],
    /// Samples per tick the design assumed (the driver's rate over the loop's).
    pub samples_per_tick: usize,
    /// Eigenvalues of the steady-state filter's error dynamics per sample.
    pub estimator_eigenvalues: Vec<Complex64>,
    /// The steady-state filter's own prediction of its error after an update: the
    /// square roots of the diagonal of its posterior covariance, in the order of the
    /// estimated state.
    pub posterior_std: [f64; ESTIMATED_STATES],
    /// The time from the first sample of a still bicycle until the bias's and the
    /// offset's standard deviations are below their arming limits, s (`None`: not
    /// within a minute).
    pub convergence_time_s: Option<f64>,
    /// Eigenvalues of the whole loop over one tick: plant, estimator and gain (12
    /// states).
    pub closed_loop_eigenvalues: Vec<Complex64>,
    /// Their largest modulus (< 1: stable).
    pub spectral_radius: f64,
    /// The steady-state filter's update gain per sample (7 x the measurements used),
    /// from which [`EstimatorDesign::input_loop`] builds the loop at the plant input.
    pub update_gain: DMatrix<f64>,
}

/// The standard deviation of one sample of a sensor with white-noise density
/// `density` (per sqrt(Hz)) sampled at `sample_rate_hz`, its anti-aliasing filter at
/// half that rate.
pub fn sample_noise_std(density: f64, sample_rate_hz: f64) -> f64 {
    density * (sample_rate_hz / 2.0).sqrt()
}

/// The noise of one sample of each measurement, SI units, from the `[sensors]`
/// figures at `sample_rate_hz`.
pub fn measurement_noise_std(sensors: &SensorsConfig, sample_rate_hz: f64) -> [f64; MEASUREMENTS] {
    let gyro = sample_noise_std(
        sensors.gyro_noise_density_deg_s_rt_hz.to_radians(),
        sample_rate_hz,
    );
    let accel = sample_noise_std(
        sensors.accel_noise_density_ug_rt_hz * 1e-6 * GRAVITY_M_S2,
        sample_rate_hz,
    );
    // Quantization: uniform over one count.
    let count = std::f64::consts::TAU / f64::from(4 * sensors.encoder_lines);
    let encoder = count / 12f64.sqrt();
    let current = if sensors.current_measured {
        sensors.current_noise_a
    } else {
        0.0
    };
    [gyro, accel, encoder, current]
}

/// Designs the estimator of `loaded`'s `[sensors]` for the plant and gains of
/// `synthesis`, and checks the whole loop.
///
/// # Errors
/// [`ControllerError::Synthesis`] when the Riccati equation has no stabilizing
/// solution or an eigenvalue computation fails, [`ControllerError::UnstableClosedLoop`]
/// when plant, estimator and gain together are not stable.
pub fn design_estimator(
    loaded: &LoadedConfig,
    synthesis: &Synthesis,
) -> Result<EstimatorDesign, ControllerError> {
    let sensors = &loaded.config.sensors;
    let dt = synthesis.dt_s;
    let sample_period = 1.0 / sensors.sample_rate_hz;
    let kt = synthesis.torque_constant_nm_per_a();
    let h = sensors.imu_height_m;
    let model = plant(&synthesis.preset, &loaded.origin)?;
    let (ac, bc) = linearize(&model, &Vector5::zeros(), &Vector1::zeros());
    let synthesis_error = |step| move |source| ControllerError::Synthesis { step, source };

    let mut a = [[0.0; ESTIMATED_STATES]; ESTIMATED_STATES];
    let mut b = [0.0; ESTIMATED_STATES];
    for i in 0..5 {
        for (j, entry) in a[i].iter_mut().enumerate().take(5) {
            *entry = ac[(i, j)];
        }
        b[i] = bc[(i, 0)];
    }
    let mut c = [[0.0; ESTIMATED_STATES]; MEASUREMENTS];
    let mut d = [0.0; MEASUREMENTS];
    c[measurement::GYRO][1] = 1.0;
    c[measurement::GYRO][BIAS] = 1.0;
    // f_y = g sin(roll) - h roll_acc, linearized: g roll - h (Ac x + Bc u)[roll_rate].
    for j in 0..5 {
        c[measurement::ACCEL][j] = -h * ac[(1, j)];
    }
    c[measurement::ACCEL][0] += GRAVITY_M_S2;
    d[measurement::ACCEL] = -h * bc[(1, 0)];
    c[measurement::ENCODER][2] = 1.0;
    if sensors.current_measured {
        c[measurement::CURRENT][4] = 1.0 / kt;
        c[measurement::CURRENT][CURRENT_OFFSET] = 1.0;
    } else {
        // Without a current sense the offset is no quantity at all: a decaying mode
        // that nothing excites or measures, 0 throughout (a mode at 1 that no
        // measurement sees would leave the Riccati equation without a solution).
        a[CURRENT_OFFSET][CURRENT_OFFSET] = -1.0;
    }

    let noise_std = measurement_noise_std(sensors, sensors.sample_rate_hz);
    let mut process_noise = [0.0; ESTIMATED_STATES];
    process_noise[1] = sensors.model_roll_acc_noise_rad_s2_rt_hz.powi(2);
    process_noise[3] = sensors.model_pendulum_acc_noise_rad_s2_rt_hz.powi(2);
    process_noise[4] = sensors.model_torque_noise_nm_rt_s.powi(2);
    process_noise[BIAS] = sensors.gyro_bias_walk_deg_s_rt_s.to_radians().powi(2);
    process_noise[CURRENT_OFFSET] = if sensors.current_measured {
        sensors.current_offset_walk_a_rt_s.powi(2)
    } else {
        0.0
    };
    let count = std::f64::consts::TAU / f64::from(4 * sensors.encoder_lines);
    let initial_std = [
        INITIAL_ROLL_STD,
        sensors.initial_gyro_bias_deg_s.to_radians() + noise_std[measurement::GYRO],
        count,
        INITIAL_PENDULUM_RATE_STD,
        kt * (sensors.initial_current_offset_a + noise_std[measurement::CURRENT]),
        sensors.initial_gyro_bias_deg_s.to_radians(),
        if sensors.current_measured {
            sensors.initial_current_offset_a
        } else {
            0.0
        },
    ];
    let params = EstimatorParams {
        kind: sensors.estimator,
        dt_s: dt,
        sample_period_s: sample_period,
        // RK4 steps of at most 2 ms: accurate for the motor's and the pendulum's
        // time constants (tens of ms) at every loop rate.
        max_prediction_step_s: 0.002,
        imu_height_m: h,
        gravity_m_s2: GRAVITY_M_S2,
        torque_constant_nm_per_a: kt,
        a,
        b,
        c,
        d,
        noise_variance: noise_std.map(|s| s * s),
        process_noise,
        initial_std,
        push_gate_sigma: sensors.push_gate_sigma,
        push_roll_rate_rad_s: sensors.push_roll_rate_deg_s.to_radians(),
        current_measured: sensors.current_measured,
        innovation_limit: sensors.innovation_limit,
        innovation_window_s: sensors.innovation_window_s,
        imu_stuck_samples: sensors.imu_stuck_samples,
        gyro_range_rad_s: sensors.gyro_range_deg_s.to_radians(),
        accel_range_m_s2: sensors.accel_range_g * GRAVITY_M_S2,
        // Set from the steady state below.
        arm_gyro_bias_std_rad_s: f64::INFINITY,
        arm_current_offset_std_a: f64::INFINITY,
    };
    let discrete =
        DiscreteModel::of(&params, sample_period).map_err(|_| ControllerError::Synthesis {
            step: "the estimator's discrete model",
            source: standstill_control::ControlError::Inaccurate {
                what: "exp(A T) of the estimator's model",
                detail: "the matrix exponential failed".into(),
            },
        })?;
    let kalman = steady_state(&params, &discrete)
        .map_err(synthesis_error("the estimator's Riccati equation"))?;
    let mut params = params;
    // Settled (within the ratio of its steady state) or good enough, whichever comes
    // first.
    params.arm_gyro_bias_std_rad_s = (sensors.arm_settled_ratio * kalman.posterior_std[BIAS])
        .max(sensors.arm_gyro_bias_std_deg_s.to_radians());
    params.arm_current_offset_std_a = (sensors.arm_settled_ratio
        * kalman.posterior_std[CURRENT_OFFSET])
        .max(sensors.arm_current_offset_std_a);
    let samples_per_tick = (dt / sample_period).round().max(1.0) as usize;
    let closed = whole_loop(
        &params,
        &discrete,
        &kalman.gain,
        &synthesis.gains,
        samples_per_tick,
    );
    let closed_loop_eigenvalues =
        eigenvalues(&closed).map_err(synthesis_error("eigenvalues of the whole loop"))?;
    let rho =
        spectral_radius(&closed).map_err(synthesis_error("spectral radius of the whole loop"))?;
    if rho.is_nan() || rho >= 1.0 {
        return Err(ControllerError::UnstableClosedLoop {
            spectral_radius: rho,
            gains: synthesis.gains,
        });
    }
    Ok(EstimatorDesign {
        convergence_time_s: convergence_time(&params, &discrete),
        params,
        noise_std,
        samples_per_tick,
        estimator_eigenvalues: kalman.poles,
        posterior_std: kalman.posterior_std,
        closed_loop_eigenvalues,
        spectral_radius: rho,
        update_gain: kalman.gain,
    })
}

/// The augmented model over one sample period: `z+ = F z + G u`, and the process
/// noise's covariance over it.
struct DiscreteModel {
    f: DMatrix<f64>,
    g: DMatrix<f64>,
    q: DMatrix<f64>,
}

impl DiscreteModel {
    /// Zero-order hold of the continuous model at period `t`; `Q = diag(q) t`, as the
    /// filter predicts its covariance.
    fn of(params: &EstimatorParams, t: f64) -> Result<Self, standstill_dynamics::DynamicsError> {
        let n = ESTIMATED_STATES;
        // exp([[A, B], [0, 0]] t) holds exp(A t) and the integral of exp(A s) B.
        let mut m = DMatrix::zeros(n + 1, n + 1);
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] = params.a[i][j] * t;
            }
            m[(i, n)] = params.b[i] * t;
        }
        let e = expm(&m)?;
        Ok(Self {
            f: e.view((0, 0), (n, n)).into_owned(),
            g: e.view((0, n), (n, 1)).into_owned(),
            q: DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
                n,
                params.process_noise.iter().map(|q| q * t),
            )),
        })
    }
}

/// The steady-state Kalman filter's pieces, at the sample rate.
struct KalmanPieces {
    gain: DMatrix<f64>,
    poles: Vec<Complex64>,
    posterior_std: [f64; ESTIMATED_STATES],
}

/// The update gain, the error dynamics' eigenvalues and the posterior standard
/// deviations of the steady-state filter, by the discrete Riccati equation of the dual
/// problem (the filter's own covariance converges to its solution at rest).
fn steady_state(
    params: &EstimatorParams,
    model: &DiscreteModel,
) -> Result<KalmanPieces, standstill_control::ControlError> {
    let n = ESTIMATED_STATES;
    let ny = params.measurements_used();
    let c = DMatrix::from_fn(ny, n, |i, j| params.c[i][j]);
    let r = DMatrix::from_fn(ny, ny, |i, j| {
        if i == j {
            params.noise_variance[i]
        } else {
            0.0
        }
    });
    let kalman = dlqe(&model.f, &DMatrix::identity(n, n), &c, &model.q, &r, None)?;
    let posterior_std = std::array::from_fn(|i| kalman.p_updated[(i, i)].max(0.0).sqrt());
    Ok(KalmanPieces {
        gain: kalman.m.clone(),
        poles: kalman.poles.clone(),
        posterior_std,
    })
}

/// The time the filter's covariance, started at its initial one on a still bicycle,
/// takes to bring the bias's and the offset's standard deviations below their arming
/// limits, s; `None` when a minute does not. The same recursion the filter runs,
/// without the data (the covariance does not depend on it, but for pushes and the
/// encoder's edges, of which a still pendulum has none).
fn convergence_time(params: &EstimatorParams, model: &DiscreteModel) -> Option<f64> {
    let n = ESTIMATED_STATES;
    let f = SMatrix::<f64, ESTIMATED_STATES, ESTIMATED_STATES>::from_fn(|i, j| model.f[(i, j)]);
    let mut p = SMatrix::<f64, ESTIMATED_STATES, ESTIMATED_STATES>::from_fn(|i, j| {
        if i == j {
            params.initial_std[i].powi(2)
        } else {
            0.0
        }
    });
    let samples = (60.0 / params.sample_period_s).round() as usize;
    for k in 1..=samples {
        p = f * p * f.transpose();
        for i in 0..n {
            p[(i, i)] += params.process_noise[i] * params.sample_period_s;
        }
        for i in (0..params.measurements_used()).filter(|&i| i != measurement::ENCODER) {
            let h = nalgebra::SVector::<f64, ESTIMATED_STATES>::from(params.c[i]);
            let ph = p * h;
            let s = h.dot(&ph) + params.noise_variance[i];
            p -= ph * ph.transpose() / s;
        }
        let bias_ok = p[(BIAS, BIAS)].sqrt() <= params.arm_gyro_bias_std_rad_s;
        let offset_ok = !params.current_measured
            || p[(CURRENT_OFFSET, CURRENT_OFFSET)].sqrt() <= params.arm_current_offset_std_a;
        if bias_ok && offset_ok {
            return Some(k as f64 * params.sample_period_s);
        }
    }
    None
}

/// One tick of the linear loop from plant state `x` and estimate `z`: the command
/// `u = -K z[..5]`, then `samples` times the plant advances one sample period with the
/// voltage `v` (`None`: the command itself, the loop closed) and the estimator, told
/// the command, predicts and updates with the steady-state gain. Returns `[x[..5]; z]`.
/// Built from the same update the estimator runs, so it checks the loop that runs.
#[allow(clippy::too_many_arguments)]
fn loop_tick(
    params: &EstimatorParams,
    model: &DiscreteModel,
    gain: &DMatrix<f64>,
    gains: &[f64; 5],
    samples: usize,
    mut x: DMatrix<f64>,
    mut z: DMatrix<f64>,
    v: Option<f64>,
) -> DMatrix<f64> {
    let n = ESTIMATED_STATES;
    let ny = params.measurements_used();
    let c = DMatrix::from_fn(ny, n, |i, j| params.c[i][j]);
    let d = DMatrix::from_fn(ny, 1, |i, _| params.d[i]);
    let u: f64 = -(0..5).map(|i| gains[i] * z[i]).sum::<f64>();
    let v = v.unwrap_or(u);
    for _ in 0..samples {
        // The plant (its bias and offset stay 0: the truth is a constant offset).
        x = &model.f * &x + &model.g * v;
        x[BIAS] = 0.0;
        x[CURRENT_OFFSET] = 0.0;
        let prior = &model.f * &z + &model.g * u;
        let y = &c * &x + &d * v;
        z = &prior + gain * (y - &c * &prior - &d * u);
    }
    DMatrix::from_fn(5 + n, 1, |i, _| if i < 5 { x[i] } else { z[i - 5] })
}

/// The tick's matrix over the loop's states (the plant's five, the estimator's
/// seven): column `k` is [`loop_tick`] from the `k`-th unit state, with the plant's
/// voltage `v` (`None`: the loop closed).
fn loop_columns(
    params: &EstimatorParams,
    model: &DiscreteModel,
    gain: &DMatrix<f64>,
    gains: &[f64; 5],
    samples: usize,
    v: Option<f64>,
) -> DMatrix<f64> {
    let n = ESTIMATED_STATES;
    let mut columns = DMatrix::zeros(5 + n, 5 + n);
    for k in 0..5 + n {
        let mut x = DMatrix::zeros(n, 1);
        let mut z = DMatrix::zeros(n, 1);
        if k < 5 {
            x[k] = 1.0;
        } else {
            z[k - 5] = 1.0;
        }
        let column = loop_tick(params, model, gain, gains, samples, x, z, v);
        columns.set_column(k, &column.column(0));
    }
    columns
}

/// The linear loop of plant `x`, estimator `z` and gain over one tick, closed: the
/// voltage `u = -K z[..5]` held while the plant and the estimator advance `samples`
/// sample periods.
fn whole_loop(
    params: &EstimatorParams,
    model: &DiscreteModel,
    gain: &DMatrix<f64>,
    gains: &[f64; 5],
    samples: usize,
) -> DMatrix<f64> {
    loop_columns(params, model, gain, gains, samples, None)
}

/// The loop broken at the plant's input, the motor voltage, over one tick: the plant
/// gets the voltage `v` from outside, the estimator (told the voltage it commanded,
/// `u = -K z[..5]`) and the gain make `u`, and the loop transfer's output is `-u`, so
/// that closing it by `v = -(-u)` is the loop that runs. States: the plant's five and
/// the estimator's seven, as in [`whole_loop`]; the input's column is the tick with
/// `v = 1` from rest, the states' columns the tick with `v = 0`.
fn input_loop(
    params: &EstimatorParams,
    model: &DiscreteModel,
    gain: &DMatrix<f64>,
    gains: &[f64; 5],
    samples: usize,
) -> Result<LoopTransfer, standstill_control::ControlError> {
    let n = ESTIMATED_STATES;
    let a = loop_columns(params, model, gain, gains, samples, Some(0.0));
    let rest = DMatrix::zeros(n, 1);
    let b = loop_tick(
        params,
        model,
        gain,
        gains,
        samples,
        rest.clone(),
        rest,
        Some(1.0),
    );
    let c_loop = DMatrix::from_fn(1, 5 + n, |_, j| {
        if (5..10).contains(&j) {
            gains[j - 5]
        } else {
            0.0
        }
    });
    LoopTransfer::new(a, b, c_loop, 0.0, Some(params.dt_s))
}

impl EstimatorDesign {
    /// The loop at the plant's input with this estimator and the gain row `gains` (the
    /// DLQR's, or the MPC's unconstrained law near upright), over one tick: `L(z)` of
    /// the compensator (estimator and gain) times the plant, SISO, period `dt`.
    ///
    /// # Errors
    /// [`ControllerError::Synthesis`] when the discrete model cannot be made.
    pub fn input_loop(&self, gains: &[f64; 5]) -> Result<LoopTransfer, ControllerError> {
        let step = "the loop at the plant input";
        let model = DiscreteModel::of(&self.params, self.params.sample_period_s).map_err(|e| {
            ControllerError::Synthesis {
                step,
                source: e.into(),
            }
        })?;
        input_loop(
            &self.params,
            &model,
            &self.update_gain,
            gains,
            self.samples_per_tick,
        )
        .map_err(|source| ControllerError::Synthesis { step, source })
    }

    /// A human-readable report: the assumed noise, the estimator's poles, its
    /// convergence and the whole loop's poles.
    pub fn report(&self) -> String {
        let [gyro, accel, encoder, current] = self.noise_std;
        let mut out = format!(
            "estimator: extended Kalman filter (7 states: the plant's, the gyro bias, the current offset), {} samples a tick\n  noise per sample: gyro {:.3e} rad/s, accel {:.3e} m/s^2, encoder {:.3e} rad, current {}\n  converges (bias sigma <= {:.3} deg/s{}) {}\nestimator eigenvalues (per sample):\n",
            self.samples_per_tick,
            gyro,
            accel,
            encoder,
            if self.params.current_measured {
                format!("{current:.3e} A")
            } else {
                "not measured (from the model)".to_string()
            },
            self.params.arm_gyro_bias_std_rad_s.to_degrees(),
            if self.params.current_measured {
                format!(
                    ", offset sigma <= {:.1} mA",
                    1e3 * self.params.arm_current_offset_std_a
                )
            } else {
                String::new()
            },
            match self.convergence_time_s {
                Some(t) => format!("{t:.2} s after the first sample of a still bicycle"),
                None => "not within a minute".to_string(),
            }
        );
        out.push_str(&eigenvalue_lines(&self.estimator_eigenvalues));
        out.push_str("eigenvalues of plant, estimator and gain together (per tick):\n");
        out.push_str(&eigenvalue_lines(&self.closed_loop_eigenvalues));
        out.push_str(&format!(
            "spectral radius {:.6} < 1: the loop with the estimator is stable",
            self.spectral_radius
        ));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, SensorMode};
    use crate::gains::{margin_lines, synthesize};
    use standstill_control::margins::stability_margins;
    use standstill_control::riccati::dlqr;

    fn loaded() -> LoadedConfig {
        let mut config = Config::default();
        config.sensors.mode = SensorMode::Raw;
        LoadedConfig {
            config,
            origin: "test".into(),
            base_dir: ".".into(),
        }
    }

    /// Every eigenvalue of `a` has one of `b` within `tol` (relative to 1), and the
    /// counts agree.
    fn same_spectrum(a: &[Complex64], b: &[Complex64], tol: f64) -> bool {
        a.len() == b.len()
            && a.iter().all(|z| b.iter().any(|w| (z - w).norm() <= tol))
            && b.iter().all(|z| a.iter().any(|w| (z - w).norm() <= tol))
    }

    #[test]
    fn the_loop_at_the_plant_input_closes_to_the_whole_loop() {
        // An independent oracle: the whole loop of the start-up check, built with one
        // voltage for plant and estimator, has the eigenvalues of L's realization closed
        // by negative unit feedback.
        let loaded = loaded();
        let synthesis = synthesize(&loaded).expect("gains");
        let design = design_estimator(&loaded, &synthesis).expect("estimator");
        let l = design.input_loop(&synthesis.gains).expect("loop");
        assert_eq!(l.order(), 12);
        assert_eq!(l.dt, Some(synthesis.dt_s));
        let closed = eigenvalues(&l.closed_loop_matrix().expect("well posed")).expect("eig");
        assert!(
            same_spectrum(&closed, &design.closed_loop_eigenvalues, 1e-9),
            "{closed:?}\nvs\n{:?}",
            design.closed_loop_eigenvalues
        );
        // The open loop is the unstable bicycle (and the estimator): not the closed one.
        assert!(spectral_radius(&l.a).expect("rho") > 1.0);
        let report = margin_lines(&l).expect("margins");
        assert!(report.contains("phase margin") && report.contains("disk margin"));
    }

    #[test]
    fn the_state_feedback_loop_keeps_the_dlqr_return_difference() {
        // |1 + K (zI - A)^-1 B| >= sqrt(R / (R + B'SB)) for the DLQR's gain (the
        // return-difference identity), with S solved again here from the weights.
        let loaded = loaded();
        let synthesis = synthesize(&loaded).expect("gains");
        let l = synthesis
            .state_feedback_loop(&synthesis.gains)
            .expect("loop");
        let closed = eigenvalues(&l.closed_loop_matrix().expect("well posed")).expect("eig");
        assert!(same_spectrum(
            &closed,
            &synthesis.closed_loop_eigenvalues,
            1e-9
        ));
        let q = loaded.config.gains.q_diag.expect("default weights");
        let r = loaded.config.gains.r.expect("default weights");
        let lqr = dlqr(
            &synthesis.a_discrete,
            &synthesis.b_discrete,
            &DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&q)),
            &DMatrix::from_element(1, 1, r),
            None,
        )
        .expect("dlqr");
        let bsb = (synthesis.b_discrete.transpose() * &lqr.s * &synthesis.b_discrete)[(0, 0)];
        let bound = (r / (r + bsb)).sqrt();
        let margins = stability_margins(&l).expect("margins");
        let sm = margins.summary().stability_margin;
        assert!(sm >= bound * (1.0 - 1e-9), "sm {sm} < {bound}");
        // The unstable bicycle: Nyquist must encircle -1, so the gain can shrink only so
        // far (a lower gain margin) and a delay margin is finite.
        assert!(margins.lower_gain_margin() > 0.0 && margins.lower_gain_margin() < 1.0);
        assert!(margins.delay_margin_s().is_finite());
    }
}
