//! A compiled spec: the check report, the back ends, the golden vectors, the flux map as the
//! front end read it, the closed-loop scenarios, and the program for the interpreter.
//!
//! Owns: [`NativeSpec`], one `pmsmc::Compiled`. Must not: write a file other than through
//! `pmsmc::output::write_all` (unique temporaries, renamed all or nothing), or emit other
//! files than the CLI does for the same spec (both go through `pmsmc_sim::emit`).

use crate::{ok, program::NativeProgram};
use pmsmc::error::Diagnostic;
use pmsmc_sim::emit;
use pmsmc_sim::scenario::{self, figure::Figure, Scenario};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

/// The names `NativeSpec.emit` takes (`pmsmc_sim::emit::Target::ALL`).
#[pyfunction]
pub fn targets() -> Vec<&'static str> {
    emit::Target::ALL.map(emit::Target::name).to_vec()
}

/// The names `NativeSpec.simulate` takes, each with whether it needs the torque-ripple
/// controller.
#[pyfunction]
pub fn scenarios() -> Vec<(&'static str, bool)> {
    Scenario::ALL
        .map(|s| (s.name(), s.needs_torque_controller()))
        .to_vec()
}

#[pyclass(frozen, module = "pmsmc._native")]
pub struct NativeSpec {
    c: pmsmc::Compiled,
}

#[pymethods]
impl NativeSpec {
    /// Load the spec at `path`, ingest and check its tables, build and quantize the program
    /// (`pmsmc::compile`, what `pmsmc check` runs). The GIL is released meanwhile.
    #[staticmethod]
    fn compile(py: Python<'_>, path: PathBuf) -> PyResult<NativeSpec> {
        let c = py.detach(|| pmsmc::compile(&path));
        Ok(NativeSpec { c: ok(py, c)? })
    }

    /// `pmsmc check --report FILE.json` (`pmsmc::report::check_json`), as JSON text.
    fn check_json(&self, py: Python<'_>) -> PyResult<String> {
        serde_json::to_string(&pmsmc::report::check_json(&self.c))
            .map_err(|e| crate::py_err(py, &Diagnostic::internal(format!("the check report: {e}"))))
    }

    /// What `pmsmc check` prints (`pmsmc::report::check_summary`).
    fn summary(&self) -> String {
        pmsmc::report::check_summary(&self.c)
    }

    /// The front end's notes (what it adjusted or assumed), one line each.
    fn notes(&self) -> Vec<String> {
        self.c.notes.iter().map(|n| n.to_string()).collect()
    }

    /// Write the files of `target` (`"c"`, `"rust"`, `"hls"`, ...; `numeric` `"fixed"` or
    /// `"f32"`) into the folder `out` (created if missing), all or nothing, as `pmsmc
    /// compile` does. Returns the paths written.
    fn emit(
        &self,
        py: Python<'_>,
        target: &str,
        numeric: &str,
        out: PathBuf,
    ) -> PyResult<Vec<PathBuf>> {
        let target = ok(py, emit::Target::from_name(target))?;
        let numeric = match numeric {
            "fixed" => emit::Numeric::Fixed,
            "f32" => emit::Numeric::F32,
            other => {
                return Err(crate::py_err(
                    py,
                    &Diagnostic::input(format!(
                        "unknown numeric {other:?}; expected \"fixed\" or \"f32\""
                    ))
                    .field("numeric"),
                ))
            }
        };
        let c = &self.c;
        let r = py.detach(|| emit::files(c, target, numeric).and_then(|f| write(&out, &f)));
        ok(py, r)
    }

    /// Write the golden vectors and the C harnesses of `pmsmc vectors` into `out`.
    fn vectors(
        &self,
        py: Python<'_>,
        out: PathBuf,
        count: usize,
        trace: bool,
    ) -> PyResult<Vec<PathBuf>> {
        let c = &self.c;
        let r = py.detach(|| emit::vector_files(c, count, trace).and_then(|f| write(&out, &f)));
        ok(py, r)
    }

