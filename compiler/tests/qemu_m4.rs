//! The emitted C on real Cortex-M cores (QEMU system emulation), bit for bit against the
//! interpreter.
//!
//! The PM270L8 example is emitted as C and cross-compiled with `arm-none-eabi-gcc -O2` under
//! the strict warning set, together with the bare-metal harness in `targets/cortex-m4/`
//! (start-up, semihosting, the line protocol of `targets/host/harness.c` with the commands
//! compiled in as a generated `vectors.h`). The firmware runs under `qemu-system-arm` with
//! semihosting, writes one answer line per command to QEMU's stdout and exits through
//! semihosting; every output and every next state must equal the interpreter's.
//!
//! Boards: `mps2-an386` (Cortex-M4, the example's own `cortex-m4` profile) and `microbit`
//! (nRF51, Cortex-M0, 256 KB flash / 16 KB RAM, the example with `profile = "cortex-m0"`).
//! Each runs ~2,000 random vectors (range corners and raw inputs outside the declared ranges
//! included; states anywhere in their declared ranges, and the reset state) and a 500-step
//! sequence from reset with smooth inputs and no state overrides, which exercises the state
//! path.
//!
//! Without `arm-none-eabi-gcc` or `qemu-system-arm` on PATH the tests print a notice and pass,
//! unless `CI` or `PMSMC_REQUIRE_QEMU` is set (scripts/test.sh sets the latter).

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use pmsmc::back::c::{self, CFiles, Options};
use pmsmc::interp::Interpreter;
use pmsmc::ir::{binary_angle, AxisKind, Program, Ty};

const GCC: &str = "arm-none-eabi-gcc";
const QEMU: &str = "qemu-system-arm";
/// The warning set of the host C tests (c_backend.rs), plus the cross flags below.
const STRICT: &[&str] = &[
    "-std=c99",
    "-O2",
    "-Wall",
    "-Wextra",
    "-Wconversion",
    "-Wsign-conversion",
    "-Werror",
    "-pedantic",
];
const RANDOM_VECTORS: usize = 2_000;
const SEQUENCE_STEPS: usize = 500;
const QEMU_TIMEOUT: Duration = Duration::from_secs(120);

/// One QEMU board and how to build for it.
struct Board {
    tag: &'static str,
    machine: &'static str,
    /// Compiler flags selecting the core.
    cpu: &'static [&'static str],
    /// The board's linker script, relative to `targets/`.
    linker_script: &'static str,
    /// Seed of the vectors.
    seed: u64,
}

const M4: Board = Board {
    tag: "m4",
    machine: "mps2-an386",
    // The emitted code has no floating point: soft-float needs no FPU set-up.
    cpu: &["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft"],
    linker_script: "cortex-m4/mps2-an386.ld",
    seed: 0x4D34,
};

const M0: Board = Board {
    tag: "m0",
    machine: "microbit",
    cpu: &["-mcpu=cortex-m0", "-mthumb"],
    linker_script: "cortex-m0/microbit.ld",
    seed: 0x4D30,
};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn on_path(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

/// True when the cross tools are there; false (after a notice) when they may be missing;
/// a panic when they must be there.
fn tools_available(what: &str) -> bool {
    let missing: Vec<&str> = [GCC, QEMU].into_iter().filter(|t| !on_path(t)).collect();
    if missing.is_empty() {
        return true;
    }
    let required =
        std::env::var_os("CI").is_some() || std::env::var_os("PMSMC_REQUIRE_QEMU").is_some();
    assert!(
        !required,
        "{} not found, but the QEMU run is required here (CI or PMSMC_REQUIRE_QEMU is set); \
         install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm",
        missing.join(" and ")
    );
    eprintln!(
        "{} not found: the QEMU run {what} is SKIPPED (apt-get install gcc-arm-none-eabi \
         libnewlib-arm-none-eabi qemu-system-arm)",
        missing.join(" and ")
    );
    false
}

/// splitmix64: deterministic vectors.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    /// Uniform in `[lo, hi]`.
    fn between(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % ((hi - lo) as u64 + 1)) as i64
    }
    fn choose(&mut self, v: &[i64]) -> i64 {
        v[self.below(v.len())]
    }
    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A raw value of a fixed-point node with declared range `[lo, hi]`: mostly uniform in the
