//! The minimum-current reference (`torque_controller.current_reference = "mtpa"`) against
//! solves that share none of its code:
//! (a) the least current for the mean torque at 100 and 150 Nm: the compiler's exact solve
//!     and its tables (`pmsmc::controller::trajectory`, on the behavior model) against the
//!     f64 reference's own solve on the same model (`pmsmc_sim::reference::mtpa`, a search
//!     over the current angle) and a third search written here on the plant's bicubic
//!     splines of the FEA data (`pmsmc_sim::plant::FluxInterp`, no behavior model);
//! (b) every node of the least-current table against the reference's solve (the current
//!     magnitude on the constant-torque curve), and the torque envelope of `highspeed.toml`
//!     (a 560 V reference bus, to 6000 rpm) against the reference's bisection on feasibility;
//! (c) closed loop on the plant: at 150 Nm and 1000 rpm the plant's mean current magnitude
//!     against the plant's own least current; `highspeed.toml` at 800 V and 560 V up to
//!     6000 rpm commanded past the envelope: the torque reached against the reference's
//!     envelope, the saturation flag, and the voltage within the measured bus's limit.

use pmsmc::controller::trajectory;
use pmsmc::ir::Op;
use pmsmc_sim::drive::{drive, drive_on_bus, output};
use pmsmc_sim::plant::FluxInterp;
use pmsmc_sim::reference::mtpa::{Limits, Solve};
use std::f64::consts::TAU;

fn example(name: &str) -> pmsmc::Compiled {
    let spec = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/pm270l8")
        .join(name);
    pmsmc::compile(&spec).unwrap_or_else(|e| panic!("{e}"))
}

/// The mean torque of the plant's FEA splines at a constant current: 72 angles over the
/// electrical period.
fn plant_mean(f: &FluxInterp, id: f64, iq: f64) -> f64 {
    (0..72)
        .map(|k| f.torque(id, iq, TAU * k as f64 / 72.0))
        .sum::<f64>()
        / 72.0
}

/// The magnitude along the current angle `beta` (from the q axis towards -d) whose plant
/// mean torque is `t`, by bisection on `[0, top]`.
fn plant_magnitude(f: &FluxInterp, t: f64, beta: f64, top: f64) -> f64 {
    let (mut a, mut b) = (0.0, top);
    for _ in 0..40 {
        let m = 0.5 * (a + b);
        if plant_mean(f, -m * beta.sin(), m * beta.cos()) >= t {
            b = m;
        } else {
            a = m;
        }
    }
    0.5 * (a + b)
}

/// The plant's least current for the mean torque `t`: (|i|, beta) by a scan of the angle at
/// 1 deg and a golden-section search around the best; and the id = 0 current.
fn plant_mtpa(f: &FluxInterp, t: f64) -> ((f64, f64), f64) {
    let top = 250.0;
    let mag = |b: f64| plant_magnitude(f, t, b, top);
    let k = (0..=80)
        .map(|k| (k, mag((k as f64).to_radians())))
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .unwrap()
        .0;
    let (mut lo, mut hi) = (
        (k as f64 - 1.0).max(0.0).to_radians(),
        (k as f64 + 1.0).to_radians(),
    );
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..30 {
        let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if mag(x1) <= mag(x2) {
            hi = x2;
        } else {
            lo = x1;
        }
    }
    let b = 0.5 * (lo + hi);
    ((mag(b), b.to_degrees()), mag(0.0))
}

fn plant_of(cmp: &pmsmc::Compiled) -> FluxInterp {
    FluxInterp::new(&cmp.map, cmp.spec.pole_pairs).expect("the map makes a plant")
}

fn reference_solve(cmp: &pmsmc::Compiled) -> Solve<'_> {
    let l = Limits::new(&cmp.spec, &cmp.model).expect("the spec asks for the mtpa reference");
    Solve::new(&cmp.model, l)
}

