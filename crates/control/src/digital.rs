//! From a model to its digital LQR in one call, and Bryson's rule for the weights.
//!
//! Every discrete gain of the workspace (the daemon's, the design study's, the
//! constrained comparison's and the paper study's) is made here: the model is
//! linearized and discretized by [`discrete_linearization`] on fixed-size matrices, and
//! [`dlqr`] solves the Riccati equation on them.

use nalgebra::{DMatrix, SMatrix, SVector};
use standstill_dynamics::{Model, discrete_linearization};

use crate::{Complex64, ControlError, dlqr};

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
/// # use standstill_control::{bryson_weights, digital_lqr};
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

/// Bryson's rule: `Q_ii = 1 / x_max,i^2` and `R_jj = 1 / u_max,j^2`, the diagonal
/// weights that make every state and input count as much at its largest acceptable
/// deviation. Returns the two diagonals.
///
/// # Example
/// ```
/// # use standstill_control::bryson_weights;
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
