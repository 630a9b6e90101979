//! The estimator's design at start-up: the augmented model, the measurement model of
//! the sensors, their noise, and the steady-state Kalman gain from the control crate's
//! Riccati solver on the dual problem; then the check that plant, estimator and gain
//! together are stable (the separation principle says the closed loop's eigenvalues are
//! the controller's and the estimator's; the check computes them from the whole loop
//! rather than trusting that).

use nalgebra::{DMatrix, SMatrix, Vector1, Vector5};
use standstill_control::Complex64;
use standstill_control::analysis::{eigenvalues, spectral_radius};
use standstill_control::estimation::dlqe;
use standstill_dynamics::{GRAVITY_M_S2, linearize};

use crate::ControllerError;
use crate::config::{EstimatorKind, LoadedConfig, SensorsConfig};
use crate::estimator::{BIAS, ESTIMATED_STATES, EstimatorParams, MEASUREMENTS, measurement};
use crate::gains::{Synthesis, eigenvalue_lines, plant};

/// The designed estimator and the evidence that the loop around it is stable.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorDesign {
    /// What the loop runs.
    pub params: EstimatorParams,
    /// The standard deviations of one sample's measurement noise the design assumed,
    /// in the order of [`measurement`] (SI units; the current's 0 when not measured).
    pub noise_std: [f64; MEASUREMENTS],
    /// Eigenvalues of the estimator's error dynamics `(I - M C) A` (Kalman), or of
    /// the complementary filter's roll and bias loop.
    pub estimator_eigenvalues: Vec<Complex64>,
    /// The Kalman filter's own prediction of its error after an update: the square
    /// roots of the diagonal of `(I - M C) P`, in the order of the estimated state
    /// (`None` for the complementary filter, which has no such model).
    pub posterior_std: Option<[f64; ESTIMATED_STATES]>,
    /// Eigenvalues of the whole loop: plant, estimator and gain (11 states).
    pub closed_loop_eigenvalues: Vec<Complex64>,
    /// Their largest modulus (< 1: stable).
    pub spectral_radius: f64,
}

/// The standard deviation of one sample of a sensor with white-noise density
/// `density` (per sqrt(Hz)), filtered to the loop's Nyquist frequency: the driver
/// delivers one sample a period, low-pass filtered to half the loop's rate.
pub fn sample_noise_std(density: f64, rate_hz: f64) -> f64 {
    density * (rate_hz / 2.0).sqrt()
}

/// The noise of one sample of each measurement, SI units, from the `[sensors]`
/// figures at `rate_hz`.
pub fn measurement_noise_std(sensors: &SensorsConfig, rate_hz: f64) -> [f64; MEASUREMENTS] {
    let gyro = sample_noise_std(sensors.gyro_noise_density_deg_s_rt_hz.to_radians(), rate_hz);
    let accel = sample_noise_std(
        sensors.accel_noise_density_ug_rt_hz * 1e-6 * GRAVITY_M_S2,
        rate_hz,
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
    let kt = synthesis.torque_constant_nm_per_a();
    let h = sensors.imu_height_m;
    let model = plant(&synthesis.preset, &loaded.origin)?;
    // The roll acceleration's row of the continuous model: what the accelerometer adds.
    let (ac, bc) = linearize(&model, &Vector5::zeros(), &Vector1::zeros());
    let synthesis_error = |step| move |source| ControllerError::Synthesis { step, source };

    let mut a = [[0.0; ESTIMATED_STATES]; ESTIMATED_STATES];
    let mut b = [0.0; ESTIMATED_STATES];
    for i in 0..5 {
        for (j, entry) in a[i].iter_mut().enumerate().take(5) {
            *entry = synthesis.a_discrete[(i, j)];
        }
        b[i] = synthesis.b_discrete[(i, 0)];
    }
    a[BIAS][BIAS] = 1.0;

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
    }

    let noise_std = measurement_noise_std(sensors, loaded.config.rate_hz);
    let ny = if sensors.current_measured { 4 } else { 3 };
    let (gain, innovation_information, estimator_eigenvalues, posterior_std) =
        match sensors.estimator {
            EstimatorKind::Kalman => {
                let k = kalman_gain(sensors, dt, &a, &c, &noise_std, ny)
                    .map_err(synthesis_error("the estimator's Riccati equation"))?;
                (k.gain, k.information, k.poles, Some(k.posterior_std))
            }
            EstimatorKind::Complementary => {
                // The roll/bias loop `e -> (1/tau, 1/(4 tau^2))`, discretized: a
                // double pole at 1 - dt / (2 tau).
                let pole = 1.0 - dt / (2.0 * sensors.complementary_time_constant_s);
                (
                    [[0.0; MEASUREMENTS]; ESTIMATED_STATES],
                    [[0.0; MEASUREMENTS]; MEASUREMENTS],
                    vec![Complex64::new(pole, 0.0); 2],
                    None,
                )
            }
        };
    let params = EstimatorParams {
        kind: sensors.estimator,
        dt_s: dt,
        // RK4 steps of at most 2 ms: accurate for the motor's and the pendulum's
        // time constants (tens of ms) at every loop rate.
        prediction_substeps: (dt / 0.002).ceil().max(1.0) as u32,
        imu_height_m: h,
        gravity_m_s2: GRAVITY_M_S2,
        torque_constant_nm_per_a: kt,
        a,
        b,
        c,
        d,
        gain,
        innovation_information,
        current_measured: sensors.current_measured,
        complementary_time_constant_s: sensors.complementary_time_constant_s,
        innovation_limit: sensors.innovation_limit,
        innovation_window_s: sensors.innovation_window_s,
        imu_stuck_samples: sensors.imu_stuck_samples,
        gyro_range_rad_s: sensors.gyro_range_deg_s.to_radians(),
        accel_range_m_s2: sensors.accel_range_g * GRAVITY_M_S2,
    };
    let closed = whole_loop(&params, &synthesis.gains);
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
        params,
        noise_std,
        estimator_eigenvalues,
        posterior_std,
        closed_loop_eigenvalues,
        spectral_radius: rho,
    })
}

