//! Mapping of the core crates' errors to Python exceptions.
//!
//! The rule: whatever the caller can fix by passing other arguments (a shape, a
//! non-finite entry, an unknown name, an indefinite weight) is a `ValueError`; a problem
//! that has no solution or a solver that did not reach one is a [`SolverError`], which
//! also derives from `ValueError` (as `numpy.linalg.LinAlgError` does), so that one
//! `except ValueError` catches both while `except standstill.SolverError` separates them.
//!
//! Two kinds of bad input have classes of their own, also subclasses of `ValueError`:
//! an array of the wrong shape is a `standstill.DimensionError` ([`dimension_error`]),
//! an argument that is not one of the accepted values an `standstill.ArgumentError`
//! ([`argument_error`]); the rest (a non-finite entry, a dtype that is not real, an
//! indefinite weight) is a plain `ValueError` ([`value_error`]). Those two classes are
//! defined in Python (`standstill._errors`) because they also derive from
//! python-control's `ControlDimension` and `ControlArgument` while `control` is
//! imported; an error of theirs is made lazily, like any [`PyErr`], and its instance is
//! built by `standstill._errors._new` when Python first needs it, with the GIL.

use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::{PyErrArguments, PyTypeInfo};
use standstill_control::ControlError;
use standstill_controller::ControllerError;
use standstill_dynamics::DynamicsError;
use standstill_identify::IdentifyError;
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

/// A plain `ValueError` with this message: input that is not numbers (a non-finite
/// entry, a dtype that is not real), or a weight without the definiteness it needs.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A `standstill.DimensionError` (a `ValueError`; also a `control.ControlDimension`
/// while python-control is imported) with this message: an array of the wrong shape or
/// number of dimensions.
pub fn dimension_error(message: impl Into<String>) -> PyErr {
    classified(Kind::Dimension, message.into())
}

/// A `standstill.ArgumentError` (a `ValueError`; also a `control.ControlArgument` while
/// python-control is imported) with this message: an unknown name or option, a number
/// outside its range, a combination of arguments that is not accepted.
pub fn argument_error(message: impl Into<String>) -> PyErr {
    classified(Kind::Argument, message.into())
}

/// The bad-input errors with a class of their own in `standstill._errors`.
#[derive(Clone, Copy)]
enum Kind {
    Dimension,
    Argument,
}

impl Kind {
    /// The name `standstill._errors._new` knows the kind by.
    fn key(self) -> &'static str {
        match self {
            Kind::Dimension => "dimension",
            Kind::Argument => "argument",
        }
    }
}

/// The arguments of a lazily raised `ValueError` whose value is the instance of the
/// kind's class: Python takes an instance of a subclass as the exception itself.
struct Classified {
    kind: Kind,
    message: String,
}

impl PyErrArguments for Classified {
    fn arguments(self, py: Python<'_>) -> Py<PyAny> {
        match new_instance(py, self.kind, &self.message) {
            Ok(instance) => instance.unbind(),
            // Without the package around the module (`_core` imported on its own) or
            // with a broken one, the error is still raised, as a plain ValueError.
            Err(_) => match PyValueError::type_object(py).call1((self.message,)) {
                Ok(plain) => plain.unbind(),
                Err(failure) => failure.into_value(py).into_any(),
            },
        }
    }
}

/// A lazy error of the kind's class: no GIL is needed to make it (the core crates' errors
/// are mapped inside `py.detach`), the class is chosen when Python receives it.
fn classified(kind: Kind, message: String) -> PyErr {
    PyErr::new::<PyValueError, _>(Classified { kind, message })
}

/// An instance of the kind's class, by `standstill._errors._new` (looked up once).
fn new_instance<'py>(py: Python<'py>, kind: Kind, message: &str) -> PyResult<Bound<'py, PyAny>> {
    static NEW: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
    let new = NEW.get_or_try_init(py, || {
        py.import("standstill._errors")?
            .getattr("_new")
            .map(Bound::unbind)
    })?;
    let instance = new.bind(py).call1((kind.key(), message))?;
    if instance.is_instance_of::<PyValueError>() {
        Ok(instance)
    } else {
        Err(PyValueError::new_err(
            "standstill._errors._new returned no ValueError",
        ))
    }
}

/// The Python exception for an error of the dynamics crate.
pub fn dynamics_error(error: DynamicsError) -> PyErr {
    match error {
        DynamicsError::Io { .. } => PyOSError::new_err(error.to_string()),
        DynamicsError::StepTooSmall { .. } | DynamicsError::TooManySteps { .. } => {
            SolverError::new_err(error.to_string())
        }
        DynamicsError::Shape { .. } => dimension_error(error.to_string()),
        DynamicsError::UnknownPreset { .. } | DynamicsError::InvalidArgument { .. } => {
            argument_error(error.to_string())
        }
        _ => PyValueError::new_err(error.to_string()),
    }
}

/// The Python exception for an error of the control crate.
pub fn control_error(error: ControlError) -> PyErr {
    match error {
        ControlError::Dynamics(inner) => dynamics_error(inner),
        ControlError::Shape { .. } => dimension_error(error.to_string()),
        // A weight that is not symmetric, a singular `E`, a setting out of its range:
        // python-control's `ControlArgument` (e.g. its `_check_shape` on symmetry).
        ControlError::InvalidArgument { .. } => argument_error(error.to_string()),
        ControlError::NonFinite { .. }
        | ControlError::RNotPositiveDefinite
        | ControlError::QNotPositiveSemidefinite { .. }
        | ControlError::PolesNotConjugate
        | ControlError::PoleMultiplicity { .. } => PyValueError::new_err(error.to_string()),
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

/// An identification error as Python's: a log that cannot be read is an `OSError`,
/// anything else (bad input, a ride that does not excite, a fit that fails) a
/// `ValueError` whose message names it.
pub fn identify_error(e: IdentifyError) -> PyErr {
    match e {
        IdentifyError::Log(LogError::Io { .. }) => PyOSError::new_err(e.to_string()),
        other => value_error(other.to_string()),
    }
}
