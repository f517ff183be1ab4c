//! The `pmsmc` command line: `check`, `compile` and `vectors`.
//!
//! Exit codes: 0 success, 2 bad input (spec or tables), 1 any other failure.

use clap::{Parser, Subcommand, ValueEnum};
use pmsmc::error::Diagnostic;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "pmsmc",
    version,
    about = "Compile a PMSM behavior model and a controller spec into fixed-point controllers"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Check a spec and its tables; print the grid, ranges, formats, table bytes and error bounds.
    Check {
        /// The controller spec (pmsmc.toml).
        spec: PathBuf,
    },
    /// Compile a spec to C, Rust or HLS C++ source.
    Compile {
        spec: PathBuf,
        /// The back end.
        #[arg(long, value_enum)]
        target: Target,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// The arithmetic of the emitted step: the fixed-point controller, or the same
        /// program in single-precision float (C only; for parts with an FPU, and as a
        /// baseline).
        #[arg(long, value_enum, default_value = "fixed")]
        numeric: Numeric,
    },
    /// Write golden vectors (raw inputs and states with the expected outputs and next states)
    /// and portable C harnesses that check the `--target c` output against them.
    Vectors {
        spec: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Number of records (steps).
        #[arg(long, default_value_t = 1000)]
        count: usize,
        /// A closed-loop trace from the reset against the plant of the FEA data, instead of
        /// independent random steps.
        #[arg(long)]
        trace: bool,
    },
}

/// The seed of the random golden vectors (`pmsmc vectors`, the HLS testbench).
const VECTOR_SEED: u64 = 0x0070_6d73_6d63;
/// Records of the HLS testbench: random vectors and closed-loop trace steps.
const HLS_VECTORS: usize = 10_000;
const HLS_TRACE: usize = 5_000;
/// The most records `pmsmc vectors` writes.
const MAX_VECTORS: usize = 10_000_000;

#[derive(Clone, Copy, ValueEnum)]
enum Target {
    C,
    Rust,
    /// HLS C++ for Vitis HLS, with its testbench, vectors, script and estimate.
    Hls,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Numeric {
    Fixed,
    F32,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

fn run(cli: Cli) -> Result<(), Diagnostic> {
    match cli.cmd {
        Cmd::Check { spec } => {
            let t0 = Instant::now();
            let c = pmsmc::compile(&spec)?;
            let dt = t0.elapsed();
            print!("{}", pmsmc::report::check_summary(&c));
            println!("         compiled in {:.1} ms", dt.as_secs_f64() * 1e3);
            Ok(())
        }
        Cmd::Compile {
            spec,
            target,
            out,
            numeric,
        } => {
            let t0 = Instant::now();
            if numeric == Numeric::F32 && !matches!(target, Target::C) {
                return Err(Diagnostic::input(
                    "--numeric f32 is a C output; for Rust and HLS use the fixed-point step (or f32 arithmetic of your own)",
                ));
            }
            let c = pmsmc::compile(&spec)?;
            for n in &c.notes {
                eprintln!("{n}");
            }
            let files: Vec<(String, String)> = match target {
                Target::C => {
                    let f = match numeric {
                        Numeric::Fixed => pmsmc::back::c::write(&c.program, &Default::default())?,
                        Numeric::F32 => pmsmc::back::cf32::write(&c.program, &Default::default())?,
                    };
                    vec![(f.header_name, f.header), (f.source_name, f.source)]
                }
                Target::Rust => {
                    let src = pmsmc::back::rust::source(&c.program, &Default::default())?;
                    vec![(format!("{}.rs", c.program.prefix), src)]
                }
                Target::Hls => {
                    let p = &c.program;
                    let opts = pmsmc::back::hls::Options {
                        prefix: None,
                        hls: c.spec.hls.clone().unwrap_or_default(),
                    };
                    let v = pmsmc::vectors::random(p, HLS_VECTORS, true, VECTOR_SEED);
                    let t = pmsmc::vectors::closed_loop(&c, p, HLS_TRACE)?;
                    pmsmc::back::hls::folder(p, &opts, &v, &t)?
                }
            };
            write_all(&out, &files)?;
            for (name, _) in &files {
                println!("wrote {}", out.join(name).display());
            }
            println!("compiled in {:.1} ms", t0.elapsed().as_secs_f64() * 1e3);
            Ok(())
        }
        Cmd::Vectors {
            spec,
            out,
            count,
            trace,
        } => {
            let t0 = Instant::now();
            if count == 0 || count > MAX_VECTORS {
                return Err(Diagnostic::input(format!(
                    "--count {count}: expected a number of records from 1 to {MAX_VECTORS}"
                ))
                .field("--count"));
            }
            let c = pmsmc::compile(&spec)?;
            for n in &c.notes {
                eprintln!("{n}");
            }
            let p = &c.program;
            let v = if trace {
                pmsmc::vectors::closed_loop(&c, p, count)?
            } else {
                pmsmc::vectors::random(p, count, true, VECTOR_SEED)
            };
            let files = pmsmc::vectors::harness::files(p, &v)?;
            write_all(&out, &files)?;
            for (name, _) in &files {
                println!("wrote {}", out.join(name).display());
            }
            println!(
                "{} {} records in {:.1} ms; check the C of `pmsmc compile {} --target c --out {}` with {}_check_file.c (host) or {}_check_embedded.c (board)",
                count,
                if trace { "trace" } else { "random" },
                t0.elapsed().as_secs_f64() * 1e3,
                spec.display(),
                out.display(),
                p.prefix,
                p.prefix
            );
            Ok(())
        }
    }
}

/// Write every file to a unique temporary name first, then rename them all
/// ([`pmsmc::output::write_all`]): an error leaves no half-written output and no temporary.
fn write_all(dir: &Path, files: &[(String, String)]) -> Result<(), Diagnostic> {
    let files: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|(n, t)| (n.clone(), t.as_bytes().to_vec()))
        .collect();
    pmsmc::output::write_all(dir, &files, false).map(|_| ())
}
