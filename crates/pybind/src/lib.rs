//! # standstill-py
//!
//! The Python module `standstill._core`: the models of `standstill-dynamics`, the
//! solvers, simulator and optimizers of `standstill-control`, the log reader of
//! `standstill-log`, the replay of a log through the deployed controller of
//! `standstill-controller` and the report of a log of `standstill-report`, with numpy
//! arrays in and out. This crate alone knows about Python:
//! it owns the conversions ([`convert`]), the mapping of errors to exceptions
//! ([`errors`]) and the release of the GIL around long computations.
//!
//! Build it with maturin (`maturin develop`, or `pip install .` at the repository root);
//! the package around it lives in `python/standstill`.
#![forbid(unsafe_code)]

mod batch;
mod closed_loop;
pub mod convert;
pub mod errors;
mod estimate;
mod executor;
mod identify;
mod linalg;
mod log;
mod margins;
mod models;
mod optimize;
mod plant;
mod replay;
mod report;
pub mod settings;
mod simulate;

use pyo3::prelude::*;

/// The compiled core of the `standstill` package.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SolverError", py.get_type::<errors::SolverError>())?;
    // The bad-input classes are Python classes (they take python-control's types on
    // while `control` is imported, see `errors`); exported here with the rest.
    let classes = py.import("standstill._errors")?;
    m.add("DimensionError", classes.getattr("DimensionError")?)?;
    m.add("ArgumentError", classes.getattr("ArgumentError")?)?;
    m.add_class::<models::PyModel>()?;
    m.add_class::<models::PyTrajectory>()?;
    m.add_function(wrap_pyfunction!(models::presets, m)?)?;
    m.add_function(wrap_pyfunction!(models::model, m)?)?;
    m.add_function(wrap_pyfunction!(models::linear_model, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::dare, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::dlqr, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::care, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::lqr, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::dlqe, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::lqe, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::place, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::place_poles, m)?)?;
    m.add_class::<linalg::PyPlacePolesResult>()?;
    m.add_function(wrap_pyfunction!(linalg::c2d, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::expm, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::eigvals, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::is_controllable, m)?)?;
    m.add_function(wrap_pyfunction!(linalg::is_stabilizable, m)?)?;
    m.add_function(wrap_pyfunction!(margins::stability_margins, m)?)?;
    m.add_function(wrap_pyfunction!(margins::disk_margins, m)?)?;
    m.add_function(wrap_pyfunction!(margins::loop_at_plant_input, m)?)?;
    m.add_class::<closed_loop::PyClosedLoop>()?;
    m.add_function(wrap_pyfunction!(closed_loop::closed_loop, m)?)?;
    m.add_function(wrap_pyfunction!(closed_loop::max_recoverable, m)?)?;
    m.add_class::<batch::PyBatchTrajectory>()?;
    m.add_class::<batch::PyRecoveryMap>()?;
    m.add_function(wrap_pyfunction!(batch::simulate_batch, m)?)?;
    m.add_function(wrap_pyfunction!(batch::recovery_map, m)?)?;
    m.add_function(wrap_pyfunction!(batch::max_recoverable_batch, m)?)?;
    m.add_class::<optimize::PyDesignProblem>()?;
    m.add_class::<optimize::PyOptimizeResult>()?;
    m.add_function(wrap_pyfunction!(optimize::pole_design_problem, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::dlqr_design_problem, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::ga, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::pattern_search, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::hybrid, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::ga_settings, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::pattern_settings, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::paper_claims, m)?)?;
    m.add_class::<log::PyLog>()?;
    m.add_function(wrap_pyfunction!(log::read_log, m)?)?;
    m.add_class::<estimate::PyEstimate>()?;
    m.add_function(wrap_pyfunction!(estimate::estimate, m)?)?;
    m.add_function(wrap_pyfunction!(identify::identify, m)?)?;
    m.add_function(wrap_pyfunction!(identify::_simulated_ride_log, m)?)?;
    m.add_class::<replay::PyReplay>()?;
    m.add_function(wrap_pyfunction!(replay::replay, m)?)?;
    m.add_class::<report::PyReport>()?;
    m.add_function(wrap_pyfunction!(report::report, m)?)?;
    m.add_function(wrap_pyfunction!(convert::_binding_floor, m)?)?;
    m.add_function(wrap_pyfunction!(executor::_model_from_preset, m)?)?;
    m.add_function(wrap_pyfunction!(batch::_recovery_map_from_parts, m)?)?;
    Ok(())
}