/// range, often a corner; with `outside`, also just outside the range, the format's extremes
/// and uniform over the whole format.
fn fixed_raw(p: &Program, node: usize, lo: f64, hi: f64, outside: bool, r: &mut Rng) -> i64 {
    let f = p.fmt(node);
    let (l, h) = (f.quantize(lo), f.quantize(hi));
    let zero = f.quantize(0.0).clamp(l, h);
    match r.below(20) {
        0..=2 => r.choose(&[l, h, zero, (l + 1).min(h), (h - 1).max(l)]),
        3 if outside => r.choose(&[
            f.min_raw(),
            f.max_raw(),
            (l - 1).max(f.min_raw()),
            (h + 1).min(f.max_raw()),
        ]),
        4 | 5 if outside => r.between(f.min_raw(), f.max_raw()),
        _ => r.between(l, h),
    }
}

/// Binary angles worth hitting: the wrap, the half turn, and every node of every angle axis
/// (offset included) and its neighbours.
fn special_angles(p: &Program) -> Vec<i64> {
    let turn = 1i64 << 32;
    let mut v = vec![0, 1, turn - 1, turn / 2, turn / 4, 3 * turn / 4];
    for a in &p.axes {
        if let AxisKind::Angle { offset } = a.kind {
            let off = binary_angle(offset) as i64;
            for k in 0..a.len as i64 {
                let node = (off + k * turn / a.len as i64) % turn;
                v.extend([node, (node + 1) % turn, (node + turn - 1) % turn]);
            }
        }
    }
    v
}

/// The commands for the firmware (as C initializer text) and the answers the interpreter
/// gives to them, line by line in the harness's format.
#[derive(Default)]
struct Script {
    c_values: String,
    count: usize,
    expect: Vec<String>,
}

impl Script {
    fn word(&mut self, w: &str) {
        self.c_values.push_str(if self.count.is_multiple_of(16) {
            "\n    "
        } else {
            " "
        });
        self.c_values.push_str(w);
        self.c_values.push(',');
        self.count += 1;
    }
    fn values(&mut self, p: &Program, ports: &[Ty], raw: &[i64]) {
        assert_eq!(ports.len(), raw.len());
        for (ty, &v) in ports.iter().zip(raw) {
            // Every field is 32 bits at most; an angle goes in as the int32_t of its bits.
            let word = match ty {
                Ty::Angle => u32::try_from(v).expect("an angle is a u32") as i32,
                _ => i32::try_from(v)
                    .unwrap_or_else(|_| panic!("{}: raw value {v} does not fit 32 bits", p.prefix)),
            };
            self.word(&word.to_string());
        }
    }
    fn answer(&mut self, tag: char, outs: &[i64], state: &[i64]) {
        let mut line = tag.to_string();
        for v in outs.iter().chain(state) {
            write!(line, " {v}").unwrap();
        }
        self.expect.push(line);
    }
}

