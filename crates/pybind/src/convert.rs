//! Conversions between Python objects and the core crates' nalgebra types.
//!
//! Inputs: anything `numpy.asarray` understands and that holds real numbers (lists,
//! integer arrays, float32) becomes float64; a float64 ndarray is read in place. Every
//! check names the argument and says what was expected, in Python's shape notation.
//! Outputs: float64 (or complex128) ndarrays that take over the Rust buffer.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use numpy::ndarray::{Array1, Array2, ArrayViewD, Dimension};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyInt, PyList};

use crate::errors::{argument_error, dimension_error, value_error};

/// A shape as Python prints it: `(3, 2)`, `(4,)`, `()`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_owned(),
        [only] => format!("({only},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// `obj` as a float64 ndarray of any dimension: read in place when it already is one,
/// converted otherwise. Rejects non-numeric, complex, boolean and ragged input.
pub fn real_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(array) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(array.clone());
    }
    let py = obj.py();
    let numpy = py.import("numpy")?;
    let array = numpy
        .call_method1("asarray", (obj,))
        .map_err(|e| value_error(format!("{name} must be an array of real numbers: {e}")))?;
    let dtype = array.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        let dtype_name: String = dtype.str()?.extract()?;
        return Err(value_error(format!(
            "{name} must hold real numbers, got dtype {dtype_name}"
        )));
    }
    let converted = array.call_method1("astype", ("float64",))?;
    Ok(converted.cast_into::<PyArrayDyn<f64>>()?)
}

/// Fails with a message naming the first non-finite entry of `values`.
fn check_finite(values: &ArrayViewD<'_, f64>, name: &str) -> PyResult<()> {
    if let Some((index, value)) = values.indexed_iter().find(|(_, v)| !v.is_finite()) {
        let index: Vec<usize> = index.slice().to_vec();
        return Err(value_error(format!(
            "{name} must be finite, got {value} at index {}",
            shape_text(&index)
        )));
    }
    Ok(())
}

/// A Python `float` or `int` (not `bool`) as a number, without going through numpy: the
/// scalar weights of a design call (`R = 2.0`) are read in tens of nanoseconds.
fn plain_number(obj: &Bound<'_, PyAny>) -> Option<f64> {
    if obj.is_exact_instance_of::<PyFloat>() || obj.is_exact_instance_of::<PyInt>() {
        obj.extract::<f64>().ok()
    } else {
        None
    }
}

/// Fails with a message naming the first non-finite entry of a C-ordered matrix.
fn check_finite_rows(values: &[f64], cols: usize, name: &str) -> PyResult<()> {
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "{name} must be finite, got {} at index {}",
            values[k],
            shape_text(&[k / cols.max(1), k % cols.max(1)])
        )));
    }
    Ok(())
}

/// `obj` as a finite matrix. A 0-d value (a scalar) is a 1 x 1 matrix, for weights like
/// `R = 2.0`; otherwise the input must be 2-D.
///
/// The common cases take a short path, because a design call from Python is a few
/// microseconds in all: a Python number, and a C-ordered float64 array, which is copied
/// from its buffer in one pass.
pub fn matrix(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<DMatrix<f64>> {
    if let Some(value) = plain_number(obj) {
        finite_scalar(value, name)?;
        return Ok(DMatrix::from_element(1, 1, value));
    }
    let array = real_array(obj, name)?;
    let readonly = array.readonly();
    let view = readonly.as_array();
    if let (&[rows, cols], Some(values)) = (view.shape(), view.as_slice()) {
        check_finite_rows(values, cols, name)?;
        return Ok(DMatrix::from_row_slice(rows, cols, values));
    }
    check_finite(&view, name)?;
    match *view.shape() {
        [] => Ok(DMatrix::from_element(1, 1, view[[].as_slice()])),
        [rows, cols] => Ok(DMatrix::from_fn(rows, cols, |i, j| view[[i, j].as_slice()])),
        ref other => Err(dimension_error(format!(
            "{name} must be a 2-D array, got shape {}",
            shape_text(other)
        ))),
    }
}

/// `obj` as a finite vector of `expected` entries (any length when `None`). A scalar is
/// accepted where one entry is expected.
pub fn vector(obj: &Bound<'_, PyAny>, name: &str, expected: Option<usize>) -> PyResult<Vec<f64>> {
    let array = real_array(obj, name)?;
    let readonly = array.readonly();
    let view = readonly.as_array();
    check_finite(&view, name)?;
    let values: Vec<f64> = match *view.shape() {
        [] if expected.is_none_or(|n| n == 1) => vec![view[[].as_slice()]],
        [_] => view.iter().copied().collect(),
        ref other => {
            let wanted = expected.map_or_else(|| "(n,)".to_owned(), |n| shape_text(&[n]));
            return Err(dimension_error(format!(
                "{name} must be a 1-D array of shape {wanted}, got shape {}",
                shape_text(other)
            )));
        }
    };
    if let Some(n) = expected
        && values.len() != n
    {
        return Err(dimension_error(format!(
            "{name} must have shape {}, got shape {}",
            shape_text(&[n]),
            shape_text(&[values.len()])
        )));
    }
    Ok(values)
}

/// A finite float argument.
pub fn finite_scalar(value: f64, name: &str) -> PyResult<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(value_error(format!("{name} must be finite, got {value}")))
    }
}

