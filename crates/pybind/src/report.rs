//! `report`: a log's report for a notebook, rendered by `standstill-report`, the same
//! renderer as `standstilld report`, so that the notebook shows the page the command
//! writes.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde::Serialize;

use crate::convert::json_to_py;
use crate::errors::report_error;
use crate::log::log_path;

/// The report of a ``standstilld`` log: the page and its parts.
///
/// In a notebook the object shows the page itself (in a frame, so that its style and
/// script stay its own).
///
/// Attributes
/// ----------
/// html : str
///     The page: one self-contained HTML document (figures inline as SVG).
/// figures : dict of str to str
///     Each figure's SVG by name, in page order: ``roll``, ``roll_rate``,
///     ``pendulum_angle``, ``pendulum_rate``, ``voltage``, ``current``,
///     ``wake_latency``, ``controller_time``, ``sample_age``.
/// events : list of dict
///     Every event in time order: the ``/events`` messages and the arm and disarm
///     requests (kind ``arm``/``disarm``, accepted or refused), each with ``id`` (its
///     anchor in the page), ``run`` (0 the log, 1 the comparison), ``t_s`` (seconds
///     since the run's first tick), ``kind``, ``summary``, ``fault``.
/// timing : list of dict
///     Per run: ``ticks``, ``missed_deadlines``, ``dropped_records``,
///     ``distributions`` (per figure ``count``, ``p50_us``, ``p99_us``, ``max_us``) and
///     ``stats`` (the ``/stats`` windows summarized, or None).
/// missing : list of str
///     What is missing from the logs (a truncation, absent channels, no shutdown
///     event, ...); empty for a whole log.
/// identity : list of dict
///     Per run, the identity rows (``when``, ``host``, ``version``, ``preset``, ...).
#[pyclass(name = "Report", module = "standstill._core", frozen)]
pub struct PyReport {
    html: String,
    figures: Py<PyDict>,
    events: Py<PyList>,
    timing: Py<PyList>,
    missing: Vec<String>,
    identity: Py<PyList>,
}

/// A Rust value as the Python value of its JSON.
fn to_py<'py>(py: Python<'py>, value: &impl Serialize) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_value(value)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("report: {e}")))?;
    json_to_py(py, &json)
}

impl PyReport {
    fn new(py: Python<'_>, report: standstill_report::Report) -> PyResult<Self> {
        let figures = PyDict::new(py);
        for figure in &report.figures {
            figures.set_item(&figure.name, &figure.svg)?;
        }
        let events = PyList::empty(py);
        for event in &report.events {
            events.append(to_py(py, event)?)?;
        }
        let timing = PyList::empty(py);
        for run in &report.timing {
            timing.append(to_py(py, run)?)?;
        }
        let identity = PyList::empty(py);
        for rows in &report.identity {
            let run = PyDict::new(py);
            for (what, value) in rows {
                run.set_item(what, value)?;
            }
            identity.append(run)?;
        }
        Ok(Self {
            html: report.html,
            figures: figures.unbind(),
            events: events.unbind(),
            timing: timing.unbind(),
            missing: report.missing,
            identity: identity.unbind(),
        })
    }
}

#[pymethods]
impl PyReport {
    /// The page: one self-contained HTML document.
    #[getter]
    fn html(&self) -> &str {
        &self.html
    }

    /// Each figure's SVG by name, in page order.
    #[getter]
    fn figures(&self, py: Python<'_>) -> Py<PyDict> {
        self.figures.clone_ref(py)
    }

    /// Every event of every run, as dicts.
    #[getter]
    fn events(&self, py: Python<'_>) -> Py<PyList> {
        self.events.clone_ref(py)
    }

    /// Every run's timing, as dicts.
    #[getter]
    fn timing(&self, py: Python<'_>) -> Py<PyList> {
        self.timing.clone_ref(py)
    }

    /// What is missing from the logs, one sentence each.
    #[getter]
    fn missing(&self) -> Vec<String> {
        self.missing.clone()
    }

    /// Every run's identity rows, as dicts.
    #[getter]
    fn identity(&self, py: Python<'_>) -> Py<PyList> {
        self.identity.clone_ref(py)
    }

    /// Writes the page to ``path`` (a report already there is replaced).
    ///
    /// Raises
    /// ------
    /// OSError
    ///     The file cannot be written.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, &self.html).map_err(|source| {
            report_error(standstill_report::ReportError::Write {
                path: path.display().to_string(),
                source,
            })
        })
    }

    /// The page in a frame of its own, for Jupyter.
    fn _repr_html_(&self) -> String {
        format!(
            "<iframe srcdoc=\"{}\" style=\"width: 100%; height: 900px; border: 1px solid #ddd;\"></iframe>",
            standstill_report::svg::escape(&self.html)
        )
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Report({} figures, {} events, {} missing)",
            self.figures.bind(py).len(),
            self.events.bind(py).len(),
            self.missing.len()
        )
    }
}

/// The report of a ``standstilld`` log: the same page ``standstilld report`` writes.
///
/// The page shows the run's identity (from its start-up event), its state, voltage and
/// current against time with the limits drawn and the controller's modes shaded, every
/// event and fault (each linked to its time on the plots), the loop's timing, and what
/// is missing from a truncated log. The GIL is released while the logs are read and
/// the page is rendered.
///
/// Parameters
/// ----------
/// log : str, os.PathLike or Log
///     The log (a :class:`Log` is read again from its ``path``).
/// compare : str, os.PathLike or Log, optional
///     Another log to draw beside it on the same axes (its replay, a simulated run).
///
/// Returns
/// -------
/// Report
///
/// Raises
/// ------
/// OSError
///     A log cannot be read (the message names the file).
/// ValueError
///     A file is not an MCAP log of this schema.
#[pyfunction]
#[pyo3(signature = (log, compare=None))]
pub fn report(
    py: Python<'_>,
    log: &Bound<'_, PyAny>,
    compare: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyReport> {
    let log = log_path(log)?;
    let compare = compare.map(log_path).transpose()?;
    let report = py
        .detach(|| standstill_report::report(&log, compare.as_deref()))
        .map_err(report_error)?;
    PyReport::new(py, report)
}