/// The steady-state Kalman filter's pieces.
struct KalmanPieces {
    gain: [[f64; MEASUREMENTS]; ESTIMATED_STATES],
    information: [[f64; MEASUREMENTS]; MEASUREMENTS],
    poles: Vec<Complex64>,
    posterior_std: [f64; ESTIMATED_STATES],
}

/// The update gain, `S^-1`, the error dynamics' eigenvalues and the posterior
/// standard deviations of the steady-state Kalman filter, by the discrete Riccati
/// equation of the dual problem.
fn kalman_gain(
    sensors: &SensorsConfig,
    dt: f64,
    a: &[[f64; ESTIMATED_STATES]; ESTIMATED_STATES],
    c: &[[f64; ESTIMATED_STATES]; MEASUREMENTS],
    noise_std: &[f64; MEASUREMENTS],
    ny: usize,
) -> Result<KalmanPieces, standstill_control::ControlError> {
    let n = ESTIMATED_STATES;
    let a = DMatrix::from_fn(n, n, |i, j| a[i][j]);
    let c = DMatrix::from_fn(ny, n, |i, j| c[i][j]);
    let r = DMatrix::from_fn(
        ny,
        ny,
        |i, j| if i == j { noise_std[i].powi(2) } else { 0.0 },
    );
    // Process noise: random accelerations of the roll and the pendulum over a period,
    // a little on the torque, and the bias's random walk.
    let mut q = DMatrix::zeros(n, n);
    q[(1, 1)] = (sensors.model_roll_acc_noise_rad_s2 * dt).powi(2);
    q[(3, 3)] = (sensors.model_pendulum_acc_noise_rad_s2 * dt).powi(2);
    q[(4, 4)] = 1e-6;
    q[(BIAS, BIAS)] = sensors.gyro_bias_walk_deg_s_rt_s.to_radians().powi(2) * dt;
    // The control crate's steady-state Kalman filter (the Riccati equation of the
    // dual problem), with G = I: the process noise is given on the state directly.
    let kalman = dlqe(&a, &DMatrix::identity(n, n), &c, &q, &r, None)?;
    let m = &kalman.m;
    let s_inv = kalman
        .innovation_covariance
        .clone()
        .try_inverse()
        .ok_or_else(|| standstill_control::ControlError::Inaccurate {
            what: "the innovation covariance C P C' + R",
            detail: "singular".into(),
        })?;
    let posterior_std: [f64; ESTIMATED_STATES] =
        std::array::from_fn(|i| kalman.p_updated[(i, i)].max(0.0).sqrt());
    // The error dynamics of the update form, (I - M C) A, have the eigenvalues of the
    // predictor's A - L C (python-control's E): A (I - M C) is similar to it.
    let poles = kalman.poles.clone();
    let mut gain = [[0.0; MEASUREMENTS]; ESTIMATED_STATES];
    let mut information = [[0.0; MEASUREMENTS]; MEASUREMENTS];
    for i in 0..n {
        for j in 0..ny {
            gain[i][j] = m[(i, j)];
        }
    }
    for i in 0..ny {
        for j in 0..ny {
            information[i][j] = s_inv[(i, j)];
        }
    }
    Ok(KalmanPieces {
        gain,
        information,
        poles,
        posterior_std,
    })
}