/// `RANDOM_VECTORS` random steps (each from a random in-range state, the state carried over
/// from the previous step or the reset state), then `SEQUENCE_STEPS` steps from reset with
/// smooth inputs: speed levels, the angle integrated from the speed, the other inputs as
/// levels with a sixth-harmonic ripple.
fn script(p: &Program, ts: f64, seed: u64) -> Script {
    let mut r = Rng(seed);
    let mut it = Interpreter::new(p);
    let in_ty: Vec<Ty> = p.inputs.iter().map(|port| port.ty).collect();
    let st_ty = vec![Ty::Fixed; p.states.len()];
    let special = special_angles(p);
    let mut s = Script::default();

    let mut state = it.reset_state();
    s.word("'r'");
    s.answer('r', &[], &state);
    for _ in 0..RANDOM_VECTORS {
        match r.below(16) {
            0 => {
                state = it.reset_state();
                s.word("'r'");
                s.answer('r', &[], &state);
            }
            1..=8 => {
                state = p
                    .states
                    .iter()
                    .map(|st| fixed_raw(p, st.node, st.lo, st.hi, false, &mut r))
                    .collect();
                s.word("'s'");
                s.values(p, &st_ty, &state);
            }
            _ => {}
        }
        let inputs: Vec<i64> = p
            .inputs
            .iter()
            .map(|port| match port.ty {
                Ty::Angle if r.below(6) == 0 => r.choose(&special),
                Ty::Angle => (r.next() >> 32) as i64,
                _ => fixed_raw(p, port.node, port.lo, port.hi, true, &mut r),
            })
            .collect();
        s.word("'i'");
        s.values(p, &in_ty, &inputs);
        let out = it.step(&mut state, &inputs);
        s.answer('o', &out, &state);
    }

    state = it.reset_state();
    s.word("'r'");
    s.answer('r', &[], &state);
    let mut theta = r.unit() * TAU;
    let mut level: Vec<f64> = vec![0.0; p.inputs.len()];
    let phase: Vec<f64> = (0..p.inputs.len()).map(|_| r.unit() * TAU).collect();
    let speed = p.inputs.iter().position(|port| port.unit == "rad/s");
    for k in 0..SEQUENCE_STEPS {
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
        s.word("'i'");
        s.values(p, &in_ty, &inputs);
        let out = it.step(&mut state, &inputs);
        s.answer('o', &out, &state);
    }
    s.expect
        .push(format!("e {}", RANDOM_VECTORS + SEQUENCE_STEPS));
    s
}

fn run_ok(cmd: &mut Command, what: &str) -> String {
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

/// Write the emitted files and the vectors, cross-compile the firmware. Returns the ELF.
fn build(files: &CFiles, s: &Script, board: &Board, dir: &Path) -> PathBuf {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(&files.header_name), &files.header).unwrap();
    std::fs::write(dir.join(&files.source_name), &files.source).unwrap();
    let vectors = format!(
        "/* Generated by compiler/tests/qemu_m4.rs: the command stream of\n   \
         targets/cortex-m4/harness_semihost.c. */\n\
         static const int32_t pmsmc_script[{}] = {{{}\n}};\n",
        s.count, s.c_values
    );
    std::fs::write(dir.join("vectors.h"), vectors).unwrap();
    let prefix = files.header_name.trim_end_matches(".h");
    let targets = root().join("targets");
    let fw = targets.join("cortex-m4");
    let elf = dir.join("firmware.elf");
    let mut cc = Command::new(GCC);
    cc.args(STRICT)
        .args(board.cpu)
        .args(["-nostartfiles", "--specs=nano.specs"])
        .arg(format!("-DPMSMC_PREFIX={prefix}"))
        .arg(format!("-DPMSMC_PREFIX_UC={}", prefix.to_ascii_uppercase()))
        .arg(format!("-DPMSMC_HEADER=\"{}\"", files.header_name))
        .arg("-I")
        .arg(dir)
        .arg("-I")
        .arg(&fw)
        .arg("-L")
        .arg(&fw)
        .arg("-T")
        .arg(targets.join(board.linker_script))
        .arg(fw.join("harness_semihost.c"))
        .arg(fw.join("startup.c"))
        .arg(dir.join(&files.source_name))
        .arg("-o")
        .arg(&elf);
    run_ok(&mut cc, &format!("{GCC} for {}", board.machine));
    if let Ok(out) = Command::new("arm-none-eabi-size").arg(&elf).output() {
        eprint!(
            "{} ({}):\n{}",
            board.machine,
            board.tag,
            String::from_utf8_lossy(&out.stdout)
        );
    }
    elf
}

