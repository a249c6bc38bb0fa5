//! `posefix._posefix`: the extension module under the Python package `posefix`
//! (`python/posefix/__init__.py` wraps it). Both calls run without the GIL, so other Python
//! threads go on while a log is corrected or read.

mod params;
mod tables;

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

create_exception!(
    _posefix,
    PosefixError,
    PyException,
    "A run or a read failed: the message names the file and what is wrong with it, with its causes."
);

/// posefix's error as a `PosefixError`, with its causes (`outer: inner: cause`).
fn error(e: posefix::Error) -> PyErr {
    PosefixError::new_err(format!("{e:#}"))
}

/// Corrects the log `input` into `output` with the parameters `params` (the config file's keys)
/// and returns the summary as JSON, the text `posefix run --summary` writes.
#[pyfunction]
#[pyo3(signature = (input, output, **params))]
fn run(
    py: Python<'_>,
    input: PathBuf,
    output: PathBuf,
    params: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let config = params::config_of(params)?;
    let summary = py
        .detach(|| posefix::run(&input, &output, &config))
        .map_err(error)?;
    serde_json::to_string(&summary)
        .map_err(|e| PosefixError::new_err(format!("cannot write the summary as JSON: {e}")))
}

/// Reads a posefix output back: a dict of tables (`poses`, `pairs`, `truth`, `landmarks`), each
/// a dict of columns (lists), `truth_topic` the ground truth's topic.
#[pyfunction]
#[pyo3(signature = (path, truth_topic = "/ground_truth"))]
fn read(py: Python<'_>, path: PathBuf, truth_topic: &str) -> PyResult<Py<PyDict>> {
    let t = py
        .detach(|| tables::read(&path, truth_topic))
        .map_err(error)?;
    let out = PyDict::new(py);
    for (name, table) in [
        ("poses", t.poses),
        ("pairs", t.pairs),
        ("truth", t.truth),
        ("landmarks", t.landmarks),
    ] {
        let columns = PyDict::new(py);
        for (column, values) in table.columns {
            let list = match values {
                tables::Column::Float(v) => PyList::new(py, v)?,
                tables::Column::Int(v) => PyList::new(py, v)?,
                tables::Column::Text(v) => PyList::new(py, v)?,
            };
            columns.set_item(column, list)?;
        }
        out.set_item(name, columns)?;
    }
    Ok(out.unbind())
}

/// Every parameter `run()` takes: (name, help, default as `--help` shows it, or None).
#[pyfunction]
fn parameters() -> Vec<(&'static str, String, Option<String>)> {
    let defaults = posefix::RunConfig::default();
    posefix::config::PARAMETERS
        .iter()
        .map(|p| {
            let help = p.doc.iter().map(|l| l.trim()).collect::<Vec<_>>().join(" ");
            (p.key, help, (p.default)(&defaults))
        })
        .collect()
}

/// The module: `run`, `read`, `parameters` and `PosefixError`.
#[pymodule]
fn _posefix(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(parameters, m)?)?;
    m.add("PosefixError", m.py().get_type::<PosefixError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
