//! The `pmsmc` command line: `check`, `compile`, `simulate`, `vectors` and `ir`.
//!
//! Exit codes: 0 success, 2 bad input (spec or tables), 1 any other failure.

mod plot;
mod progress;

use clap::{Parser, Subcommand, ValueEnum};
use pmsmc::error::Diagnostic;
use pmsmc_sim::emit;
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
        /// Also write the tables, their errors and bytes, and every result's bound as JSON.
        #[arg(long)]
        report: Option<PathBuf>,
        /// The synthesis report of `scripts/fpga.sh` (target/fpga/<spec folder>/fpga.txt): print its figures beside the HLS estimate, with how far apart they are.
        #[arg(long)]
        synthesis: Option<PathBuf>,
    },
    /// Compile a spec to C, Rust, HLS C++ or Verilog source.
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
    /// Run closed-loop scenarios on the independent plant: the compiled program
    /// (interpreter) and the f64 controller, each against its own plant, with their
    /// baselines. Writes SVG plots, metrics.json and summary.md into --out.
    Simulate(SimulateArgs),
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
    /// Print a program in the IR's text form (docs/ir-text.md): the quantized program of a
    /// spec, or a .pmir file read and quantized (unless it is quantized already).
    Ir {
        /// The controller spec (pmsmc.toml), or a program in text form (.pmir; a file
        /// test's `test` lines are skipped).
        input: PathBuf,
        /// Write the text to this file instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
        /// The program before quantize, as the builder made it (or as the .pmir file has it).
        #[arg(long)]
        before_quantize: bool,
    },
}

