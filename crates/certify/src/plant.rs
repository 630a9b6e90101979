//! The deployed controller's plant: a lateral-pendulum preset's motor model, linearized
//! upright and discretized by zero-order hold, and its DLQR gain.

use nalgebra::{DMatrix, SVector};
use standstill_dynamics::{BikeParams, LateralBike, Preset, WithMotor, c2d, linearize};

use crate::CertifyError;

/// A preset's nonlinear motor model and its discrete linearization at the upright
/// equilibrium: `x[k+1] = a x[k] + b u[k]`, state `[roll, roll_rate, pendulum_angle,
/// pendulum_rate, motor_torque]`, input the motor voltage.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscretePlant {
    /// The nonlinear model (for simulation).
    pub model: WithMotor<LateralBike>,
    /// The discrete `A` (5 x 5).
    pub a: DMatrix<f64>,
    /// The discrete `b` (5 x 1), in the states' units per volt.
    pub b: DMatrix<f64>,
    /// The supply limit `|u| <= u_max`, V (the preset's `motor.voltage_limit_v`).
    pub u_max: f64,
    /// The sample period, s.
    pub dt_s: f64,
}

/// The motor model `WithMotor<LateralBike>` of a lateral-pendulum preset, linearized
/// upright (`linearize`) and discretized by zero-order hold at `dt_s` (`c2d`), with the
/// preset's voltage limit.
///
/// # Errors
/// [`CertifyError::InvalidArgument`] for a vertical-pendulum preset or a non-positive
/// period; what `c2d` returns.
pub fn discrete_motor_plant(preset: &Preset, dt_s: f64) -> Result<DiscretePlant, CertifyError> {
    let BikeParams::Lateral(params) = preset.bike else {
        return Err(CertifyError::InvalidArgument {
            what: "preset",
            reason: format!("`{}` is not a lateral-pendulum bicycle", preset.name),
        });
    };
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(CertifyError::InvalidArgument {
            what: "dt_s",
            reason: format!("must be positive and finite, got {dt_s}"),
        });
    }
    let model = WithMotor::new(LateralBike::new(params), preset.motor);
    let (ac, bc) = linearize(
        &model,
        &SVector::<f64, 5>::zeros(),
        &SVector::<f64, 1>::zeros(),
    );
    let ac = DMatrix::from_column_slice(5, 5, ac.as_slice());
    let bc = DMatrix::from_column_slice(5, 1, bc.as_slice());
    let (a, b) = c2d(&ac, &bc, dt_s)?;
    Ok(DiscretePlant {
        model,
        a,
        b,
        u_max: preset.motor.voltage_limit_v,
        dt_s,
    })
}

/// The DLQR gain `K` (`u = -K x`) of a discrete plant for the weights
/// `Q = diag(q_diag)` and `R = r` (python-control's `dlqr`), e.g. the paper's weights
/// from a preset's `[dlqr]` study.
///
/// # Errors
/// [`CertifyError::Shape`] if `q_diag` does not have one entry per state; what
/// `standstill_control::riccati::dlqr` returns.
pub fn dlqr_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q_diag: &[f64],
    r: f64,
) -> Result<DMatrix<f64>, CertifyError> {
    if q_diag.len() != a.nrows() {
        return Err(CertifyError::Shape {
            what: format!(
                "q_diag has {} entries, the plant has {} states",
                q_diag.len(),
                a.nrows()
            ),
        });
    }
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(q_diag));
    let r = DMatrix::from_element(1, 1, r);
    Ok(standstill_control::riccati::dlqr(a, b, &q, &r, None)?.k)
}