#[test]
fn least_current_agrees_with_two_independent_solves() {
    let cmp = example("mtpa.toml");
    let tr = trajectory(&cmp.spec, &cmp.model).unwrap();
    let solve = reference_solve(&cmp);
    let plant = plant_of(&cmp);
    let s = pmsmc::model::operating::Solver::new(&cmp.model, tr.drive);
    for t in [100.0, 150.0] {
        let (id_c, iq_c) = s.mtpa(t).unwrap();
        let i_c = id_c.hypot(iq_c);
        // the tables' id* at zero speed, on the constant-torque curve
        let id_tab = tr.id_at(t, 0.0);
        let i_tab = id_tab.hypot(s.iq_on_curve(t, id_tab).unwrap());
        let (id_r, iq_r) = solve.mtpa(t).unwrap();
        let i_r = id_r.hypot(iq_r);
        let ((i_p, beta_p), i_zero) = plant_mtpa(&plant, t);
        let beta_c = (-id_c).atan2(iq_c).to_degrees();
        println!(
            "{t} Nm: compiler {i_c:.2} A at beta {beta_c:.1} deg (tables {i_tab:.2} A), reference {i_r:.2} A, plant splines {i_p:.2} A at {beta_p:.1} deg; id = 0 on the plant {i_zero:.2} A: {:.1} % less current, {:.1} % less copper loss",
            100.0 * (1.0 - i_c / i_zero),
            100.0 * (1.0 - (i_c / i_zero).powi(2))
        );
        assert!(
            (i_c - i_r).abs() <= 1e-3 * i_r,
            "{t} Nm: compiler {i_c} A vs reference {i_r} A"
        );
        assert!(
            i_tab - i_c <= 1e-3 * i_c,
            "{t} Nm: the tables' current {i_tab} A vs the exact {i_c} A"
        );
        // the behavior model is bilinear between the FEA's current nodes, the plant's splines
        // bicubic: the model's mean torque sags between nodes, so its least current is up to
        // 2 % above the splines' (1.9 % at 100 Nm)
        assert!(
            (i_c - i_p).abs() <= 2.5e-2 * i_p,
            "{t} Nm: model {i_c} A vs the plant's FEA splines {i_p} A"
        );
        assert!(
            (beta_c - beta_p).abs() <= 2.0,
            "{t} Nm: beta {beta_c} vs {beta_p}"
        );
        assert!(
            i_c < 0.75 * i_zero,
            "{t} Nm: {i_c} A not below id = 0's {i_zero} A"
        );
    }
}

#[test]
fn table_nodes_and_envelope_agree_with_the_reference_solve() {
    let cmp = example("highspeed.toml");
    let tr = trajectory(&cmp.spec, &cmp.model).unwrap();
    let solve = reference_solve(&cmp);
    let s = pmsmc::model::operating::Solver::new(&cmp.model, tr.drive);
    let cap = solve.torque_cap(cmp.spec.ranges.torque.hi);
    println!(
        "torque at the current limit: compiler {:.2} Nm, reference {cap:.2} Nm",
        tr.torque_cap
    );
    assert!((tr.torque_cap - cap).abs() <= 2e-3 * cap);
    let mut worst = 0.0f64;
    for j in 0..tr.torque.len {
        let t = tr.torque.node(j);
        if t <= 1.0 || t >= tr.torque_cap {
            continue;
        }
        let (id_r, iq_r) = solve.mtpa(t).unwrap();
        let id = tr.id_mtpa[j];
        let i = id.hypot(s.iq_on_curve(t, id).unwrap());
        worst = worst.max((i - id_r.hypot(iq_r)).abs());
    }
    println!("least-current table nodes: |i| within {worst:.4} A of the reference's solve");
    assert!(worst <= 0.05, "table nodes {worst} A from the reference");
    let vref = tr.vref;
    let w_of = |rpm: f64| rpm / 60.0 * TAU * cmp.spec.pole_pairs as f64;
    for rpm in [3000.0, 4500.0, 6000.0] {
        let u = w_of(rpm);
        let r = solve.envelope(u, cap);
        let c = tr.torque_max_at(u);
        println!("envelope at {rpm} rpm, {vref} V: tables {c:.2} Nm, reference {r:.2} Nm");
        assert!(
            (c - r).abs() <= 1.0f64.max(0.01 * r),
            "{rpm} rpm: envelope {c} vs reference {r}"
        );
    }
}

