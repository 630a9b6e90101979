//! From a model to its digital LQR in one call, and Bryson's rule for the weights.
//!
//! Every discrete gain of the workspace (the daemon's, the design study's, the
//! constrained comparison's and the paper study's) is made here: the model is
//! linearized and discretized by [`discrete_linearization`] on fixed-size matrices, and
//! [`dlqr`] solves the Riccati equation on them. The estimator's gain for a deployed
//! controller is made here too, in the same fixed-size matrices ([`DigitalKalman`], on
//! [`dlqe`]).

use nalgebra::{DMatrix, SMatrix, SVector};
use standstill_dynamics::{Model, discrete_linearization};

use crate::estimation::dlqe;
use crate::riccati::dlqr;
use crate::{Complex64, ControlError};

/// A digital LQR designed on a model: the discrete plant it was designed on and the
/// gain, with the Riccati solver's evidence.
#[derive(Debug, Clone, PartialEq)]
pub struct DigitalLqr<const NX: usize, const NU: usize> {
    /// The discrete plant `Ad` at the period `dt_s`.
    pub a: SMatrix<f64, NX, NX>,
    /// The discrete plant `Bd` at the period `dt_s`.
    pub b: SMatrix<f64, NX, NU>,
    /// The gain `K`; the control law is `u = -K x`.
    pub k: SMatrix<f64, NU, NX>,
    /// The Riccati solution `S`.
    pub s: SMatrix<f64, NX, NX>,
    /// Eigenvalues of `Ad - Bd K`.
    pub poles: Vec<Complex64>,
    /// The relative residual of the Riccati equation at `S`.
    pub residual: f64,
    /// The sample period, s.
    pub dt_s: f64,
}

/// The digital LQR of `model` linearized at `(x0, u0)` and discretized by zero-order
/// hold at `dt_s`, with weights `Q` and `R` (python-control's `dlqr` convention).
///
/// # Example
/// ```
/// # use standstill_control::digital::{bryson_weights, digital_lqr};
/// # use standstill_dynamics::{builtin_preset, BikeParams, LateralBike, WithMotor};
/// # use standstill_dynamics::nalgebra::{SMatrix, SVector, Vector1, Vector5};
/// let preset = builtin_preset("small-bike-lateral")?;
/// let BikeParams::Lateral(p) = preset.bike else { unreachable!() };
/// let model = WithMotor::new(LateralBike::new(p), preset.motor);
/// let (q, r) = bryson_weights(&[0.05, 0.5, 0.5, 5.0, 6.0], &[30.0])?;
/// let q = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from_column_slice(&q));
/// let r = SMatrix::<f64, 1, 1>::new(r[0]);
/// let lqr = digital_lqr(&model, &Vector5::zeros(), &Vector1::zeros(), 0.01, &q, &r)?;
/// assert!(lqr.poles.iter().all(|z| z.norm() < 1.0));
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// Any error of [`discrete_linearization`] (as [`ControlError::Dynamics`]) or of
/// [`dlqr`].
pub fn digital_lqr<M, const NX: usize, const NU: usize>(
    model: &M,
    x0: &SVector<f64, NX>,
    u0: &SVector<f64, NU>,
    dt_s: f64,
    q: &SMatrix<f64, NX, NX>,
    r: &SMatrix<f64, NU, NU>,
) -> Result<DigitalLqr<NX, NU>, ControlError>
where
    M: Model<NX, NU> + ?Sized,
{
    let (a, b) = discrete_linearization(model, x0, u0, dt_s)?;
    DigitalLqr::on_plant(&a, &b, dt_s, q, r)
}

impl<const NX: usize, const NU: usize> DigitalLqr<NX, NU> {
    /// The digital LQR of a discrete plant `(a, b)` given as it is (already sampled at
    /// `dt_s`, e.g. a plant printed in a paper); [`digital_lqr`] is this on a model's
    /// zero-order-hold discretization.
    ///
    /// # Errors
    /// Any error of [`dlqr`].
    pub fn on_plant(
        a: &SMatrix<f64, NX, NX>,
        b: &SMatrix<f64, NX, NU>,
        dt_s: f64,
        q: &SMatrix<f64, NX, NX>,
        r: &SMatrix<f64, NU, NU>,
    ) -> Result<Self, ControlError> {
        let dynamic =
            |m: &[f64], rows: usize, cols: usize| DMatrix::from_column_slice(rows, cols, m);
        let solution = dlqr(
            &dynamic(a.as_slice(), NX, NX),
            &dynamic(b.as_slice(), NX, NU),
            &dynamic(q.as_slice(), NX, NX),
            &dynamic(r.as_slice(), NU, NU),
            None,
        )?;
        Ok(Self {
            a: *a,
            b: *b,
            k: SMatrix::from_column_slice(solution.k.as_slice()),
            s: SMatrix::from_column_slice(solution.s.as_slice()),
            poles: solution.poles,
            residual: solution.residual,
            dt_s,
        })
    }
}

