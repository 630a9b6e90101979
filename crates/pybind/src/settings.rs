//! Settings structs of the core crates filled from Python dicts: the defaults, with the
//! keys the caller gives replaced. Unknown keys and wrong types are a `ValueError`
//! naming the key.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::errors::{argument_error, value_error};

/// A Python value (numbers, bools, strings, lists, dicts, None) as JSON.
pub fn py_to_json(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        let v: i64 = obj.extract()?;
        return Ok(Value::from(v));
    }
    if obj.is_instance_of::<PyFloat>() {
        let v: f64 = obj.extract()?;
        return serde_json::Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| value_error(format!("{what} must be finite, got {v}")));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::String(obj.extract()?));
    }
    if let Ok(dict) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (key, value) in dict.iter() {
            let key: String = key
                .extract()
                .map_err(|_| argument_error(format!("{what}: keys must be strings")))?;
            let inner = format!("{what}.{key}");
            map.insert(key, py_to_json(&value, &inner)?);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() || obj.hasattr("tolist")? {
        let items = if obj.hasattr("tolist")? {
            obj.call_method0("tolist")?
        } else {
            obj.clone()
        };
        if let Ok(scalar) = items.extract::<f64>() {
            return py_to_json(&PyFloat::new(obj.py(), scalar).into_any(), what);
        }
        let mut out = Vec::new();
        for item in items.try_iter()? {
            out.push(py_to_json(&item?, what)?);
        }
        return Ok(Value::Array(out));
    }
    // numpy scalars and other numbers.
    if let Ok(v) = obj.extract::<f64>() {
        return py_to_json(&PyFloat::new(obj.py(), v).into_any(), what);
    }
    Err(argument_error(format!(
        "{what}: cannot use a value of type {}",
        obj.get_type().name()?
    )))
}

/// `default` with the entries of `overrides` replaced, checked by deserialization.
pub fn overlay<T: Serialize + DeserializeOwned>(
    default: T,
    overrides: Option<&Bound<'_, PyDict>>,
    what: &str,
) -> PyResult<T> {
    let Some(overrides) = overrides else {
        return Ok(default);
    };
    let Value::Object(mut base) =
        serde_json::to_value(&default).map_err(|e| value_error(e.to_string()))?
    else {
        return Err(argument_error(format!("{what}: not a settings struct")));
    };
    for (key, value) in overrides.iter() {
        let key: String = key
            .extract()
            .map_err(|_| argument_error(format!("{what}: keys must be strings")))?;
        if !base.contains_key(&key) {
            let mut known: Vec<&String> = base.keys().collect();
            known.sort();
            let known: Vec<&str> = known.iter().map(|s| s.as_str()).collect();
            return Err(argument_error(format!(
                "{what}: unknown key {key:?}; known keys: {}",
                known.join(", ")
            )));
        }
        let inner = format!("{what}[{key:?}]");
        base.insert(key, py_to_json(&value, &inner)?);
    }
    serde_json::from_value(Value::Object(base)).map_err(|e| argument_error(format!("{what}: {e}")))
}

/// The settings as a Python dict (for showing the defaults).
pub fn to_dict<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_value(value).map_err(|e| value_error(e.to_string()))?;
    crate::convert::json_to_py(py, &json)
}