/// The closed loop at 150 Nm and 1000 rpm with the ripple controller acting: the plant's
/// mean current magnitude against the plant's own least current (within 2 %).
#[test]
fn closed_loop_current_at_150_nm_is_the_least_current() {
    let cmp = example("mtpa.toml");
    let p = &cmp.program;
    let n = 8000;
    let (mut i_sum, mut t_sum, mut count) = (0.0, 0.0, 0usize);
    drive(
        &cmp,
        p,
        1000.0,
        n,
        |_| [150.0, 0.0, 0.0],
        |smp| {
            if smp.k >= n / 2 {
                i_sum += smp.plant.id.hypot(smp.plant.iq);
                t_sum += smp.plant.torque;
                count += 1;
            }
        },
    );
    let (i, t) = (i_sum / count as f64, t_sum / count as f64);
    // the optimum for the torque reached (the plant's mean torque), on the plant's splines
    let ((i_opt, beta), i_zero) = plant_mtpa(&plant_of(&cmp), t);
    println!(
        "1000 rpm, 150 Nm: plant mean |i| {i:.2} A at mean torque {t:.2} Nm; the plant's least current {i_opt:.2} A at beta {beta:.1} deg ({:+.2} %), id = 0 {i_zero:.2} A",
        100.0 * (i / i_opt - 1.0)
    );
    assert!((t - 150.0).abs() < 3.0, "mean torque {t}");
    assert!(
        (i / i_opt - 1.0).abs() <= 0.02,
        "|i| {i} A vs optimum {i_opt} A"
    );
}

/// `highspeed.toml` commanded past the envelope at 800 V and 560 V where the current limit
/// sets it (1000 and 1500 rpm): the torque reached is within 5 % of the reference's envelope
/// (at the speed scaled to the reference bus), the status word's last bit (the torque
/// saturation) is set in every sample, and |v| stays within the measured bus's circle.
/// Where the voltage limit sets the envelope the closed loop commanded past it does not
/// reach it (at 3000 rpm and 800 V): the current controller runs into the voltage limit and
/// the plant's id stays far above id* (README, "Known limits").
#[test]
fn torque_reached_against_the_envelope_at_800_and_560_v() {
    let cmp = example("highspeed.toml");
    let p = &cmp.program;
    let solve = reference_solve(&cmp);
    let cap = solve.torque_cap(cmp.spec.ranges.torque.hi);
    let status = p.outputs.iter().position(|o| o.name == "status").unwrap();
    let sat_bit = match &p.nodes[p.outputs[status].value].op {
        Op::Status(cs) => cs.len() - 1,
        other => panic!("status is {other:?}"),
    };
    let vref = solve.l.vref;
    let n = 6000;
    let cmd = 400.0;
    for vdc in [800.0, 560.0] {
        for rpm in [1000.0, 1500.0] {
            let w = rpm / 60.0 * TAU * cmp.spec.pole_pairs as f64;
            let env = solve.envelope(w * vref / vdc, cap);
            let (mut t_sum, mut count, mut flagged, mut v_over) = (0.0, 0usize, 0usize, 0.0f64);
            drive_on_bus(
                &cmp,
                p,
                rpm,
                n,
                |_| [cmd, 0.0, 0.0],
                |_| vdc,
                |smp| {
                    if smp.k >= n / 2 {
                        t_sum += smp.plant.torque;
                        count += 1;
                        flagged += (smp.outputs[status] >> sat_bit & 1) as usize;
                    }
                    let v = output(p, "vd", smp.outputs).hypot(output(p, "vq", smp.outputs));
                    v_over = v_over.max(v - vdc / 3f64.sqrt());
                },
            );
            let t = t_sum / count as f64;
            println!(
                "{vdc} V, {rpm} rpm: torque {t:.1} Nm, envelope {env:.1} Nm ({:.1} %), saturation flagged in {flagged} of {count} samples, |v| - Vdc/sqrt(3) at most {v_over:.2} V",
                100.0 * t / env
            );
            assert!(
                t >= 0.95 * env,
                "{vdc} V, {rpm} rpm: {t} Nm < 95 % of {env} Nm"
            );
            assert!(
                t <= 1.05 * env,
                "{vdc} V, {rpm} rpm: {t} Nm above the envelope {env} Nm"
            );
            assert_eq!(flagged, count, "{vdc} V, {rpm} rpm: the saturation flag");
            assert!(
                v_over <= 1.0,
                "{vdc} V, {rpm} rpm: |v| {v_over} V beyond the circle"
            );
        }
    }
    // within the envelope the flag stays clear
    let mut flagged = 0;
    drive_on_bus(
        &cmp,
        p,
        1000.0,
        3000,
        |_| [100.0, 0.0, 0.0],
        |_| 800.0,
        |smp| {
            flagged += (smp.outputs[status] >> sat_bit & 1) as usize;
        },
    );
    assert_eq!(flagged, 0, "100 Nm at 1000 rpm flagged");
}