/// A discrete steady-state Kalman filter in fixed-size matrices: [`dlqe`] on a plant of
/// `NX` states and `NY` measurements, for an estimator that runs without allocating
/// (the gain is designed once, at start-up; only the design allocates).
///
/// The fields are those of [`crate::estimation::KalmanGain`]: with the innovation
/// `e[n] = y[n] - C x^[n|n-1] - D u[n]`, the predictor is
/// `x^[n+1|n] = A x^[n|n-1] + B u[n] + L e[n]` and the current estimator
/// `x^[n|n] = x^[n|n-1] + M e[n]`, `x^[n+1|n] = A x^[n|n] + B u[n] + F e[n]`.
///
/// # Example
/// ```
/// # use standstill_control::digital::DigitalKalman;
/// # use standstill_dynamics::nalgebra::{Matrix1, Matrix2, Matrix1x2, Vector2};
/// // A position-velocity model sampled at 10 ms, its position measured, the
/// // acceleration white noise.
/// let dt = 0.01;
/// let a = Matrix2::new(1.0, dt, 0.0, 1.0);
/// let g = Vector2::new(0.5 * dt * dt, dt);
/// let c = Matrix1x2::new(1.0, 0.0);
/// let kf = DigitalKalman::on_plant(&a, &g, &c, &Matrix1::new(1.0), &Matrix1::new(1e-4), None)?;
/// assert!(kf.poles.iter().all(|z| z.norm() < 1.0));
/// // The predictor gain is A M + F, and F is zero without cross covariance.
/// assert!((kf.l - a * kf.m).norm() < 1e-12 && kf.f.norm() == 0.0);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct DigitalKalman<const NX: usize, const NY: usize> {
    /// The predictor gain `L` (python-control's `dlqe` `L`).
    pub l: SMatrix<f64, NX, NY>,
    /// The measurement-update gain `M = P C' (C P C' + RN)^-1`.
    pub m: SMatrix<f64, NX, NY>,
    /// The time-update gain of the innovation `F = G NN (C P C' + RN)^-1` (zero without
    /// `NN`).
    pub f: SMatrix<f64, NX, NY>,
    /// The a-priori error covariance `P`.
    pub p: SMatrix<f64, NX, NX>,
    /// The a-posteriori error covariance `P - M (C P C' + RN) M'`.
    pub p_updated: SMatrix<f64, NX, NX>,
    /// The innovation covariance `C P C' + RN`.
    pub innovation_covariance: SMatrix<f64, NY, NY>,
    /// Eigenvalues of `A - L C`.
    pub poles: Vec<Complex64>,
    /// The relative residual of the Riccati equation at `P`.
    pub residual: f64,
}

impl<const NX: usize, const NY: usize> DigitalKalman<NX, NY> {
    /// The steady-state Kalman filter of the discrete plant `x[n+1] = A x[n] + B u[n] +
    /// G w[n]`, `y[n] = C x[n] + D u[n] + v[n]` with `E{w w'} = QN`, `E{v v'} = RN`,
    /// `E{w v'} = NN` (`NW` noise inputs), by [`dlqe`].
    ///
    /// # Errors
    /// Any error of [`dlqe`].
    pub fn on_plant<const NW: usize>(
        a: &SMatrix<f64, NX, NX>,
        g: &SMatrix<f64, NX, NW>,
        c: &SMatrix<f64, NY, NX>,
        qn: &SMatrix<f64, NW, NW>,
        rn: &SMatrix<f64, NY, NY>,
        nn: Option<&SMatrix<f64, NW, NY>>,
    ) -> Result<Self, ControlError> {
        let dynamic =
            |m: &[f64], rows: usize, cols: usize| DMatrix::from_column_slice(rows, cols, m);
        let nn = nn.map(|nn| dynamic(nn.as_slice(), NW, NY));
        let kf = dlqe(
            &dynamic(a.as_slice(), NX, NX),
            &dynamic(g.as_slice(), NX, NW),
            &dynamic(c.as_slice(), NY, NX),
            &dynamic(qn.as_slice(), NW, NW),
            &dynamic(rn.as_slice(), NY, NY),
            nn.as_ref(),
        )?;
        Ok(Self {
            l: SMatrix::from_column_slice(kf.l.as_slice()),
            m: SMatrix::from_column_slice(kf.m.as_slice()),
            f: SMatrix::from_column_slice(kf.f.as_slice()),
            p: SMatrix::from_column_slice(kf.p.as_slice()),
            p_updated: SMatrix::from_column_slice(kf.p_updated.as_slice()),
            innovation_covariance: SMatrix::from_column_slice(kf.innovation_covariance.as_slice()),
            poles: kf.poles,
            residual: kf.residual,
        })
    }
}

/// Bryson's rule: `Q_ii = 1 / x_max,i^2` and `R_jj = 1 / u_max,j^2`, the diagonal
/// weights that make every state and input count as much at its largest acceptable
/// deviation. Returns the two diagonals.
///
/// # Example
/// ```
/// # use standstill_control::digital::bryson_weights;
/// let (q, r) = bryson_weights(&[0.5, 2.0], &[10.0])?;
/// assert_eq!((q, r), (vec![4.0, 0.25], vec![0.01]));
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::InvalidArgument`] naming the first maximum that is not positive and
/// finite, or an empty list.
pub fn bryson_weights(
    max_state: &[f64],
    max_input: &[f64],
) -> Result<(Vec<f64>, Vec<f64>), ControlError> {
    let check = |what: &'static str, maxima: &[f64]| {
        if maxima.is_empty() {
            return Err(ControlError::InvalidArgument {
                what,
                reason: "Bryson's rule needs at least one maximum".into(),
            });
        }
        match maxima.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
            Some(i) => Err(ControlError::InvalidArgument {
                what,
                reason: format!(
                    "entry {i} is {}; Bryson maxima must be positive and finite",
                    maxima[i]
                ),
            }),
            None => Ok(maxima.iter().map(|m| 1.0 / (m * m)).collect()),
        }
    };
    Ok((
        check("max_state", max_state)?,
        check("max_input", max_input)?,
    ))
}
