//! The back ends and the golden vectors by name: what `pmsmc compile --target T` and
//! `pmsmc vectors` write, shared by the CLI and the Python package (`python/`), so both
//! write the same files for the same spec.
//!
//! Owns: the dispatch from a target to its back end ([`files`]), the vectors and the
//! closed-loop trace the HLS folder's testbench replays, and the golden-vector files
//! ([`vector_files`]). It lives here, not in the compiler, because the HLS folder and the
//! trace vectors need the closed loop of [`crate::drive::closed_loop`]. Must not: write
//! files (callers write what it returns through `pmsmc::output::write_all`), or choose
//! anything a back end chooses. A new back end is one arm of [`files`] and one name in
//! [`Target::ALL`].

use pmsmc::error::{Diagnostic, Result};
use pmsmc::Compiled;

/// The seed of the random golden vectors (`pmsmc vectors`, the HLS testbench).
pub const VECTOR_SEED: u64 = 0x0070_6d73_6d63;
/// Records of the HLS and Verilog testbenches: random vectors and closed-loop trace steps.
pub const HLS_VECTORS: usize = 10_000;
pub const HLS_TRACE: usize = 5_000;
/// The most records [`vector_files`] writes.
pub const MAX_VECTORS: usize = 10_000_000;

/// A back end.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// C99: `<prefix>.h`, `<prefix>.c`.
    C,
    /// Rust: `<prefix>.rs` (needs `pmsmc-runtime`).
    Rust,
    /// HLS C++ for Vitis HLS, with its testbench, vectors, script and estimate.
    Hls,
    /// Verilog RTL: the area and throughput modules, the Verilator testbench, vectors and
    /// the schedule.
    Verilog,
}

impl Target {
    /// Every target by its name, in the order help texts list them.
    pub const ALL: [Target; 4] = [Target::C, Target::Rust, Target::Hls, Target::Verilog];

    pub fn name(self) -> &'static str {
        match self {
            Target::C => "c",
            Target::Rust => "rust",
            Target::Hls => "hls",
            Target::Verilog => "verilog",
        }
    }

    /// The target named `name` (lower case, as the CLI spells it).
    pub fn from_name(name: &str) -> Result<Target> {
        Target::ALL
            .into_iter()
            .find(|t| t.name() == name)
            .ok_or_else(|| {
                Diagnostic::input(format!(
                    "unknown target {name:?}; expected one of {}",
                    names()
                ))
                .field("target")
            })
    }
}

/// The target names, comma separated.
fn names() -> String {
    Target::ALL.map(Target::name).join(", ")
}

/// The arithmetic of the emitted step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Numeric {
    /// The fixed-point controller.
    Fixed,
    /// The same program in single-precision float (C only: a baseline, or parts with an FPU).
    F32,
}

/// The files (name, text) of `c`'s program in `target`, in the order they are listed.
pub fn files(c: &Compiled, target: Target, numeric: Numeric) -> Result<Vec<(String, String)>> {
    if numeric == Numeric::F32 && target != Target::C {
        return Err(Diagnostic::input(
            "--numeric f32 is a C output; for Rust and HLS use the fixed-point step (or f32 arithmetic of your own)",
        )
        .field("numeric"));
    }
    let p = &c.program;
    Ok(match target {
        Target::C => {
            let f = match numeric {
                Numeric::Fixed => pmsmc::back::c::write(p, &Default::default())?,
                Numeric::F32 => pmsmc::back::cf32::write(p, &Default::default())?,
            };
            vec![(f.header_name, f.header), (f.source_name, f.source)]
        }
        Target::Rust => {
            let src = pmsmc::back::rust::source(p, &Default::default())?;
            vec![(format!("{}.rs", p.prefix), src)]
        }
        Target::Hls => {
            let opts = pmsmc::back::hls::Options {
                prefix: None,
                hls: c.spec.hls.clone().unwrap_or_default(),
            };
            let v = pmsmc::vectors::random(p, HLS_VECTORS, true, VECTOR_SEED);
            let t = crate::drive::closed_loop(c, p, HLS_TRACE)?;
            pmsmc::back::hls::folder(p, &opts, &v, &t)?
        }
        Target::Verilog => {
            let opts = pmsmc::back::verilog::Options {
                prefix: None,
                multipliers: c.spec.hls.as_ref().and_then(|h| h.multipliers_max),
            };
            let v = pmsmc::vectors::random(p, HLS_VECTORS, true, VECTOR_SEED);
            let t = crate::drive::closed_loop(c, p, HLS_TRACE)?;
            pmsmc::back::verilog::folder(p, &opts, &v, &t)?
        }
    })
}

/// The golden vectors of `pmsmc vectors` (the text file and the C harnesses): `count`
/// random records (seed [`VECTOR_SEED`]), or with `trace` a closed loop of `count` steps
/// from the reset ([`crate::drive::closed_loop`]).
pub fn vector_files(c: &Compiled, count: usize, trace: bool) -> Result<Vec<(String, String)>> {
    if count == 0 || count > MAX_VECTORS {
        return Err(Diagnostic::input(format!(
            "--count {count}: expected a number of records from 1 to {MAX_VECTORS}"
        ))
        .field("--count"));
    }
    let p = &c.program;
    let v = if trace {
        crate::drive::closed_loop(c, p, count)?
    } else {
        pmsmc::vectors::random(p, count, true, VECTOR_SEED)
    };
    pmsmc::vectors::harness::files(p, &v)
}