/// The high-speed example with the d-axis-first voltage limit ([`D_FIRST`]) at 3000 rpm and
/// 800 V, commanded at 80 % of the envelope, where the least current no longer fits the
/// voltage limit: the plant's mean torque is within 5 % of the command and |v| stays within
/// the bus's circle. The torque's range and the mean d-axis current's distance from the
/// command are printed, not asserted: the torque oscillates by tens of Nm around the mean,
/// and the plant's id stays above id* (README, "Known limits"). Checked against the plant
/// (the FEA's splines) and the reference's envelope, neither of them the controller's
/// tables. With the radial limit (the spec as it is) the same run collapses to 48 Nm
/// ([`field_weakening_sweep`]: the d-axis voltage is scaled away with the q-axis one).
#[test]
fn field_weakening_mean_torque_at_3000_rpm() {
    let cmp = spec_with(D_FIRST, &[]);
    let p = &cmp.program;
    let solve = reference_solve(&cmp);
    let cap = solve.torque_cap(cmp.spec.ranges.torque.hi);
    let (rpm, vdc, n) = (3000.0, 800.0, 6000);
    let w = rpm / 60.0 * TAU * cmp.spec.pole_pairs as f64;
    let env = solve.envelope(w * solve.l.vref / vdc, cap);
    let cmd = 0.8 * env;
    let (mut t_sum, mut d_err, mut count, mut v_over) = (0.0, 0.0, 0usize, 0.0f64);
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    drive_on_bus(
        &cmp,
        p,
        rpm,
        n,
        |_| [cmd, 0.0, 0.0],
        |_| vdc,
        |smp| {
            if smp.k >= n / 2 {
                t_sum += smp.plant.torque;
                lo = lo.min(smp.plant.torque);
                hi = hi.max(smp.plant.torque);
                d_err += smp.plant.id - output(p, "id_ref", smp.outputs);
                count += 1;
            }
            let v = output(p, "vd", smp.outputs).hypot(output(p, "vq", smp.outputs));
            v_over = v_over.max(v - vdc / 3f64.sqrt());
        },
    );
    let (t, e) = (t_sum / count as f64, d_err / count as f64);
    println!(
        "3000 rpm, 800 V: command {cmd:.1} Nm (80 % of the envelope {env:.1} Nm): torque {t:.1} Nm ({:+.1} %, from {lo:.1} to {hi:.1} Nm), mean id - id* {e:+.2} A, |v| - Vdc/sqrt(3) at most {v_over:.2} V",
        100.0 * (t / cmd - 1.0)
    );
    assert!((t / cmd - 1.0).abs() <= 0.05, "torque {t} Nm for {cmd} Nm");
    assert!(v_over <= 1.0, "|v| {v_over} V beyond the circle");
}

