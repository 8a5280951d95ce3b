//! Plain Python data (dicts, lists, numbers, str) to and from TOML values, the in-memory form
//! in which the wagon's parameters and the track's sections reach their serde types. Unlike
//! JSON text, a TOML value carries NaN and the infinities, so the core's validation sees them
//! and names them.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use toml::{Table, Value};

use crate::error::invalid_input;

/// `path.key`, or `key` at the top.
fn dotted(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A Python value as a value of a parameter tree (the wagon's `WagonParams::to_table` layout,
/// the track's sections): bool,
/// int, float (NaN and infinities kept, for the validation to name), str, list or tuple, dict.
/// Only the shape is checked here; names, types and ranges are the validation's. `path` names
/// the value in errors.
pub(crate) fn py_to_value(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    // bool before int: True is an int to Python
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::Integer(i));
        }
        // beyond 64 bits only a float parameter can take it, rounded as float() would
        return obj
            .extract::<f64>()
            .map(Value::Float)
            .map_err(|_| invalid_input(format!("{path}: integer out of the range of a float")));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(obj.extract::<f64>()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_string()));
    }
    if obj.is_instance_of::<PyDict>() {
        return py_to_table(obj, path).map(Value::Table);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj
            .try_iter()?
            .enumerate()
            .map(|(i, item)| py_to_value(&item?, &format!("{path}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(Value::Array(items));
    }
    Err(invalid_input(format!(
        "{path} must be a number, bool, str, list or dict, got {}",
        obj.get_type().name()?
    )))
}

/// A Python dict as a table of the parameter tree (see [`py_to_value`]).
pub(crate) fn py_to_table(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Table> {
    let what = if path.is_empty() {
        "wagon parameters"
    } else {
        path
    };
    let dict = obj.cast::<PyDict>().map_err(|_| {
        invalid_input(format!(
            "{what} must be a dict of named values, got {}",
            obj.get_type()
                .name()
                .map_or_else(|_| "?".to_string(), |n| n.to_string())
        ))
    })?;
    let mut table = Table::new();
    for (key, value) in dict.iter() {
        let Ok(key) = key.cast::<PyString>() else {
            return Err(invalid_input(format!(
                "{what}: parameter names must be str, got {}",
                key.repr()?
            )));
        };
        let key = key.to_str()?;
        let value = py_to_value(&value, &dotted(path, key))?;
        table.insert(key.to_string(), value);
    }
    Ok(table)
}

/// A value of the parameter tree as the Python object of `Wagon.parameters`: float, int,
/// bool, str, list or dict (in the tree's order).
pub(crate) fn value_to_py<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Float(f) => PyFloat::new(py, *f).into_any(),
        Value::Integer(i) => PyInt::new(py, *i).into_any(),
        Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|v| value_to_py(py, v))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Table(t) => {
            let dict = PyDict::new(py);
            for (k, v) in t {
                dict.set_item(k, value_to_py(py, v)?)?;
            }
            dict.into_any()
        }
    })
}