/// Run the firmware under QEMU (bounded by `QEMU_TIMEOUT`), return its stdout.
fn run_qemu(board: &Board, elf: &Path, dir: &Path) -> String {
    let out_path = dir.join("qemu.stdout");
    let err_path = dir.join("qemu.stderr");
    let start = Instant::now();
    let mut child = Command::new(QEMU)
        .args(["-M", board.machine])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-nographic", "-monitor", "none", "-serial", "none"])
        .arg("-kernel")
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {QEMU}: {e}"));
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "{}: QEMU did not finish within {QEMU_TIMEOUT:?}; output so far in {}",
                board.machine,
                out_path.display()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    eprintln!("{}: QEMU ran {:?}", board.machine, start.elapsed());
    let stdout = std::fs::read_to_string(&out_path).unwrap();
    let stderr = std::fs::read_to_string(&err_path).unwrap();
    let tail: String = {
        let lines: Vec<&str> = stdout.lines().collect();
        lines[lines.len().saturating_sub(3)..].join("\n")
    };
    assert!(
        status.success(),
        "{}: the firmware failed ({status}); last lines:\n{tail}\nQEMU stderr:\n{stderr}",
        board.machine
    );
    stdout
}

fn compare(got: &str, expect: &[String], what: &str) {
    let got: Vec<&str> = got.lines().collect();
    for (k, (g, e)) in got.iter().zip(expect).enumerate() {
        assert_eq!(
            *g,
            e.as_str(),
            "{what}: answer {k} differs (firmware, then interpreter)"
        );
    }
    assert_eq!(got.len(), expect.len(), "{what}: number of answers");
}

fn check_on(board: &Board, compiled: &pmsmc::Compiled) {
    let p = &compiled.program;
    let files = c::write(p, &Options::default()).expect("the C back end accepts the program");
    let s = script(p, compiled.spec.ts, board.seed);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("qemu_{}", board.tag));
    let elf = build(&files, &s, board, &dir);
    let got = run_qemu(board, &elf, &dir);
    compare(
        &got,
        &s.expect,
        &format!("{} on {}", p.prefix, board.machine),
    );
}

fn example_spec() -> PathBuf {
    root().join("examples/pm270l8/pmsmc.toml")
}

#[test]
fn pm270l8_on_cortex_m4_mps2_an386() {
    if !tools_available("on the Cortex-M4 (mps2-an386)") {
        return;
    }
    let c = pmsmc::compile(&example_spec()).unwrap_or_else(|e| panic!("{e}"));
    check_on(&M4, &c);
}

/// The example with `profile = "cortex-m0"`, its tables in the microbit's flash.
#[test]
fn pm270l8_on_cortex_m0_microbit() {
    if !tools_available("on the Cortex-M0 (microbit)") {
        return;
    }
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("qemu_m0_spec");
    std::fs::create_dir_all(&dir).unwrap();
    let data = root().join("examples/pm270l8/data/psidq_theta.csv");
    let text = std::fs::read_to_string(example_spec()).unwrap();
    let mut edited = 0;
    let text: String = text
        .lines()
        .map(|l| {
            let key = l.split('=').next().unwrap_or("").trim();
            match key {
                "profile" => {
                    edited += 1;
                    "profile = \"cortex-m0\"".to_string()
                }
                "file" if l.contains("psidq_theta.csv") => {
                    edited += 1;
                    format!("file = {:?}", data.display().to_string())
                }
                _ => l.to_string(),
            }
        })
        .map(|l| l + "\n")
        .collect();
    assert_eq!(
        edited, 2,
        "the example spec has one profile line and one table file line"
    );
    let spec = dir.join("pmsmc.toml");
    std::fs::write(&spec, text).unwrap();
    let c = pmsmc::compile(&spec).unwrap_or_else(|e| panic!("{e}"));
    check_on(&M0, &c);
}