#[derive(clap::Args)]
struct SimulateArgs {
    spec: PathBuf,
    /// Which scenario.
    #[arg(long, value_enum)]
    scenario: ScenarioArg,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// The plant's computation delay in samples, instead of the spec's
    /// sampling.delay_samples (to measure a controller against a delay it does not know).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=4))]
    plant_delay: Option<u32>,
    /// The inverter's dead time, s, instead of 1e-6 (0: no dead time).
    #[arg(long)]
    dead_time_s: Option<f64>,
    /// Exact current and angle readings (no ADC quantization, noise or encoder).
    #[arg(long)]
    ideal_sensors: bool,
    /// Also write every run's time series as CSV (one file per run).
    #[arg(long)]
    traces: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ScenarioArg {
    Ripple,
    Harmonics,
    Step,
    Mismatch,
    Startup,
    All,
}

#[derive(Clone, Copy, ValueEnum)]
enum Target {
    C,
    Rust,
    /// HLS C++ for Vitis HLS, with its testbench, vectors, script and estimate.
    Hls,
    /// Verilog-2005 RTL (area and throughput modules), with a Verilator testbench, vectors and the schedule.
    Verilog,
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
        Cmd::Check {
            spec,
            report,
            synthesis,
        } => {
            let t0 = Instant::now();
            let c = compile(&spec)?;
            let dt = t0.elapsed();
            print!("{}", pmsmc::report::check_summary(&c));
            if let Some(path) = synthesis {
                let bad = |m: String| Diagnostic::input(m).field("--synthesis");
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    bad(format!(
                        "--synthesis {}: cannot read it: {e}",
                        path.display()
                    ))
                })?;
                let h = c.spec.hls.clone().unwrap_or_default();
                let name = path.display().to_string();
                let cmp = pmsmc::report::synthesis_comparison(&c.program, &h, &name, &text)
                    .map_err(|m| bad(format!("--synthesis {m}")))?;
                print!("{cmp}");
            }
            println!("         compiled in {:.1} ms", dt.as_secs_f64() * 1e3);
            if let Some(path) = report {
                if path.is_dir() {
                    return Err(Diagnostic::input(format!(
                        "--report {}: is a folder; expected the name of the JSON file to write",
                        path.display()
                    ))
                    .field("--report"));
                }
                let name = path
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .ok_or_else(|| {
                        Diagnostic::input(format!(
                            "--report {}: expected a file name",
                            path.display()
                        ))
                        .field("--report")
                    })?;
                let dir = path
                    .parent()
                    .filter(|d| !d.as_os_str().is_empty())
                    .unwrap_or(Path::new("."));
                let text = serde_json::to_string_pretty(&pmsmc::report::check_json(&c))
                    .map_err(|e| Diagnostic::internal(format!("report: {e}")))?;
                write_all(dir, &[(name, text + "\n")])?;
                println!("wrote {}", path.display());
            }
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
                // refused before the compile; emit::files refuses it too
                return Err(Diagnostic::input(
                    "--numeric f32 is a C output; for Rust and HLS use the fixed-point step (or f32 arithmetic of your own)",
                ));
            }
            let bar = progress::Bar::new();
            let c = pmsmc::compile_reporting(&spec, |_| Ok(()), &bar)?;
            pmsmc::progress::Progress::event(
                &bar,
                pmsmc::progress::Event::Stage("printing the output"),
            );
            let target = match target {
                Target::C => emit::Target::C,
                Target::Rust => emit::Target::Rust,
                Target::Hls => emit::Target::Hls,
                Target::Verilog => emit::Target::Verilog,
            };
            let numeric = match numeric {
                Numeric::Fixed => emit::Numeric::Fixed,
                Numeric::F32 => emit::Numeric::F32,
            };
            let files = emit::files(&c, target, numeric);
            bar.finish();
            for n in &c.notes {
                eprintln!("{n}");
            }
            let files = files?;
            write_all(&out, &files)?;
            for (name, _) in &files {
                println!("wrote {}", out.join(name).display());
            }
            println!("compiled in {:.1} ms", t0.elapsed().as_secs_f64() * 1e3);
            Ok(())
        }
        Cmd::Simulate(a) => simulate(&a),
        Cmd::Ir {
            input,
            out,
            before_quantize,
        } => ir(&input, out.as_deref(), before_quantize),
        Cmd::Vectors {
            spec,
            out,
            count,
            trace,
        } => {
            let t0 = Instant::now();
            if count == 0 || count > emit::MAX_VECTORS {
                return Err(Diagnostic::input(format!(
                    "--count {count}: expected a number of records from 1 to {}",
                    emit::MAX_VECTORS
                ))
                .field("--count"));
            }
            let c = compile(&spec)?;
            for n in &c.notes {
                eprintln!("{n}");
            }
            let p = &c.program;
            let files = emit::vector_files(&c, count, trace)?;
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

/// Compile `spec`, its progress on stderr while it runs (`progress::Bar`: after a second,
/// on a terminal only; cleared when this returns).
fn compile(spec: &Path) -> Result<pmsmc::Compiled, Diagnostic> {
    let bar = progress::Bar::new();
    pmsmc::compile_reporting(spec, |_| Ok(()), &bar)
}

/// `pmsmc ir`: the program as text, on stdout or into `out`.
fn ir(input: &Path, out: Option<&Path>, before_quantize: bool) -> Result<(), Diagnostic> {
    let program = if input.extension().is_some_and(|e| e == "pmir") {
        let text = std::fs::read_to_string(input)
            .map_err(|e| Diagnostic::input(format!("cannot read the program: {e}")).file(input))?;
        let mut p = pmsmc::ir::text::parse(&skip_directives(&text)).map_err(|e| e.file(input))?;
        if !before_quantize && p.nodes.iter().any(|n| n.info.is_none()) {
            pmsmc::quantize::quantize(&mut p).map_err(|e| e.file(input))?;
        }
        p
    } else if before_quantize {
        pmsmc::build_program(input)?
    } else {
        let c = compile(input)?;
        for n in &c.notes {
            eprintln!("{n}");
        }
        c.program
    };
    let text = pmsmc::ir::text::print(&program);
    match out {
        None => print!("{text}"),
        Some(path) => {
            let name = path
                .file_name()
                .filter(|_| !path.is_dir())
                .map(|n| n.to_string_lossy().into_owned())
                .ok_or_else(|| {
                    Diagnostic::input(format!(
                        "--out {}: expected the name of the file to write",
                        path.display()
                    ))
                    .field("--out")
                })?;
            let dir = path
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            write_all(dir, &[(name, text)])?;
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// A file test's `test ...` lines at the top (compiler/tests/filetests) blanked, so the
/// parser's lines stay the file's.
fn skip_directives(text: &str) -> String {
    let mut head = true;
    text.lines()
        .map(|l| {
            let t = l.trim();
            head &= t.is_empty() || t.starts_with(';') || t.starts_with("test ");
            if head && t.starts_with("test ") {
                "\n".to_string()
            } else {
                format!("{l}\n")
            }
        })
        .collect()
}

fn simulate(a: &SimulateArgs) -> Result<(), Diagnostic> {
    use pmsmc_sim::scenario::{self, Scenario};
    let (spec, which, out) = (a.spec.as_path(), a.scenario, a.out.as_path());
    let t0 = Instant::now();
    let c = compile(spec)?;
    for n in &c.notes {
        eprintln!("{n}");
    }
    let mut bench = scenario::Bench::new(&c)?;
    if let Some(d) = a.plant_delay {
        bench.plant.delay_samples = d as usize;
    }
    if let Some(t) = a.dead_time_s {
        if !(t.is_finite() && t >= 0.0 && t < c.spec.ts) {
            return Err(Diagnostic::input(format!(
                "--dead-time-s must be at least 0 and shorter than the sampling period ({} s), got {t}",
                c.spec.ts
            )));
        }
        bench.plant.inverter.dead_time = t;
    }
    if a.ideal_sensors {
        bench.plant.sensors = pmsmc_sim::plant::SensorParams::ideal();
    }
    let opts = scenario::Options::default();
    let list: Vec<Scenario> = match which {
        ScenarioArg::Ripple => vec![Scenario::Ripple],
        ScenarioArg::Harmonics => vec![Scenario::Harmonics],
        ScenarioArg::Step => vec![Scenario::Step],
        ScenarioArg::Mismatch => vec![Scenario::Mismatch],
        ScenarioArg::Startup => vec![Scenario::Startup],
        ScenarioArg::All => Scenario::ALL.to_vec(),
    };
    let compiled_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let about = scenario::describe(&bench);
    println!(
        "compiled in {compiled_s:.1} s; the PI's tuning ran in {:.1} s\n{about}",
        t1.elapsed().as_secs_f64()
    );
    let mut outcomes = vec![];
    let mut command = format!(
        "pmsmc simulate {} --scenario {}",
        spec.display(),
        match which {
            ScenarioArg::Ripple => "ripple",
            ScenarioArg::Harmonics => "harmonics",
            ScenarioArg::Step => "step",
            ScenarioArg::Mismatch => "mismatch",
            ScenarioArg::Startup => "startup",
            ScenarioArg::All => "all",
        }
    );
    if let Some(d) = a.plant_delay {
        command += &format!(" --plant-delay {d}");
    }
    if let Some(t) = a.dead_time_s {
        command += &format!(" --dead-time-s {t}");
    }
    if a.ideal_sensors {
        command += " --ideal-sensors";
    }
    let mut summary = format!(
        "# Closed-loop scenarios\n\n`{command} --out DIR` writes this file as `DIR/summary.md`, every figure in `DIR/metrics.json` and the plots as SVG files.\n\nMeasured on the independent plant (`sim/src/plant`), not on the controller's own model. \
         \"fixed point\" is the compiled program run by the exact interpreter, \"f64\" the reference controller on the same stored tables, each against its own plant.\n\n{about}\n\n"
    );
    for s in list.iter().copied() {
        if which == ScenarioArg::All && s.needs_torque_controller() && !c.spec.emit.torque_ripple {
            eprintln!(
                "skipped {}: the spec does not emit the torque-ripple controller",
                s.name()
            );
            continue;
        }
        let t = Instant::now();
        let o = scenario::run(&bench, s, &opts, a.traces)?;
        println!("\n{}", o.table);
        println!("({} in {:.1} s)", s.name(), t.elapsed().as_secs_f64());
        summary += &format!("## {}\n\n{}\n", s.name(), o.table);
        outcomes.push(o);
    }
    if list
        .iter()
        .any(|s| matches!(s, Scenario::Harmonics | Scenario::Step | Scenario::Mismatch))
    {
        summary = summary.replacen(
            "\n## ",
            &format!(
                "\n## The conventional PI baseline\n\n{}\n## ",
                scenario::baseline_section(&bench, &opts)
            ),
            1,
        );
    }
    let goals = scenario::goals::table(&outcomes);
    if !goals.is_empty() {
        println!("\nagainst the scenario goals:\n\n{goals}");
        summary = summary.replacen(
            "\n## ",
            &format!("\n## Against the scenario goals\n\n{goals}\n## "),
            1,
        );
    }
    let mut files: Vec<(String, String)> = vec![
        (
            "metrics.json".into(),
            scenario::metrics_file(&bench, &opts, &outcomes),
        ),
        ("summary.md".into(), summary),
    ];
    for o in &outcomes {
        for (name, fig) in &o.plots {
            files.push((name.clone(), plot::svg(fig)?));
        }
        files.extend(o.traces.iter().cloned());
    }
    write_all(out, &files)?;
    println!(
        "wrote {} files into {} (metrics.json, summary.md, {} plots, {} traces) in {:.1} s",
        files.len(),
        out.display(),
        outcomes.iter().map(|o| o.plots.len()).sum::<usize>(),
        outcomes.iter().map(|o| o.traces.len()).sum::<usize>(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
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
