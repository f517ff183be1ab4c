//! A quantized program run by the exact interpreter (`pmsmc::interp::Interpreter`), step by
//! step or over a whole trace, with its ports described and the conversions between raw
//! values and engineering units.
//!
//! Owns: [`NativeProgram`]: the loop over a trace (inputs and outputs as flat little-endian
//! `i64` arrays, step-major), optionally from a given state before every step (replaying
//! golden vectors), and the conversions: a raw input saturated to its field as
//! `<prefix>_in_<field>_from_raw` does (an angle's low 32 bits); an engineering value rounded
//! to nearest with ties away from zero and saturated, NaN to the minimum, as
//! `<prefix>_in_<field>_from_si` does but from `f64` (an angle in rad wraps to the nearest
//! binary angle, `pmsmc::ir::binary_angle`; NaN and infinities give 0); a raw output or
//! state times its format's LSB. Must not: evaluate an op itself (the interpreter does), or
//! let a value wider than its field reach the interpreter.

use pmsmc::back::lir::{field_type, T};
use pmsmc::interp::Interpreter;
use pmsmc::ir::{binary_angle, Program, Ty, V};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

#[pyclass(module = "pmsmc._native")]
pub struct NativeProgram {
    p: Program,
    /// Interpreter results outside their format, over every run (the overflow proof says 0).
    #[pyo3(get)]
    overflows: u64,
}

/// How a field reads: a fixed-point number, a binary angle, or an integer (counts, status).
fn kind(p: &Program, v: V) -> &'static str {
    if p.nodes[v].ty == Ty::Angle {
        "angle"
    } else if pmsmc::back::is_integer_field(p, v) {
        "integer"
    } else {
        "fixed"
    }
}

fn ctype(t: T) -> &'static str {
    match t {
        T::I16 => "int16_t",
        T::I32 => "int32_t",
        T::U32 => "uint32_t",
        _ => "int64_t",
    }
}

/// The LSB of node `v`'s field in engineering units (rad for an angle).
fn lsb(p: &Program, v: V) -> f64 {
    if p.nodes[v].ty == Ty::Angle {
        std::f64::consts::TAU / 4294967296.0
    } else {
        p.fmt(v).lsb()
    }
}

fn decode_i64(b: &[u8]) -> Vec<i64> {
    b.chunks_exact(8)
        .map(|c| i64::from_le_bytes(c.try_into().expect("chunks of 8")))
        .collect()
}

fn decode_f64(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("chunks of 8")))
        .collect()
}

fn encode<T: Copy, const N: usize>(v: &[T], to: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    let mut o = Vec::with_capacity(v.len() * N);
    for &x in v {
        o.extend_from_slice(&to(x));
    }
    o
}

impl NativeProgram {
    pub fn new(p: Program) -> NativeProgram {
        NativeProgram { p, overflows: 0 }
    }

    fn input_nodes(&self) -> Vec<V> {
        self.p.inputs.iter().map(|i| i.node).collect()
    }

    /// Raw input `x` of the field of node `v`, saturated as `_from_raw` does.
    fn saturate(&self, v: V, x: i64) -> i64 {
        if self.p.nodes[v].ty == Ty::Angle {
            x & 0xffff_ffff
        } else {
            let f = self.p.fmt(v);
            x.clamp(f.min_raw(), f.max_raw())
        }
    }

    /// Engineering value `x` of the field of node `v` as a raw value.
    fn raw_of_si(&self, v: V, x: f64) -> i64 {
        if self.p.nodes[v].ty == Ty::Angle {
            if x.is_finite() {
                binary_angle(x) as i64
            } else {
                0
            }
        } else {
            let f = self.p.fmt(v);
            let y = x * (f.frac as f64).exp2();
            if y.is_nan() {
                f.min_raw()
            } else {
                // round half away from zero, then saturate (exact for |y| < 2^53)
                let r = y.round();
                if r >= f.max_raw() as f64 {
                    f.max_raw()
                } else if r <= f.min_raw() as f64 {
                    f.min_raw()
                } else {
                    r as i64
                }
            }
        }
    }

