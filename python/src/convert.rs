//! A Python dict as the text of a spec file: what `pmsmc.Spec.from_dict` hands the spec
//! loader, so a spec built in Python is validated by exactly the rules of a file.
//!
//! Owns: the conversion of nested dicts, lists and scalars (bool, int, float, str, numpy
//! scalars through `__index__` and `__float__`) to TOML. Must not: validate keys or values
//! (the spec loader does, with the same messages as for a file).

use pmsmc::error::Diagnostic;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// The TOML text of `d` (a dict of the spec's sections). A value TOML cannot hold (None,
/// an array, an object) is a `SpecError` naming its dotted key.
///
/// Each section is a `[header]`; every table inside one is an inline table, the layout of
/// the example specs (`[tables.columns]`-style headers of implicit tables have no span for
/// the loader's error locations).
#[pyfunction]
pub fn toml_text(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<String> {
    let table = table(d, "").map_err(|e| crate::py_err(py, &e))?;
    let mut head = String::new();
    let mut sections = String::new();
    for (k, v) in &table {
        let key = bare(k);
        match v {
            toml::Value::Table(t) => {
                sections.push_str(&format!("\n[{key}]\n"));
                for (k2, v2) in t {
                    sections.push_str(&format!("{} = {v2}\n", bare(k2)));
                }
            }
            _ => head.push_str(&format!("{key} = {v}\n")),
        }
    }
    Ok(head + &sections)
}

/// A key as TOML writes it: bare when it can be, else quoted.
fn bare(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        toml::Value::String(k.to_string()).to_string()
    }
}

fn table(d: &Bound<'_, PyDict>, path: &str) -> Result<toml::Table, Diagnostic> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| {
            Diagnostic::input(format!(
                "a key of {} is not a string",
                if path.is_empty() { "the spec" } else { path }
            ))
        })?;
        let dotted = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        t.insert(key, value(&v, &dotted)?);
    }
    Ok(t)
}

fn value(v: &Bound<'_, PyAny>, path: &str) -> Result<toml::Value, Diagnostic> {
    let bad = |what: &str| {
        Diagnostic::input(format!(
            "{what} cannot be a spec value; expected a number, a string, a boolean, a list or a dict"
        ))
        .field(path)
    };
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract().map_err(|_| bad("this"))?));
    }
    if v.is_instance_of::<PyInt>() {
        return v
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| bad("an integer beyond 64 bits"));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract().map_err(|_| bad("this"))?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract().map_err(|_| bad("this"))?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(toml::Value::Table(table(d, path)?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut a = vec![];
        for (k, x) in v.try_iter().map_err(|_| bad("this"))?.enumerate() {
            let x = x.map_err(|_| bad("this"))?;
            a.push(value(&x, &format!("{path}[{k}]"))?);
        }
        return Ok(toml::Value::Array(a));
    }
    if v.is_none() {
        return Err(bad("None (leave the key out for its default)"));
    }
    // numpy scalars: integers have __index__, floats __float__ (a bool_ has neither as such)
    let type_name = v
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_default();
    if type_name == "bool_" {
        return Ok(toml::Value::Boolean(
            v.is_truthy().map_err(|_| bad("this"))?,
        ));
    }
    if v.hasattr("__index__").unwrap_or(false) {
        if let Ok(i) = v.extract::<i64>() {
            return Ok(toml::Value::Integer(i));
        }
    }
    if v.hasattr("shape").unwrap_or(false) {
        if let Ok(f) = v.extract::<f64>() {
            return Ok(toml::Value::Float(f));
        }
        if let Ok(l) = v.call_method0("tolist") {
            return value(&l, path);
        }
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(bad(&format!("a value of type {type_name}")))
}
