//! Test support shared by the compiler's integration tests: paths, tools that a test needs
//! (and when it may skip without them), a deterministic generator, raw test vectors, the
//! example spec with edits, the command script of the C harnesses and the host harness build
//! ([`c_harness`]), the programs of `compiler/tests/in` ([`pmir`]) and the snapshot
//! compare-or-bless function ([`snapshot`]).
//!
//! The C harnesses `targets/host/harness.c` (commands on stdin) and
//! `targets/cortex-m4/harness_semihost.c` (commands compiled in as `int32_t` words) speak one
//! protocol: `r` resets the state and answers `r` and the state fields; `s v..` sets the
//! state fields; `i v..` steps with these raw inputs and answers `o`, the outputs and the new
//! state. [`Script`] records such commands together with the interpreter's answers.
//!
//! Each test suite imports what it uses (`use pmsmc_testkit as common;`).

pub mod c_harness;
pub mod pmir;
pub mod snapshot;

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use pmsmc::back::c::CFiles;
use pmsmc::interp::Interpreter;
use pmsmc::ir::{binary_angle, Program, Ty};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The bundled example's spec.
pub fn example_spec() -> PathBuf {
    root().join("examples/pm270l8/pmsmc.toml")
}

/// The example spec with whole-line edits (`(key, new line)` replaces the line of `key`), in
/// a temporary folder, its table path made absolute; compiled.
pub fn example_variant(tag: &str, edits: &[(&str, &str)]) -> pmsmc::Compiled {
    let dir = std::env::temp_dir().join(format!("pmsmc-cvariant-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let data = root().join("examples/pm270l8/data/psidq_theta.csv");
    let text = std::fs::read_to_string(example_spec()).unwrap();
    let relative = "\"data/psidq_theta.csv\"";
    assert!(
        text.contains(relative),
        "the example spec names its table as {relative}"
    );
    let mut text = text.replace(relative, &format!("{:?}", data.display().to_string()));
    for (key, line) in edits {
        text = edit_line(&text, key, line);
    }
    let spec = dir.join("pmsmc.toml");
    std::fs::write(&spec, text).unwrap();
    pmsmc::compile(&spec).unwrap_or_else(|e| panic!("variant {tag}: {e}"))
}

pub fn on_path(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

/// True when every one of `tools` is on PATH. Otherwise a panic when `CI` or `require_var`
/// is set (the run must happen here), else a notice that `run` is skipped, and false.
pub fn tools_available(tools: &[&str], require_var: &str, run: &str, install: &str) -> bool {
    let missing: Vec<&str> = tools.iter().copied().filter(|t| !on_path(t)).collect();
    if missing.is_empty() {
        return true;
    }
    let missing = missing.join(" and ");
    let required = std::env::var_os("CI").is_some() || std::env::var_os(require_var).is_some();
    assert!(
        !required,
        "{missing} not found, but {run} is required here (CI or {require_var} is set); \
         install: {install}"
    );
    eprintln!("{missing} not found: {run} is SKIPPED (install: {install})");
    false
}

/// The warning set every build of the emitted C passes (no optimization level).
pub const STRICT_C: &[&str] = &[
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wconversion",
    "-Wsign-conversion",
    "-Werror",
    "-pedantic",
];

/// Run `cmd`, panic with its output unless it succeeds; its stdout.
pub fn run(cmd: &mut Command, what: &str) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run: {e}"));
    assert!(
        out.status.success(),
        "{what} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Write the emitted files to `dir`, made afresh. Returns the harness's `-D` flags
/// (`PMSMC_PREFIX`, `PMSMC_PREFIX_UC`, `PMSMC_HEADER`).
pub fn write_c(files: &CFiles, dir: &Path) -> Vec<String> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(&files.header_name), &files.header).unwrap();
    std::fs::write(dir.join(&files.source_name), &files.source).unwrap();
    let prefix = files.header_name.trim_end_matches(".h");
    vec![
        format!("-DPMSMC_PREFIX={prefix}"),
        format!("-DPMSMC_PREFIX_UC={}", prefix.to_ascii_uppercase()),
        format!("-DPMSMC_HEADER=\"{}\"", files.header_name),
    ]
}

/// Compare a harness's answer lines with the interpreter's, line by line, then their count.
pub fn compare(got: &str, expect: &[String], what: &str, who: &str) {
    let got: Vec<&str> = got.lines().collect();
    for (k, (g, e)) in got.iter().zip(expect).enumerate() {
        assert_eq!(
            *g,
            e.as_str(),
            "{what}: answer {k} differs ({who}, then interpreter)"
        );
    }
    assert_eq!(got.len(), expect.len(), "{what}: number of answers");
}

// The generator and the raw-value distributions are the library's, so the vectors the tests
// run and those `pmsmc vectors` writes come from one place.
#[allow(unused_imports)]
pub use pmsmc::vectors::gen::{raw_angle, raw_fixed, raw_inputs, raw_state, special_angles, Rng};

/// One command of the harness protocol.
pub enum Cmd {
    Reset,
    State(Vec<i64>),
    Step(Vec<i64>),
}

/// Commands for a C harness and the interpreter's answers to them, in the harness's format.
pub struct Script<'p> {
    p: &'p Program,
    it: Interpreter<'p>,
    state: Vec<i64>,
    pub cmds: Vec<Cmd>,
    /// One line per `r` and `i` command.
    pub expect: Vec<String>,
    /// The number of `i` commands.
    pub steps: usize,
}

fn answer(tag: char, outs: &[i64], state: &[i64]) -> String {
    let mut line = tag.to_string();
    for v in outs.iter().chain(state) {
        line.push_str(&format!(" {v}"));
    }
    line
}

impl<'p> Script<'p> {
    /// A script that begins with a reset.
    pub fn new(p: &'p Program) -> Self {
        let it = Interpreter::new(p);
        let state = it.reset_state();
        let mut s = Script {
            p,
            it,
            state,
            cmds: vec![],
            expect: vec![],
            steps: 0,
        };
        s.reset();
        s
    }

    pub fn reset(&mut self) {
        self.state = self.it.reset_state();
        self.cmds.push(Cmd::Reset);
        self.expect.push(answer('r', &[], &self.state));
    }

    pub fn set_state(&mut self, state: Vec<i64>) {
        assert_eq!(state.len(), self.p.states.len());
        self.state = state.clone();
        self.cmds.push(Cmd::State(state));
    }

    pub fn step(&mut self, inputs: Vec<i64>) {
        assert_eq!(inputs.len(), self.p.inputs.len());
        let out = self.it.step(&mut self.state, &inputs);
        self.expect.push(answer('o', &out, &self.state));
        self.cmds.push(Cmd::Step(inputs));
        self.steps += 1;
    }

    /// `n` steps with raw inputs by [`raw_inputs`], each from the state carried over from
    /// the previous step, a random state (by [`raw_state`], `states_outside` as `outside`
    /// there, for one in eight of them) or the reset state.
    pub fn random(&mut self, n: usize, states_outside: bool, r: &mut Rng) {
        let special = special_angles(self.p);
        for _ in 0..n {
            match r.below(16) {
                0 => self.reset(),
                1..=8 => {
                    let outside = states_outside && r.below(8) == 0;
                    let state = raw_state(self.p, outside, r);
                    self.set_state(state);
                }
                _ => {}
            }
            let inputs = raw_inputs(self.p, &special, r);
            self.step(inputs);
        }
    }

    /// A reset, then `n` steps of sample time `ts` with smooth inputs and no state
    /// overrides: speed levels (the input in rad/s), the angle integrated from the speed,
    /// the other inputs as levels with a sixth-harmonic ripple.
    pub fn smooth(&mut self, ts: f64, n: usize, r: &mut Rng) {
        let p = self.p;
        self.reset();
        let mut theta = r.unit() * TAU;
        let mut level: Vec<f64> = vec![0.0; p.inputs.len()];
        let phase: Vec<f64> = (0..p.inputs.len()).map(|_| r.unit() * TAU).collect();
        let speed = p.inputs.iter().position(|port| port.unit == "rad/s");
        for k in 0..n {
            let w = speed.map_or(0.0, |i| level[i]);
            theta = (theta + w * ts).rem_euclid(TAU);
            let mut inputs = Vec::with_capacity(p.inputs.len());
            for (i, port) in p.inputs.iter().enumerate() {
                if port.ty == Ty::Angle {
                    inputs.push(binary_angle(theta) as i64);
                    continue;
                }
                // New levels at staggered times, and at step 0.
                if k == 0 || k % 100 == (37 * i) % 100 {
                    level[i] = port.lo + (port.hi - port.lo) * (0.1 + 0.8 * r.unit());
                }
                let ripple = if Some(i) == speed {
                    0.0
                } else {
                    0.03 * (port.hi - port.lo) * (6.0 * theta + phase[i]).sin()
                };
                let x = (level[i] + ripple).clamp(port.lo, port.hi);
                inputs.push(p.fmt(port.node).quantize(x));
            }
            self.step(inputs);
        }
    }

    /// The commands as lines for `targets/host/harness.c`.
    pub fn stdin_text(&self) -> String {
        let join = |v: &[i64]| v.iter().map(|x| format!(" {x}")).collect::<String>();
        self.cmds
            .iter()
            .map(|c| match c {
                Cmd::Reset => "r\n".to_string(),
                Cmd::State(v) => format!("s{}\n", join(v)),
                Cmd::Step(v) => format!("i{}\n", join(v)),
            })
            .collect()
    }

    /// The commands as the words of `pmsmc_script[]` for
    /// `targets/cortex-m4/harness_semihost.c`: their number and the C initializer text.
    /// Every field is 32 bits at most; an angle goes in as the `int32_t` of its bits.
    pub fn c_words(&self) -> (usize, String) {
        let mut words: Vec<String> = vec![];
        let word = |ty: Ty, v: i64| match ty {
            Ty::Angle => (u32::try_from(v).expect("an angle is a u32") as i32).to_string(),
            _ => i32::try_from(v)
                .unwrap_or_else(|_| panic!("{}: raw value {v} does not fit 32 bits", self.p.prefix))
                .to_string(),
        };
        for c in &self.cmds {
            match c {
                Cmd::Reset => words.push("'r'".into()),
                Cmd::State(v) => {
                    words.push("'s'".into());
                    words.extend(v.iter().map(|&x| word(Ty::Fixed, x)));
                }
                Cmd::Step(v) => {
                    words.push("'i'".into());
                    let tys = self.p.inputs.iter().map(|port| port.ty);
                    words.extend(tys.zip(v).map(|(ty, &x)| word(ty, x)));
                }
            }
        }
        let text = words
            .chunks(16)
            .map(|line| format!("\n    {},", line.join(", ")))
            .collect();
        (words.len(), text)
    }

    /// The answers of the semihosting harness: [`Script::expect`], then `e` and the number
    /// of steps.
    pub fn semihost_expect(&self) -> Vec<String> {
        let mut e = self.expect.clone();
        e.push(format!("e {}", self.steps));
        e
    }
}

/// `text` with the line of `key` replaced by `line` (which may be several lines); `key` is a
/// dotted key path (`ranges.torque_nm`) or a bare name (the first key of that name in the
/// text). The key is found through the spans the compiler's parser keeps
/// ([`pmsmc::spec::Spans`]).
pub fn edit_line(text: &str, key: &str, line: &str) -> String {
    let spans = pmsmc::spec::Spans::parse(text).expect("the text parses as TOML");
    let at = if key.contains('.') {
        spans.key_at(key)
    } else {
        spans
            .keys()
            .filter(|(k, _)| k.rsplit('.').next() == Some(key))
            .map(|(_, p)| p)
            .min()
    };
    let at = at
        .unwrap_or_else(|| panic!("no key {key} in the text"))
        .line;
    let mut out = String::new();
    for (k, l) in text.lines().enumerate() {
        out.push_str(if k + 1 == at { line } else { l });
        out.push('\n');
    }
    out
}
