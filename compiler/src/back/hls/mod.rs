//! HLS C++ back end: a quantized [`Program`] as a Vitis HLS project folder.
//!
//! Owns: the HLS C++ spelling of the numeric contract (`docs/numeric-contract.md`) on
//! `ap_int` types, the HLS directives (interface, pipeline, allocation, ROM storage and
//! partitioning), the C-simulation testbench, `run_hls.tcl`, and the resource estimates from
//! the IR ([`estimate`]). Must not: re-derive formats or constants (it prints the shared
//! lowering, [`crate::back::lir`], like the C and Rust back ends), or compute expected values
//! (the testbench replays [`crate::vectors`]).
//!
//! The emitted interface, for a program with prefix `foo` (`foo.h`):
//! - `foo_inputs_t`, `foo_outputs_t`, `foo_state_t`: one field per input port, output and
//!   state variable, in IR order, named like them; `ap_int<W>` of exactly the width `W` of
//!   the field's format (`FOO_IN_<FIELD>_FRAC` ... give the fraction bits), `ap_uint<32>` for
//!   binary angles; the X-macros `FOO_INPUT_FIELDS(X)` ... list them as `X(name, type, frac)`.
//! - `void foo_reset(foo_state_t &s);`
//! - `void foo_step(const foo_inputs_t &in, const foo_state_t &s, foo_outputs_t &out,
//!   foo_state_t &next);` the step as a pure function (the caller holds the state): the HLS
//!   top of the throughput setting, `PIPELINE II=<ii>`, one port per field.
//! - `void foo_top(const foo_inputs_t &in, foo_outputs_t &out, bool reset);` one axis with its
//!   state in registers: the HLS top of the area setting (`ALLOCATION` of the multipliers).
//!
//! The folder ([`folder`]): `foo.h`, `foo.cpp`, `tb_foo.cpp`, the vector files
//! `foo_vectors.txt` and `foo_trace.txt`, `run_hls.tcl` and `foo_estimate.txt`. It is
//! self-contained: `g++ -std=c++14 -I. -I<ap_types> *.cpp` builds the testbench.

mod bench;
pub mod estimate;
pub mod ranges;
mod writer;

use crate::error::Result;
use crate::ir::Program;
use crate::spec::Hls;
use crate::vectors::{Kind, Vectors};

/// What the HLS back end can be asked to do differently.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Options {
    /// Symbol and file prefix; `None` uses the program's own (`Program::prefix`).
    pub prefix: Option<String>,
    /// The part, clock and setting (`[hls]` of the spec, or [`Hls::default`]).
    pub hls: Hls,
}

/// The emitted sources.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HlsFiles {
    /// `<prefix>.h`, `<prefix>.cpp`, `tb_<prefix>.cpp`, `run_hls.tcl`, `<prefix>_estimate.txt`
    /// as `(name, text)`.
    pub files: Vec<(String, String)>,
}

impl HlsFiles {
    /// The text of file `name`.
    pub fn get(&self, name: &str) -> Option<&str> {
        self.files
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t.as_str())
    }
}

/// Emit `p` (quantized) as HLS C++ with its testbench, script and estimate. Fails only on a
/// program the back end cannot express: an internal error.
pub fn write(p: &Program, opts: &Options) -> Result<HlsFiles> {
    let w = writer::Writer::new(p, opts)?;
    let pf = w.b.pf.clone();
    let (h, s, tb) = (
        format!("{pf}.h"),
        format!("{pf}.cpp"),
        format!("tb_{pf}.cpp"),
    );
    let header = w.header(&h)?;
    let source = w.source(&h, &s)?;
    let testbench = bench::testbench(&w, &h, &tb);
    let tcl = bench::tcl(&w, &s, &tb);
    let report = estimate::estimate(p, &w.b.lir, &w.b.names.arrays, &opts.hls).report();
    Ok(HlsFiles {
        files: vec![
            (h, header),
            (s, source),
            (tb, testbench),
            ("run_hls.tcl".to_string(), tcl),
            (format!("{pf}_estimate.txt"), report),
        ],
    })
}

/// The estimate of both settings for `p` at the part and clock of `hls`.
pub fn estimate(p: &Program, hls: &Hls) -> Result<estimate::Estimate> {
    let w = writer::Writer::new(
        p,
        &Options {
            prefix: None,
            hls: hls.clone(),
        },
    )?;
    Ok(estimate::estimate(p, &w.b.lir, &w.b.names.arrays, hls))
}

/// The whole folder: [`write`] and the two vector files the testbench replays (`vectors`:
/// random records, `trace`: a trace from the reset).
pub fn folder(
    p: &Program,
    opts: &Options,
    vectors: &Vectors,
    trace: &Vectors,
) -> Result<Vec<(String, String)>> {
    let mut files = write(p, opts)?.files;
    let bad = |what: &str| {
        crate::error::Diagnostic::internal(format!(
            "HLS back end: the {what} vectors are of the wrong kind"
        ))
    };
    if vectors.kind != Kind::Random {
        return Err(bad("random"));
    }
    if trace.kind != Kind::Trace {
        return Err(bad("trace"));
    }
    files.push((
        crate::vectors::harness::names(p, Kind::Random).data,
        vectors.to_text(p),
    ));
    files.push((
        crate::vectors::harness::names(p, Kind::Trace).data,
        trace.to_text(p),
    ));
    Ok(files)
}
