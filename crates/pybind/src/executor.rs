//! Sweeps on a `concurrent.futures.Executor`: the same call split into chunks, each chunk
//! submitted as a call of the same function (in-process on threads, on processes, or on
//! a Dask cluster: `dask.distributed.Client` is an executor), and the results joined in
//! input order. Each cell of a sweep is a pure function of its input, so the joined
//! result is the in-process one bit for bit, whatever the executor and the chunking.
//!
//! What crosses to another process is pickled: a `Model` by its preset (or its `A`, `B`)
//! and a `RecoveryMap` by its arrays (`__reduce__` on both).

use std::ops::Range;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::errors::{argument_error, value_error};
use crate::models::PyModel;

/// The ranges of `n` items in `chunks` nearly equal, consecutive pieces (none empty).
pub(crate) fn split(n: usize, chunks: usize) -> Vec<Range<usize>> {
    let chunks = chunks.clamp(1, n.max(1));
    let (size, extra) = (n / chunks, n % chunks);
    let mut start = 0;
    (0..chunks)
        .map(|i| {
            let len = size + usize::from(i < extra);
            let range = start..start + len;
            start += len;
            range
        })
        .filter(|r| !r.is_empty())
        .collect()
}

/// The checked chunk count: `None` for one chunk per item up to 32.
pub(crate) fn chunk_count(chunks: Option<i64>, items: usize) -> PyResult<usize> {
    match chunks {
        None => Ok(items.clamp(1, 32)),
        Some(c) if c >= 1 => Ok(usize::try_from(c).unwrap_or(usize::MAX)),
        Some(c) => Err(argument_error(format!(
            "chunks must be at least 1, got {c}"
        ))),
    }
}

/// Submits `function(*args, **kwargs)` for every chunk to `executor` (all first, so
/// that they run concurrently), then waits for each result in order. An exception of a
/// chunk is raised here, as the in-process call would have raised it.
pub(crate) fn run_chunks<'py>(
    executor: &Bound<'py, PyAny>,
    function: &str,
    calls: Vec<(Bound<'py, PyTuple>, Bound<'py, PyDict>)>,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let py = executor.py();
    if !executor.hasattr("submit")? {
        return Err(argument_error(
            "executor must be a concurrent.futures.Executor (an object with submit())",
        ));
    }
    let function = py.import("standstill._core")?.getattr(function)?;
    let futures = calls
        .into_iter()
        .map(|(args, kwargs)| {
            let mut all = vec![function.clone()];
            all.extend(args.iter());
            executor.call_method("submit", PyTuple::new(py, all)?, Some(&kwargs))
        })
        .collect::<PyResult<Vec<_>>>()?;
    futures
        .into_iter()
        .map(|future| future.call_method0("result"))
        .collect()
}

/// A preset model rebuilt from its preset as JSON, what a pickled `Model` carries. (The
/// preset was checked when the model was made; like any pickle, it is trusted.)
#[pyfunction]
pub fn _model_from_preset(preset_json: &str, motor: bool) -> PyResult<PyModel> {
    let preset: standstill_dynamics::Preset = serde_json::from_str(preset_json)
        .map_err(|e| value_error(format!("a pickled model's preset does not parse: {e}")))?;
    Ok(PyModel::from_preset(preset, motor))
}

#[cfg(test)]
mod tests {
    use super::split;

    #[test]
    fn chunks_cover_the_items_in_order_without_gaps() {
        for n in 0..20 {
            for chunks in 1..25 {
                let ranges = split(n, chunks);
                let flat: Vec<usize> = ranges.iter().flat_map(|r| r.clone()).collect();
                assert_eq!(flat, (0..n).collect::<Vec<_>>(), "n {n}, chunks {chunks}");
                assert!(ranges.len() <= chunks.max(1));
                let sizes: Vec<usize> = ranges.iter().map(ExactSizeIterator::len).collect();
                if let (Some(lo), Some(hi)) = (sizes.iter().min(), sizes.iter().max()) {
                    assert!(hi - lo <= 1);
                }
            }
        }
    }
}
