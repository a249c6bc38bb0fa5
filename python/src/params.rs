//! The keyword arguments of `posefix.run()` as a [`RunConfig`]: they are turned into the TOML a
//! config file would hold and read with the config file's own code, so a keyword is named as
//! the config file's key (and as `--flag` with `-` for `_`), takes the same values, and fails
//! the same way.

use posefix::config::PARAMETERS;
use posefix::RunConfig;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

/// Where the parameters came from, as errors name it.
const SOURCE: &str = "posefix.run()";

/// The config of the keyword arguments `params` over the defaults. An unknown name is a
/// `TypeError` naming it and listing the parameters; a value of the wrong type or out of range
/// a `ValueError` naming the parameter and what it takes.
pub fn config_of(params: Option<&Bound<'_, PyDict>>) -> PyResult<RunConfig> {
    let mut table = toml::Table::new();
    if let Some(params) = params {
        for (key, value) in params.iter() {
            let key: String = key.extract()?;
            if !PARAMETERS.iter().any(|p| p.key == key) {
                return Err(PyTypeError::new_err(format!(
                    "{SOURCE} got an unknown parameter {key:?}; the parameters are: {}",
                    names()
                )));
            }
            // None: the default, as a key left out of a config file
            if value.is_none() {
                continue;
            }
            let value = toml_value(&value).map_err(|found| {
                PyValueError::new_err(format!(
                    "{SOURCE}: parameter {key:?} cannot be {found} (numbers, strings, booleans, paths and lists of numbers are)"
                ))
            })?;
            table.insert(key, value);
        }
    }
    let config = from_table(&table)?;
    config
        .validate()
        .map_err(|e| PyValueError::new_err(format!("{SOURCE}: invalid parameter: {e}")))?;
    Ok(config)
}

/// Every parameter's name, in the order of `RunConfig`'s fields.
pub fn names() -> String {
    PARAMETERS
        .iter()
        .map(|p| p.key)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Reads the table as a config file; an error names the key of the line it points at.
fn from_table(table: &toml::Table) -> PyResult<RunConfig> {
    // one key a line, in the table's order: a line number names a key
    let keys: Vec<&String> = table.keys().collect();
    let text = keys
        .iter()
        .map(|k| {
            let mut one = toml::Table::new();
            one.insert((*k).clone(), table[*k].clone());
            toml::to_string(&one).map(|t| t.trim_end().to_owned())
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| PyValueError::new_err(format!("{SOURCE}: {e}")))?
        .join("\n");
    RunConfig::from_toml(&text, SOURCE).map_err(|e| {
        let key = e
            .line
            .checked_sub(1)
            .and_then(|i| keys.get(i))
            .map(|k| format!("parameter {k:?}: "))
            .unwrap_or_default();
        PyValueError::new_err(format!("{SOURCE}: {key}{}", e.message))
    })
}

/// A Python value as TOML; `Err` names its type when TOML has no such value.
fn toml_value(value: &Bound<'_, PyAny>) -> Result<toml::Value, String> {
    // bool before int: True is an int in Python
    if value.is_instance_of::<PyBool>() {
        return value
            .extract::<bool>()
            .map(toml::Value::Boolean)
            .map_err(|e| e.to_string());
    }
    if value.is_instance_of::<PyInt>() {
        return value
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| "an integer this large".to_owned());
    }
    if value.is_instance_of::<PyFloat>() {
        return value
            .extract::<f64>()
            .map(toml::Value::Float)
            .map_err(|e| e.to_string());
    }
    if value.is_instance_of::<PyString>() {
        return value
            .extract::<String>()
            .map(toml::Value::String)
            .map_err(|e| e.to_string());
    }
    // a path (pathlib.Path, any os.PathLike)
    if value.hasattr("__fspath__").unwrap_or(false) {
        return value
            .extract::<std::path::PathBuf>()
            .map(|p| toml::Value::String(p.to_string_lossy().into_owned()))
            .map_err(|e| e.to_string());
    }
    // a list or tuple (initial_pose=(x, y, yaw)); numpy arrays convert through tolist()
    // numpy values: their Python equivalent (an array's list, a numpy scalar's number)
    if value.hasattr("tolist").unwrap_or(false) {
        let plain = value.call_method0("tolist").map_err(|e| e.to_string())?;
        return toml_value(&plain);
    }
    if let Ok(items) = value.try_iter() {
        if !value.is_instance_of::<PyDict>() {
            let items = items
                .map(|item| item.map_err(|e| e.to_string()).and_then(|i| toml_value(&i)))
                .collect::<Result<Vec<_>, _>>()?;
            return Ok(toml::Value::Array(items));
        }
    }
    let type_name = value
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    Err(format!("a {type_name}"))
}
