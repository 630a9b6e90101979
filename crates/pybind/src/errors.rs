//! Mapping of the core crates' errors to Python exceptions.
//!
//! The rule: whatever the caller can fix by passing other arguments (a shape, a
//! non-finite entry, an unknown name, an indefinite weight) is a `ValueError`; a problem
//! that has no solution or a solver that did not reach one is a [`SolverError`], which
//! also derives from `ValueError` (as `numpy.linalg.LinAlgError` does), so that one
//! `except ValueError` catches both while `except standstill.SolverError` separates them.

use pyo3::PyErr;
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use standstill_control::ControlError;
use standstill_controller::ControllerError;
use standstill_dynamics::DynamicsError;
use standstill_log::LogError;
use standstill_report::ReportError;

create_exception!(
    standstill,
    SolverError,
    PyValueError,
    "A solver found no solution or did not converge (the message says why).\n\n\
     Raised for an uncontrollable or unstabilizable pair, a Riccati equation without a \
     stabilizing solution, a Riccati or Schur iteration that hit its cap, a solution that failed its own residual check, or an adaptive \
     integration whose step fell below its floor. Derives from ValueError, as \
     numpy.linalg.LinAlgError does."
);

/// A `ValueError` with this message.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// The Python exception for an error of the dynamics crate.
pub fn dynamics_error(error: DynamicsError) -> PyErr {
    match error {
        DynamicsError::Io { .. } => PyOSError::new_err(error.to_string()),
        DynamicsError::StepTooSmall { .. } | DynamicsError::TooManySteps { .. } => {
            SolverError::new_err(error.to_string())
        }
        _ => PyValueError::new_err(error.to_string()),
    }
}

/// The Python exception for an error of the control crate.
pub fn control_error(error: ControlError) -> PyErr {
    match error {
        ControlError::Dynamics(inner) => dynamics_error(inner),
        ControlError::Shape { .. }
        | ControlError::NonFinite { .. }
        | ControlError::RNotPositiveDefinite
        | ControlError::QNotPositiveSemidefinite { .. }
        | ControlError::PolesNotConjugate
        | ControlError::PoleMultiplicity { .. }
        | ControlError::InvalidArgument { .. } => PyValueError::new_err(error.to_string()),
        // Not stabilizable / controllable, no convergence, a failed check, and any
        // variant added later: the problem has no (found) solution.
        _ => SolverError::new_err(error.to_string()),
    }
}

/// The Python exception for an error of the log crate.
pub fn log_error(error: LogError) -> PyErr {
    match error {
        LogError::Io { .. } => PyOSError::new_err(error.to_string()),
        _ => PyValueError::new_err(error.to_string()),
    }
}

/// The Python exception for an error of the report's crate: a log that cannot be read
/// or a page that cannot be written is an `OSError`, a file that is not a log a
/// `ValueError`.
pub fn report_error(error: ReportError) -> PyErr {
    match error {
        ReportError::Log(inner) => log_error(inner),
        ReportError::Write { .. } => PyOSError::new_err(error.to_string()),
        _ => PyValueError::new_err(error.to_string()),
    }
}

/// The Python exception for an error of the deployed controller's crate: a file that
/// cannot be read is an `OSError`; a bad configuration, preset or log a `ValueError`
/// (naming the file and the key); gains that do not stabilize a [`SolverError`].
pub fn controller_error(error: ControllerError) -> PyErr {
    match error {
        ControllerError::ConfigIo { .. } => PyOSError::new_err(error.to_string()),
        ControllerError::Log(inner) => log_error(inner),
        ControllerError::Synthesis { .. } | ControllerError::UnstableClosedLoop { .. } => {
            SolverError::new_err(error.to_string())
        }
        _ => PyValueError::new_err(error.to_string()),
    }
}