/// The field-weakening sweep of `highspeed.toml` (not asserted: a record of where the closed
/// loop holds and where it does not; README, "Known limits"): at 800 V and 560 V, 3000, 4500
/// and 6000 rpm, commanded at 80 or 95 % of the envelope and at twice it, the plant's mean
/// torque and its range over the second half of the run: the spec as it is (the radial
/// limit), with the d-axis-first limit, and with it and without the torque inversion's
/// feed-forward. Run with `cargo test --release -p
/// pmsmc-tests --test root mtpa::field_weakening_sweep -- --ignored --nocapture`.
#[test]
#[ignore]
fn field_weakening_sweep() {
    sweep_one("radial (the spec)", HIGHSPEED, &[]);
    sweep_one("d-axis-first", D_FIRST, &[]);
    sweep_one(
        "d-axis-first, no torque inversion",
        D_FIRST,
        &[("inversion = true", "inversion = false")],
    );
}

/// The high-speed example with the d-axis-first voltage limit and the budgets its fixed
/// point meets (the limit passes the d-axis voltage's error to vq with a gain of up to 2.1,
/// the slope of `sqrt(r^2 - vd^2)` at `0.9 r`), as the differential tests use it.
const D_FIRST: &str = "specs/highspeed_dfirst.toml";
/// The high-speed example as it is (the radial voltage limit).
const HIGHSPEED: &str = "../examples/pm270l8/highspeed.toml";

/// The spec at `spec` (relative to this crate) with the replacements `edits` of its text,
/// compiled (its table file by absolute path, from a temporary copy).
fn spec_with(spec: &str, edits: &[(&str, &str)]) -> pmsmc::Compiled {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(spec);
    if edits.is_empty() {
        return pmsmc::compile(&path).unwrap_or_else(|e| panic!("{e}"));
    }
    let dir = path.parent().unwrap();
    let mut text = std::fs::read_to_string(&path).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("file = \""))
        .expect("the spec names its table file")
        .to_string();
    let file = line.split('"').nth(1).unwrap();
    text = text.replace(&line, &format!("file = {:?}", dir.join(file)));
    for (from, to) in edits {
        assert!(text.contains(from), "{spec} has no {from}");
        text = text.replace(from, to);
    }
    let name = format!("pmsmc-spec-{}-{:x}.toml", std::process::id(), text.len());
    let tmp = std::env::temp_dir().join(name);
    std::fs::write(&tmp, text).unwrap();
    let cmp = pmsmc::compile(&tmp).unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_file(&tmp).ok();
    cmp
}

/// One sweep of [`field_weakening_sweep`]: the spec at `spec` with the replacements `edits`.
fn sweep_one(label: &str, spec: &str, edits: &[(&str, &str)]) {
    let cmp = spec_with(spec, edits);
    let limit = label;
    let p = &cmp.program;
    let solve = reference_solve(&cmp);
    let cap = solve.torque_cap(cmp.spec.ranges.torque.hi);
    let n = 8000;
    for vdc in [800.0, 560.0] {
        for (rpm, frac) in [(3000.0, 0.8), (3000.0, 2.0), (4500.0, 0.95), (6000.0, 0.95)] {
            let w = rpm / 60.0 * TAU * cmp.spec.pole_pairs as f64;
            let env = solve.envelope(w * solve.l.vref / vdc, cap);
            let cmd = env * frac;
            let mut t: Vec<f64> = vec![];
            drive_on_bus(
                &cmp,
                p,
                rpm,
                n,
                |_| [cmd, 0.0, 0.0],
                |_| vdc,
                |smp| {
                    if smp.k >= n / 2 {
                        t.push(smp.plant.torque);
                    }
                },
            );
            let mean = t.iter().sum::<f64>() / t.len() as f64;
            let (lo, hi) = t
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            println!(
                "{limit}: {vdc} V, {rpm} rpm, command {cmd:.1} Nm (envelope {env:.1} Nm): torque {mean:.1} Nm ({:.1} % of the command within the envelope), from {lo:.1} to {hi:.1} Nm",
                100.0 * mean / cmd.min(env)
            );
        }
    }
}
