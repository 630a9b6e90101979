//! The daemon's MCAP logs as numpy arrays (decoded in Rust by `standstill-log`).

use std::path::PathBuf;

use numpy::IntoPyArray;
use numpy::ndarray::Array1;
use pyo3::exceptions::{PyImportError, PyKeyError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use standstill_log::LogContents;

use crate::convert::json_to_py;
use crate::errors::log_error;

/// A decoded ``standstilld`` log.
///
/// ``log["/controller"]["roll_rad"]`` is a float64 array with one entry per tick;
/// every channel also has ``log_time_ns`` (uint64: the MCAP log time, the tick's
/// deadline plus ``clock_offset_ns``, so wall-clock ns) and its integer fields (uint64).
/// Channels: ``/sensor``, ``/command``, ``/controller``, ``/timing`` (one row a tick),
/// in raw mode ``/raw`` (the raw sample) and ``/estimate`` (the estimate, the gyro
/// bias, each measurement's innovation, the normalized innovation squared, the fault
/// code), and ``/stats`` (the loop's timing, one row a second, each figure's
/// percentiles flattened as ``<figure>_<field>``, e.g. ``wake_latency_p99_ns``).
#[pyclass(name = "Log", module = "standstill._core", frozen)]
pub struct PyLog {
    channels: Py<PyDict>,
    events: Py<PyList>,
    recovery: Py<PyDict>,
    summary: String,
    path: String,
    clock_offset_ns: Option<i64>,
}

impl PyLog {
    /// The file it was read from.
    pub(crate) fn file(&self) -> &str {
        &self.path
    }

    fn from_contents(py: Python<'_>, contents: LogContents, path: String) -> PyResult<Self> {
        let channels = PyDict::new(py);
        for (topic, columns) in contents.channels {
            let channel = PyDict::new(py);
            channel.set_item(
                "log_time_ns",
                Array1::from_vec(columns.log_time_ns).into_pyarray(py),
            )?;
            for (name, values) in columns.fields {
                channel.set_item(name, Array1::from_vec(values).into_pyarray(py))?;
            }
            for (name, values) in columns.integers {
                channel.set_item(name, Array1::from_vec(values).into_pyarray(py))?;
            }
            channels.set_item(topic, channel)?;
        }
        let events = PyList::empty(py);
        for event in &contents.events {
            let item = PyDict::new(py);
            item.set_item("stamp_ns", event.stamp_ns)?;
            item.set_item("kind", &event.kind)?;
            // The detail is JSON written by the daemon; keep the text if it is not.
            match serde_json::from_str::<serde_json::Value>(&event.json) {
                Ok(value) => item.set_item("detail", json_to_py(py, &value)?)?,
                Err(_) => item.set_item("detail", &event.json)?,
            }
            events.append(item)?;
        }
        let clock_offset_ns = contents.clock_offset_ns;
        let r = &contents.recovery;
        let recovery = PyDict::new(py);
        recovery.set_item("complete", r.complete)?;
        recovery.set_item("messages", r.messages)?;
        recovery.set_item("chunks", r.chunks)?;
        recovery.set_item("bytes_read", r.bytes_read)?;
        recovery.set_item("bytes_total", r.bytes_total)?;
        recovery.set_item("stop_reason", r.stop_reason.as_deref())?;
        Ok(Self {
            channels: channels.unbind(),
            events: events.unbind(),
            recovery: recovery.unbind(),
            summary: r.to_string(),
            path,
            clock_offset_ns,
        })
    }
}

#[pymethods]
impl PyLog {
    /// The channels: ``{topic: {field: ndarray}}``.
    #[getter]
    fn channels(&self, py: Python<'_>) -> Py<PyDict> {
        self.channels.clone_ref(py)
    }

    /// The ``/events`` messages in file order: dicts with ``stamp_ns``, ``kind`` and
    /// ``detail`` (the decoded JSON).
    #[getter]
    fn events(&self, py: Python<'_>) -> Py<PyList> {
        self.events.clone_ref(py)
    }

    /// How much of the file was read: ``complete`` (a whole log with its footer),
    /// ``messages``, ``chunks`` (whole chunks read), ``bytes_read``, ``bytes_total``,
    /// ``stop_reason`` (why reading stopped early, or ``None``).
    #[getter]
    fn recovery(&self, py: Python<'_>) -> Py<PyDict> {
        self.recovery.clone_ref(py)
    }

    /// The constant from the messages' ``CLOCK_MONOTONIC`` times to their MCAP log
    /// times, ns (``CLOCK_REALTIME - CLOCK_MONOTONIC`` read once at start-up), so that
    /// ``log_time_ns - clock_offset_ns`` is monotonic and ``log_time_ns`` is ns since the
    /// Unix epoch; ``None`` for a log without the anchor (older logs, whose
    /// ``log_time_ns`` are monotonic).
    #[getter]
    fn clock_offset_ns(&self) -> Option<i64> {
        self.clock_offset_ns
    }

    /// ``recovery`` as one sentence.
    #[getter]
    fn summary(&self) -> &str {
        &self.summary
    }

    /// The file read.
    #[getter]
    fn path(&self) -> &str {
        &self.path
    }

    /// One channel's columns, e.g. ``log["/sensor"]``.
    fn __getitem__<'py>(&self, py: Python<'py>, topic: &str) -> PyResult<Bound<'py, PyAny>> {
        let channels = self.channels.bind(py);
        match channels.get_item(topic)? {
            Some(channel) => Ok(channel),
            None => {
                let known: Vec<String> = channels
                    .keys()
                    .iter()
                    .filter_map(|k| k.extract().ok())
                    .collect();
                Err(PyKeyError::new_err(format!(
                    "no channel {topic:?} in the log; channels: {}",
                    known.join(", ")
                )))
            }
        }
    }

    /// Channel names.
    fn keys(&self, py: Python<'_>) -> Vec<String> {
        self.channels
            .bind(py)
            .keys()
            .iter()
            .filter_map(|k| k.extract().ok())
            .collect()
    }

    /// The channels as pandas DataFrames indexed by ``log_time_ns``.
    ///
    /// Parameters
    /// ----------
    /// channel : str, optional
    ///     One channel; all of them (a dict of DataFrames) if omitted.
    ///
    /// Returns
    /// -------
    /// pandas.DataFrame or dict of pandas.DataFrame
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     When pandas is not installed.
    #[pyo3(signature = (channel=None))]
    fn to_pandas<'py>(
        &self,
        py: Python<'py>,
        channel: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let pandas = py.import("pandas").map_err(|e| {
            PyImportError::new_err(format!(
                "to_pandas() needs pandas (pip install pandas): {e}"
            ))
        })?;
        let frame = |columns: Bound<'py, PyAny>| -> PyResult<Bound<'py, PyAny>> {
            let df = pandas.call_method1("DataFrame", (columns,))?;
            df.call_method1("set_index", ("log_time_ns",))
        };
        match channel {
            Some(topic) => frame(self.__getitem__(py, topic)?),
            None => {
                let out = PyDict::new(py);
                for (topic, columns) in self.channels.bind(py).iter() {
                    out.set_item(topic, frame(columns)?)?;
                }
                Ok(out.into_any())
            }
        }
    }

    fn __repr__(&self) -> String {
        format!("Log({:?}: {})", self.path, self.summary)
    }
}

/// Reads a ``standstilld`` MCAP log (decoded in Rust) into numpy arrays.
///
/// A log cut short (the daemon killed) reads up to its last whole chunk;
/// ``Log.recovery`` then says ``complete=False`` and how much was recovered. The GIL is
/// released while the file is read and decoded.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///
/// Returns
/// -------
/// Log
///
/// Raises
/// ------
/// OSError
///     The file cannot be read.
/// ValueError
///     It is not an MCAP log of this schema.
#[pyfunction]
pub fn read_log(py: Python<'_>, path: PathBuf) -> PyResult<PyLog> {
    let contents = py
        .detach(|| standstill_log::read_log(&path))
        .map_err(log_error)?;
    PyLog::from_contents(py, contents, path.display().to_string())
}

/// The log's path, from a path or a :class:`Log`.
pub(crate) fn log_path(log: &Bound<'_, PyAny>) -> PyResult<PathBuf> {
    if let Ok(read) = log.cast::<PyLog>() {
        return Ok(PathBuf::from(read.get().file()));
    }
    log.extract::<PathBuf>().map_err(|_| {
        crate::errors::argument_error(format!(
            "log must be a path (str or os.PathLike) or a standstill.Log, got {}",
            log.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "an object".into())
        ))
    })
}
