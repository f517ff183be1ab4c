//! The compiled controller (run by the exact interpreter) against the float plant, at a
//! constant speed: the paper's torque-ripple experiment, with its baseline in the same run.
//!
//! `cargo run --release -p pmsmc --example closed_loop -- <spec> <rpm> <torque_nm>`
//!
//! 1. torque-ripple control with the spec as given, torque command `torque_nm`;
//! 2. baseline: the same spec with the current controller only, and a constant current
//!    command equal to the mean current of run 1 (what a drive without ripple control does);
//! 3. the baseline again with the other feed-forward form (flux-map vs inductance).
//!
//! Statistics over the last 0.1 s of 1 s: the plant's torque (mean, peak-to-peak), the
//! q-axis current command's peak-to-peak, and the RMS error of the plant current against
//! the command due at each sample. (The full simulator with plots is a later module.)

use pmsmc::sim::{mean, pp, program_for, rms, simulate, Run};
use pmsmc::spec::FeedForward;

fn report(name: &str, r: &Run) {
    let t = mean(&r.torque);
    println!(
        "{name:<34} torque {t:8.2} Nm  p-p {:7.2} Nm ({:5.2} %)  iq* p-p {:6.2} A  current error rms d {:.3} A, q {:.3} A",
        pp(&r.torque),
        100.0 * pp(&r.torque) / t.abs().max(1e-9),
        pp(&r.iq_ref),
        rms(&r.id_err),
        rms(&r.iq_err)
    );
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 4 {
        eprintln!("usage: closed_loop <spec> <rpm> <torque_nm>");
        std::process::exit(2);
    }
    let c = pmsmc::compile(a[1].as_ref()).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(e.exit_code())
    });
    let (rpm, torque): (f64, f64) = (a[2].parse().expect("rpm"), a[3].parse().expect("torque"));
    let n = (1.0 / c.spec.ts).round() as usize; // 1 s
    if !(c.spec.emit.torque_ripple && c.spec.emit.current) {
        eprintln!("this experiment needs a spec that emits both controllers");
        std::process::exit(2);
    }
    println!(
        "{} at {rpm} rpm, {torque} Nm command, Ts = {} us; statistics over the last 0.1 s of 1 s",
        c.spec.name,
        c.spec.ts * 1e6
    );
    let ripple = simulate(&c, &c.program, rpm, [torque, 0.0, 0.0], n);
    report("torque-ripple control", &ripple);
    let mut base = c.spec.clone();
    base.emit.torque_ripple = false;
    let cmd = [0.0, ripple.mean_id_ref, ripple.mean_iq_ref];
    let ff = base
        .current_controller
        .expect("current controller")
        .feedforward;
    let r = simulate(
        &c,
        &program_for(&c, &base).unwrap_or_else(|e| panic!("{e}")),
        rpm,
        cmd,
        n,
    );
    report(&format!("constant current, {ff:?} FF"), &r);
    let other = match ff {
        FeedForward::FluxMap => FeedForward::Inductance,
        FeedForward::Inductance => FeedForward::FluxMap,
    };
    if let Some(cc) = base.current_controller.as_mut() {
        cc.feedforward = other;
    }
    let r2 = simulate(
        &c,
        &program_for(&c, &base).unwrap_or_else(|e| panic!("{e}")),
        rpm,
        cmd,
        n,
    );
    report(&format!("constant current, {other:?} FF"), &r2);
    println!(
        "torque ripple p-p with ripple control / with constant current: {:.3}",
        pp(&ripple.torque) / pp(&r.torque)
    );
}