    /// The flux map as the front end delivered it (SI, electrical rad), before the model:
    /// `{"id", "iq", "theta"}` axis lists, `{"psi_d", "psi_q", "torque"}` flat row-major
    /// lists over (id, iq, theta) (`torque` None when the table had none), `"dims"`.
    fn flux_map<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.c.map;
        let d = PyDict::new(py);
        d.set_item(
            "id",
            (0..m.id.len).map(|k| m.id.node(k)).collect::<Vec<_>>(),
        )?;
        d.set_item(
            "iq",
            (0..m.iq.len).map(|k| m.iq.node(k)).collect::<Vec<_>>(),
        )?;
        let step = m.theta.step();
        d.set_item(
            "theta",
            (0..m.theta.len)
                .map(|k| m.theta.offset + step * k as f64)
                .collect::<Vec<_>>(),
        )?;
        d.set_item("dims", m.psi_d.dims.to_vec())?;
        d.set_item("psi_d", &m.psi_d.data)?;
        d.set_item("psi_q", &m.psi_q.data)?;
        d.set_item("torque", m.torque.as_ref().map(|t| &t.data))?;
        d.set_item("file", m.source.file.display().to_string())?;
        Ok(d)
    }

    /// A fresh program (its own copy of the quantized program) for the interpreter.
    fn program(&self) -> NativeProgram {
        NativeProgram::new(self.c.program.clone())
    }

    /// One closed-loop scenario on the independent plant (`pmsmc_sim::scenario::run`), with
    /// the CLI's knobs. Returns `(metrics JSON, Markdown table, [(trace name, CSV)],
    /// [(plot name, figure dict)], the bench's one-paragraph description)`.
    #[pyo3(signature = (name, traces, plant_delay=None, dead_time_s=None, ideal_sensors=false))]
    #[allow(clippy::type_complexity)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        name: &str,
        traces: bool,
        plant_delay: Option<u32>,
        dead_time_s: Option<f64>,
        ideal_sensors: bool,
    ) -> PyResult<(
        String,
        String,
        Vec<(String, String)>,
        Vec<(String, Bound<'py, PyDict>)>,
        String,
    )> {
        let Some(which) = Scenario::ALL.into_iter().find(|s| s.name() == name) else {
            return Err(crate::py_err(
                py,
                &Diagnostic::input(format!(
                    "unknown scenario {name:?}; expected one of {}",
                    Scenario::ALL.map(Scenario::name).join(", ")
                ))
                .field("scenario"),
            ));
        };
        let c = &self.c;
        let r = py.detach(|| -> pmsmc::error::Result<_> {
            let mut bench = scenario::Bench::new(c)?;
            if let Some(d) = plant_delay {
                if d > 4 {
                    return Err(Diagnostic::input(format!(
                        "plant_delay must be 0 to 4 samples, got {d}"
                    ))
                    .field("plant_delay"));
                }
                bench.plant.delay_samples = d as usize;
            }
            if let Some(t) = dead_time_s {
                if !(t.is_finite() && t >= 0.0 && t < c.spec.ts) {
                    return Err(Diagnostic::input(format!(
                        "dead_time_s must be at least 0 and shorter than the sampling period ({} s), got {t}",
                        c.spec.ts
                    ))
                    .field("dead_time_s"));
                }
                bench.plant.inverter.dead_time = t;
            }
            if ideal_sensors {
                bench.plant.sensors = pmsmc_sim::plant::SensorParams::ideal();
            }
            let opts = scenario::Options::default();
            let o = scenario::run(&bench, which, &opts, traces)?;
            let metrics = scenario::metrics_file(&bench, &opts, std::slice::from_ref(&o));
            Ok((o, metrics, scenario::describe(&bench)))
        });
        let (o, metrics, about) = ok(py, r)?;
        let figures = o
            .plots
            .iter()
            .map(|(n, f)| Ok((n.clone(), figure(py, f)?)))
            .collect::<PyResult<Vec<_>>>()?;
        Ok((metrics, o.table, o.traces, figures, about))
    }

    /// The spec file as loaded.
    #[getter]
    fn path(&self) -> PathBuf {
        self.c.spec.path.clone()
    }
    #[getter]
    fn name(&self) -> &str {
        &self.c.spec.name
    }
    #[getter]
    fn prefix(&self) -> &str {
        &self.c.program.prefix
    }
    /// The machine constants and the sampling the adapters need, in SI units:
    /// `pole_pairs`, `resistance_ohm`, `period_s`, `delay_samples`, `dc_link_v`, `vmax_v`, and
    /// which controllers it emits (`torque_ripple`, `current_controller`).
    fn machine<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.c.spec;
        let d = PyDict::new(py);
        d.set_item("pole_pairs", s.pole_pairs)?;
        d.set_item("resistance_ohm", s.resistance)?;
        d.set_item("period_s", s.ts)?;
        d.set_item("delay_samples", s.delay_samples)?;
        d.set_item("dc_link_v", s.vdc)?;
        d.set_item("vmax_v", s.vmax())?;
        d.set_item("torque_ripple", s.emit.torque_ripple)?;
        d.set_item("current_controller", s.emit.current)?;
        Ok(d)
    }
}

/// `files` written into `out` through `pmsmc::output::write_all`; the paths written.
fn write(out: &std::path::Path, files: &[(String, String)]) -> pmsmc::error::Result<Vec<PathBuf>> {
    let bytes: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|(n, t)| (n.clone(), t.as_bytes().to_vec()))
        .collect();
    pmsmc::output::write_all(out, &bytes, false)?;
    Ok(files.iter().map(|(n, _)| out.join(n)).collect())
}

/// A scenario chart as a dict: `{"kind": "lines", "title", "x_label", "y_label", "lines":
/// [{"name", "x", "y", "dashed"}]}` or `{"kind": "bars", ..., "categories", "groups":
/// [{"name", "values"}]}`.
fn figure<'py>(py: Python<'py>, f: &Figure) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match f {
        Figure::Lines(l) => {
            d.set_item("kind", "lines")?;
            d.set_item("title", &l.title)?;
            d.set_item("x_label", &l.x_label)?;
            d.set_item("y_label", &l.y_label)?;
            let lines = PyList::empty(py);
            for line in &l.lines {
                let e = PyDict::new(py);
                e.set_item("name", &line.name)?;
                e.set_item("x", &line.x)?;
                e.set_item("y", &line.y)?;
                e.set_item(
                    "dashed",
                    matches!(line.pen, scenario::figure::Pen::Dashed(_)),
                )?;
                lines.append(e)?;
            }
            d.set_item("lines", lines)?;
        }
        Figure::Bars(b) => {
            d.set_item("kind", "bars")?;
            d.set_item("title", &b.title)?;
            d.set_item("x_label", &b.x_label)?;
            d.set_item("y_label", &b.y_label)?;
            d.set_item("categories", &b.categories)?;
            let groups = PyList::empty(py);
            for (name, values) in &b.groups {
                let e = PyDict::new(py);
                e.set_item("name", name)?;
                e.set_item("values", values)?;
                groups.append(e)?;
            }
            d.set_item("groups", groups)?;
        }
    }
    Ok(d)
}