/// A finite, strictly positive float argument.
pub fn positive_scalar(value: f64, name: &str) -> PyResult<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(argument_error(format!(
            "{name} must be positive and finite, got {value}"
        )))
    }
}

/// Fails unless `m` has exactly `rows` x `cols` entries.
pub fn expect_shape(m: &DMatrix<f64>, name: &str, rows: usize, cols: usize) -> PyResult<()> {
    if m.shape() == (rows, cols) {
        Ok(())
    } else {
        Err(dimension_error(format!(
            "{name} must have shape {}, got shape {}",
            shape_text(&[rows, cols]),
            shape_text(&[m.nrows(), m.ncols()])
        )))
    }
}

/// Fails unless `m` is square and not empty; returns its size.
pub fn expect_square(m: &DMatrix<f64>, name: &str) -> PyResult<usize> {
    if m.is_square() && m.nrows() > 0 {
        Ok(m.nrows())
    } else {
        Err(dimension_error(format!(
            "{name} must be square and non-empty, got shape {}",
            shape_text(&[m.nrows(), m.ncols()])
        )))
    }
}

/// A pair of float64 matrices, e.g. `(A, B)`.
pub type MatrixPair<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// A pair of float64 vectors, e.g. `(lower, upper)`.
pub type VectorPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// A matrix as a C-ordered float64 ndarray (small: the copy into row order is free).
pub fn matrix_to_py<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn(m.shape(), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A vector as a float64 ndarray, taking over the buffer.
pub fn vec_to_py<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(v).into_pyarray(py)
}

/// A nalgebra column vector as a float64 ndarray.
pub fn dvector_to_py<'py>(py: Python<'py>, v: &DVector<f64>) -> Bound<'py, PyArray1<f64>> {
    vec_to_py(py, v.iter().copied().collect())
}

/// Complex values (poles, eigenvalues) as a complex128 ndarray.
pub fn complex_to_py<'py>(py: Python<'py>, v: Vec<Complex64>) -> Bound<'py, PyArray1<Complex64>> {
    Array1::from_vec(v).into_pyarray(py)
}

/// `obj` as complex values (poles): real or complex numbers, 1-D, finite.
pub fn complex_vector(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Complex64>> {
    let py = obj.py();
    let numpy = py.import("numpy")?;
    let array = numpy
        .call_method1("asarray", (obj,))
        .map_err(|e| value_error(format!("{name} must be an array of numbers: {e}")))?;
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f" | "c") {
        let dtype_name: String = array.getattr("dtype")?.str()?.extract()?;
        return Err(value_error(format!(
            "{name} must hold real or complex numbers, got dtype {dtype_name}"
        )));
    }
    let ndim: usize = array.getattr("ndim")?.extract()?;
    let array = if ndim == 0 {
        array.call_method1("reshape", (1,))?
    } else {
        array
    };
    let shape: Vec<usize> = array.getattr("shape")?.extract()?;
    if shape.len() != 1 {
        return Err(dimension_error(format!(
            "{name} must be a 1-D array, got shape {}",
            shape_text(&shape)
        )));
    }
    let array = array.call_method1("astype", ("complex128",))?;
    let array = array.cast_into::<PyArray1<Complex64>>()?;
    let values: Vec<Complex64> = array.readonly().as_array().iter().copied().collect();
    if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(value_error(format!(
            "{name} must be finite, got {v} at index {i}"
        )));
    }
    Ok(values)
}

/// A JSON value (a preset, a report) as plain Python objects.
pub fn json_to_py<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(json_to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (key, item) in map {
                dict.set_item(key, json_to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// The floor of a call through the binding, for the benchmarks: converts each argument
/// as a design function converts its matrices (a scalar, a list or an array) and returns
/// them as new float64 arrays, as a design function returns its results. Whatever a call
/// of `dlqr` or `c2d` costs beyond this with the same arrays is the solver's.
#[pyfunction]
#[pyo3(signature = (*arrays))]
pub fn _binding_floor<'py>(
    py: Python<'py>,
    arrays: Vec<Bound<'py, PyAny>>,
) -> PyResult<Vec<Bound<'py, PyArray2<f64>>>> {
    arrays
        .iter()
        .map(|a| Ok(matrix_to_py(py, &matrix(a, "array")?)))
        .collect()
}