/// The linear loop of plant `x`, estimator `z` and gain (`u = -K z[..5]`), one tick:
/// predict with `u`, measure the plant after the step, update. Built column by column
/// from the same update the estimator runs, so it checks the loop that runs. For the
/// complementary filter the estimator is modelled by its linear roll/bias loop, with
/// the rates and the pendulum as measured (its linearization about upright).
fn whole_loop(params: &EstimatorParams, gains: &[f64; 5]) -> DMatrix<f64> {
    let n = 5 + ESTIMATED_STATES;
    let a = SMatrix::<f64, ESTIMATED_STATES, ESTIMATED_STATES>::from_fn(|i, j| params.a[i][j]);
    let b = SMatrix::<f64, ESTIMATED_STATES, 1>::from_fn(|i, _| params.b[i]);
    let c = SMatrix::<f64, MEASUREMENTS, ESTIMATED_STATES>::from_fn(|i, j| params.c[i][j]);
    let d = SMatrix::<f64, MEASUREMENTS, 1>::from_fn(|i, _| params.d[i]);
    let m = SMatrix::<f64, ESTIMATED_STATES, MEASUREMENTS>::from_fn(|i, j| params.gain[i][j]);
    let mut columns = DMatrix::zeros(n, n);
    for k in 0..n {
        let mut x = SMatrix::<f64, ESTIMATED_STATES, 1>::zeros();
        let mut z = SMatrix::<f64, ESTIMATED_STATES, 1>::zeros();
        if k < 5 {
            x[k] = 1.0;
        } else {
            z[k - 5] = 1.0;
        }
        let u: f64 = -(0..5).map(|i| gains[i] * z[i]).sum::<f64>();
        // The plant (its bias entry stays 0: the true bias is a constant offset).
        let mut x_next = a * x + b * u;
        x_next[BIAS] = 0.0;
        let z_next = match params.kind {
            EstimatorKind::Kalman => {
                let prior = a * z + b * u;
                let y = c * x_next + d * u;
                prior + m * (y - c * prior - d * u)
            }
            EstimatorKind::Complementary => {
                let dt = params.dt_s;
                let tau = params.complementary_time_constant_s;
                let (kp, ki) = (1.0 / tau, 1.0 / (4.0 * tau * tau));
                // Gyro = true rate (the bias is a state of the filter only); the
                // accelerometer's roll linearized, atan2(f_y, f_z) ~ f_y / g: its linear
                // row over g, which is roll - h roll_acc / g.
                let accel_roll = ((c * x_next)[measurement::ACCEL] + d[measurement::ACCEL] * u)
                    / params.gravity_m_s2;
                let rate = x_next[1] - z[BIAS];
                let error = accel_roll - (z[0] + rate * dt);
                let mut next = SMatrix::<f64, ESTIMATED_STATES, 1>::zeros();
                next[0] = z[0] + rate * dt + kp * dt * error;
                next[BIAS] = z[BIAS] - ki * dt * error;
                next[1] = x_next[1] - next[BIAS];
                next[2] = x_next[2];
                // The encoder's difference over the period.
                next[3] = (x_next[2] - z[2]) / dt;
                next[4] = if params.current_measured {
                    x_next[4]
                } else {
                    (a * z + b * u)[4]
                };
                next
            }
        };
        for i in 0..5 {
            columns[(i, k)] = x_next[i];
        }
        for i in 0..ESTIMATED_STATES {
            columns[(5 + i, k)] = z_next[i];
        }
    }
    columns
}

impl EstimatorDesign {
    /// A human-readable report: the assumed noise, the estimator's poles and the
    /// whole loop's.
    pub fn report(&self) -> String {
        let kind = match self.params.kind {
            EstimatorKind::Kalman => {
                "steady-state Kalman filter (6 states: the plant's and the gyro bias)"
            }
            EstimatorKind::Complementary => "complementary filter",
        };
        let [gyro, accel, encoder, current] = self.noise_std;
        let mut out = format!(
            "estimator: {kind}\n  noise per sample: gyro {:.3e} rad/s, accel {:.3e} m/s^2, encoder {:.3e} rad, current {}\nestimator eigenvalues:\n",
            gyro,
            accel,
            encoder,
            if self.params.current_measured {
                format!("{current:.3e} A")
            } else {
                "not measured (from the model)".to_string()
            }
        );
        out.push_str(&eigenvalue_lines(&self.estimator_eigenvalues));
        out.push_str("eigenvalues of plant, estimator and gain together:\n");
        out.push_str(&eigenvalue_lines(&self.closed_loop_eigenvalues));
        out.push_str(&format!(
            "spectral radius {:.6} < 1: the loop with the estimator is stable",
            self.spectral_radius
        ));
        out
    }
}