    fn check_len(what: &str, got: usize, rows: usize, cols: usize) -> PyResult<()> {
        if got != rows * cols * 8 {
            return Err(PyValueError::new_err(format!(
                "{what}: {got} bytes for {rows} steps of {cols} values (expected {})",
                rows * cols * 8
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl NativeProgram {
    /// The input ports in step order: dicts of `name`, `unit`, `kind` (`"fixed"`, `"angle"`,
    /// `"integer"`), `ctype` (the C field's type), `width`, `frac`, `lo`, `hi` (the declared
    /// range, engineering units), `lsb`, `doc`.
    fn inputs<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let p = &self.p;
        p.inputs
            .iter()
            .map(|i| {
                let d = self.port(py, i.node, &i.name, i.unit, &i.doc)?;
                d.set_item("lo", i.lo)?;
                d.set_item("hi", i.hi)?;
                Ok(d)
            })
            .collect()
    }

    /// The outputs in order, as `inputs` describes ports (`lo`, `hi`: the proven range).
    fn outputs<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let p = &self.p;
        p.outputs
            .iter()
            .map(|o| {
                let d = self.port(py, o.value, &o.name, p.nodes[o.value].unit, &o.doc)?;
                let i = p.info(o.value);
                d.set_item("lo", i.lo)?;
                d.set_item("hi", i.hi)?;
                Ok(d)
            })
            .collect()
    }

    /// The state variables in order (`init`: the value after reset).
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let p = &self.p;
        p.states
            .iter()
            .map(|s| {
                let d = self.port(py, s.node, &s.name, s.unit, &s.doc)?;
                d.set_item("lo", s.lo)?;
                d.set_item("hi", s.hi)?;
                d.set_item("init", s.init)?;
                Ok(d)
            })
            .collect()
    }

    /// The names of the status bits, bit k first (empty without a `status` output).
    fn status_bits(&self) -> Vec<String> {
        pmsmc::back::status_flags(&self.p)
    }

    #[getter]
    fn prefix(&self) -> &str {
        &self.p.prefix
    }

    /// The raw reset state.
    fn reset_state(&self) -> Vec<i64> {
        Interpreter::new(&self.p).reset_state()
    }

    /// Inputs in engineering units (`f64`, `n` steps) as raw values (`i64`).
    fn inputs_from_si<'py>(
        &self,
        py: Python<'py>,
        si: &[u8],
        n: usize,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let nodes = self.input_nodes();
        Self::check_len("inputs", si.len(), n, nodes.len())?;
        let x = decode_f64(si);
        let raw: Vec<i64> = x
            .iter()
            .enumerate()
            .map(|(k, &v)| self.raw_of_si(nodes[k % nodes.len()], v))
            .collect();
        Ok(PyBytes::new(py, &encode(&raw, i64::to_le_bytes)))
    }

    /// Raw inputs (`i64`, `n` steps) saturated to their fields.
    fn saturate_inputs<'py>(
        &self,
        py: Python<'py>,
        raw: &[u8],
        n: usize,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let nodes = self.input_nodes();
        Self::check_len("inputs", raw.len(), n, nodes.len())?;
        let x = decode_i64(raw);
        let s: Vec<i64> = x
            .iter()
            .enumerate()
            .map(|(k, &v)| self.saturate(nodes[k % nodes.len()], v))
            .collect();
        Ok(PyBytes::new(py, &encode(&s, i64::to_le_bytes)))
    }

    /// The LSBs (engineering units per count) of the outputs or (`states`) the state
    /// variables, in order: raw times LSB is the engineering value.
    fn lsbs(&self, states: bool) -> Vec<f64> {
        let p = &self.p;
        if states {
            p.states.iter().map(|s| lsb(p, s.node)).collect()
        } else {
            p.outputs.iter().map(|o| lsb(p, o.value)).collect()
        }
    }

    /// Run `n` steps of raw `inputs` (`i64`, step-major) from `state`, carrying the state
    /// from each step to the next, or with `starts` (`i64`, `n` states) from the given state
    /// before every step. Returns the outputs (`i64`, `n` x outputs), with `want_states` the
    /// state after every step (`n` x states), and the state after the last step. The GIL is
    /// released meanwhile.
    #[pyo3(signature = (inputs, n, state, starts=None, want_states=false))]
    #[allow(clippy::type_complexity)]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        inputs: &[u8],
        n: usize,
        state: Vec<i64>,
        starts: Option<&[u8]>,
        want_states: bool,
    ) -> PyResult<(Bound<'py, PyBytes>, Option<Bound<'py, PyBytes>>, Vec<i64>)> {
        let p = &self.p;
        let (ni, no, ns) = (p.inputs.len(), p.outputs.len(), p.states.len());
        Self::check_len("inputs", inputs.len(), n, ni)?;
        if state.len() != ns {
            return Err(PyValueError::new_err(format!(
                "state: {} values for {ns} state variables",
                state.len()
            )));
        }
        let starts = match starts {
            Some(b) => {
                Self::check_len("starts", b.len(), n, ns)?;
                Some(decode_i64(b))
            }
            None => None,
        };
        let nodes = self.input_nodes();
        let mut x = decode_i64(inputs);
        for (k, v) in x.iter_mut().enumerate() {
            *v = self.saturate(nodes[k % ni], *v);
        }
        for (k, s) in starts.iter().flatten().enumerate() {
            let f = p.state_fmt(k % ns);
            if !f.holds(*s as i128) {
                return Err(PyValueError::new_err(format!(
                    "starts: step {}: state {} = {s} does not fit its format ({} bits)",
                    k / ns,
                    p.states[k % ns].name,
                    f.width
                )));
            }
        }
        let (out, seen, last, over) = py.detach(move || {
            let mut it = Interpreter::new(p);
            let mut st = state;
            let mut out = Vec::with_capacity(n * no);
            let mut seen = Vec::with_capacity(if want_states { n * ns } else { 0 });
            for k in 0..n {
                if let Some(s) = &starts {
                    st.copy_from_slice(&s[k * ns..(k + 1) * ns]);
                }
                out.extend(it.step(&mut st, &x[k * ni..(k + 1) * ni]));
                if want_states {
                    seen.extend_from_slice(&st);
                }
            }
            (out, seen, st, it.overflows)
        });
        self.overflows += over;
        let seen = want_states.then(|| PyBytes::new(py, &encode(&seen, i64::to_le_bytes)));
        Ok((
            PyBytes::new(py, &encode(&out, i64::to_le_bytes)),
            seen,
            last,
        ))
    }
}

impl NativeProgram {
    fn port<'py>(
        &self,
        py: Python<'py>,
        v: V,
        name: &str,
        unit: &str,
        doc: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.p;
        let d = PyDict::new(py);
        d.set_item("name", name)?;
        d.set_item(
            "unit",
            if p.nodes[v].ty == Ty::Angle {
                "rad"
            } else {
                unit
            },
        )?;
        d.set_item("kind", kind(p, v))?;
        d.set_item("ctype", ctype(field_type(p, v)))?;
        let (w, f) = if p.nodes[v].ty == Ty::Angle {
            (32, 32)
        } else {
            let f = p.fmt(v);
            (f.width, f.frac)
        };
        d.set_item("width", w)?;
        d.set_item("frac", f)?;
        d.set_item("lsb", lsb(p, v))?;
        d.set_item("doc", doc)?;
        Ok(d)
    }
}
