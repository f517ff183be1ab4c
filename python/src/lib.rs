//! `pmsmc._native`: the compiler library as a Python extension module, under the Python
//! package `pmsmc` (`python/pmsmc/`), which is the API users see.
//!
//! Owns: the calls into the public API of `pmsmc` and `pmsmc-sim` (compile, the check
//! report, the back ends through `pmsmc_sim::emit`, the golden vectors, the flux map, the
//! scenarios) and the exact interpreter over a whole trace ([`program`]), with the
//! conversions between raw values and engineering units. Errors become the package's
//! exceptions (`pmsmc._errors`) with the [`pmsmc::error::Diagnostic`]'s fields.
//! Must not: compute anything the library does not (no control law, no format choice, no
//! second implementation of an op), run the CLI, or hold the GIL through a compile, a
//! simulation or a run.
//!
//! Arrays cross the boundary as little-endian bytes (`f64`, `i64`), which the Python layer
//! views with `numpy.frombuffer`: the extension needs nothing from numpy, and the wheel
//! nothing but numpy at run time.

mod convert;
mod program;
mod spec;

use pmsmc::error::{Diagnostic, Kind};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The package's exception for `d`: `pmsmc.SpecError` for bad input (the CLI's exit code
/// 2), `pmsmc.PmsmcError` for anything else, with the message, file, line, column, key and
/// kind as attributes.
pub(crate) fn py_err(py: Python<'_>, d: &Diagnostic) -> PyErr {
    let class = match d.kind {
        Kind::Input => "SpecError",
        Kind::Internal => "PmsmcError",
    };
    let made = (|| -> PyResult<Bound<'_, PyAny>> {
        let cls = py.import("pmsmc._errors")?.getattr(class)?;
        let kw = PyDict::new(py);
        kw.set_item("message", &d.message)?;
        kw.set_item("file", d.file.as_ref().map(|f| f.display().to_string()))?;
        kw.set_item("line", d.line)?;
        kw.set_item("column", d.column)?;
        kw.set_item("key", d.field.as_deref())?;
        kw.set_item(
            "kind",
            match d.kind {
                Kind::Input => "input",
                Kind::Internal => "internal",
            },
        )?;
        cls.call((d.to_string(),), Some(&kw))
    })();
    match made {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// A result of the library as a Python result.
pub(crate) fn ok<T>(py: Python<'_>, r: pmsmc::error::Result<T>) -> PyResult<T> {
    r.map_err(|d| py_err(py, &d))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<spec::NativeSpec>()?;
    m.add_class::<program::NativeProgram>()?;
    m.add_function(wrap_pyfunction!(convert::toml_text, m)?)?;
    m.add_function(wrap_pyfunction!(spec::targets, m)?)?;
    m.add_function(wrap_pyfunction!(spec::scenarios, m)?)?;
    Ok(())
}
