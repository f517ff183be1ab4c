//! The closed-loop scenarios on the independent plant (`pmsmc_sim::scenario`): the
//! compiled program (interpreter) and the f64 controller, each against its own plant, with
//! their baselines in the same run.
//!
//! Every threshold below is what the controller reaches today, with a small margin, so the
//! tests guard against regressions and can be tightened as the controller improves; the
//! goal stands beside each and is printed with the measured value. The same
//! figures come from `pmsmc simulate examples/pm270l8/pmsmc.toml --scenario all --out DIR`.

use pmsmc::Compiled;
use pmsmc_sim::scenario::rig::PlantConfig;
use pmsmc_sim::scenario::{
    goals, harmonics, mismatch, ripple, startup, step, tuning, Bench, Options, Variant,
};
use std::sync::OnceLock;

// ---- thresholds (today, with a margin) and goals ------------------------------

/// Ripple removed against the constant current, p-p, % at 300 / 1000 / 2000 rpm, 150 Nm.
const RIPPLE_REMOVED_PP_MIN_PCT: [f64; 3] = [87.0, 84.0, 85.0];
/// ... and of the 12th electrical harmonic.
const RIPPLE_REMOVED_H12_MIN_PCT: [f64; 3] = [95.0, 94.0, 93.0];
const GOAL_RIPPLE_REMOVED_PCT: [f64; 3] = [
    goals::RIPPLE_REMOVED_PCT[0].1,
    goals::RIPPLE_REMOVED_PCT[1].1,
    goals::RIPPLE_REMOVED_PCT[2].1,
];

/// Phase-current harmonics 5, 7, 11, 13 at 1000 rpm, inverse model against the best stable
/// PI tuning of each order, dB.
const HARMONICS_VS_PI_MAX_DB: [f64; 4] = [-20.0, -17.0, -28.0, -22.0];
const GOAL_HARMONICS_VS_PI_DB: f64 = goals::HARMONICS_VS_PI_DB;

/// q-axis step at 1000 / 2000 rpm: samples to 90 % beyond the time-optimal bound's, and
/// overshoot, %.
const STEP_SAMPLES_BEYOND_BOUND_MAX: [i64; 2] = [1, 1];
const GOAL_STEP_SAMPLES_BEYOND_BOUND: f64 = goals::STEP_SAMPLES_BEYOND_BOUND;
const STEP_OVERSHOOT_MAX_PCT: [f64; 2] = [9.0, 3.0];
const GOAL_STEP_OVERSHOOT_PCT: f64 = goals::STEP_OVERSHOOT_PCT;

/// Start-up (0 -> 150 Nm) at standstill / 2000 rpm: peak |i| of the plant (A; goal: within
/// the declared ranges, iq <= 250 A) and torque overshoot (%).
const STARTUP_PEAK_I_MAX_A: [f64; 2] = [195.0, 195.0];
const STARTUP_TORQUE_OVERSHOOT_MAX_PCT: [f64; 2] = [4.0, 4.0];
const GOAL_STARTUP_TORQUE_OVERSHOOT_PCT: f64 = goals::STARTUP_OVERSHOOT_PCT;

/// Mismatch at 1000 rpm (R +30 %, magnet -5 %, inductance x0.9, all three): ripple removed
/// (p-p, %) and step overshoot (%).
const MISMATCH_REMOVED_PP_MIN_PCT: [f64; 4] = [83.0, 82.0, 83.0, 82.0];
const MISMATCH_STEP_OVERSHOOT_MAX_PCT: [f64; 4] = [9.5, 8.5, 10.5, 10.0];

/// Fixed point against f64 in the same closed loop: the goal itself.
const FIXED_VS_F64_MAX_PCT: f64 = goals::FIXED_VS_F64_PCT;
/// Halving the RK4 step: the requirement itself.
const SUBSTEP_HALVING_MAX_PCT: f64 = 1.0;

// -----------------------------------------------------------------------------------------

fn compiled() -> &'static Compiled {
    static C: OnceLock<Compiled> = OnceLock::new();
    C.get_or_init(pmsmc_tests::compiled)
}

fn bench() -> &'static Bench<'static> {
    static B: OnceLock<Bench<'static>> = OnceLock::new();
    B.get_or_init(|| Bench::new(compiled()).expect("the example makes a bench"))
}

/// Print a figure with its threshold and goal; assert the threshold.
fn at_least(what: &str, measured: f64, threshold: f64, goal: f64) {
    println!("{what}: {measured:.2} (threshold >= {threshold}, goal >= {goal})");
    assert!(
        measured >= threshold,
        "{what}: {measured:.3} below the threshold {threshold}"
    );
}

fn at_most(what: &str, measured: f64, threshold: f64, goal: f64) {
    println!("{what}: {measured:.2} (threshold <= {threshold}, goal <= {goal})");
    assert!(
        measured <= threshold,
        "{what}: {measured:.3} above the threshold {threshold}"
    );
}

/// `|fixed - f64| / |f64|` within [`FIXED_VS_F64_MAX_PCT`]; figures below `floor` in
/// magnitude are compared against `floor` (a relative error of a near-zero figure means
/// nothing).
fn agree(what: &str, fixed: f64, float: f64, floor: f64) {
    let d = 100.0 * (fixed - float).abs() / float.abs().max(floor);
    println!("{what}: fixed {fixed:.4}, f64 {float:.4}, {d:.3} % apart");
    assert!(
        d <= FIXED_VS_F64_MAX_PCT,
        "{what}: fixed point {fixed} and f64 {float} are {d:.2} % apart"
    );
}

#[test]
fn ripple_control_against_the_constant_current() {
    let b = bench();
    let r = ripple::run(b, &Options::default(), &b.plant).unwrap();
    for (k, s) in r.metrics.speeds.iter().enumerate() {
        let rpm = s.rpm;
        at_least(
            &format!("{rpm} rpm: p-p removed, %"),
            s.removed_pp_pct.fixed,
            RIPPLE_REMOVED_PP_MIN_PCT[k],
            GOAL_RIPPLE_REMOVED_PCT[k],
        );
        at_least(
            &format!("{rpm} rpm: 12th harmonic removed, %"),
            s.removed_h12_pct.fixed,
            RIPPLE_REMOVED_H12_MIN_PCT[k],
            GOAL_RIPPLE_REMOVED_PCT[k],
        );
        // The mean torque is the command, and the baseline gives the same mean.
        let (p, c) = (&s.proposed.fixed, &s.constant_current);
        assert!(
            (p.mean_nm - 150.0).abs() < 3.0,
            "{rpm} rpm: mean {:.2} Nm",
            p.mean_nm
        );
        assert!(
            (c.mean_nm - p.mean_nm).abs() < 3.0,
            "{rpm} rpm: baseline mean {:.2} vs {:.2} Nm",
            c.mean_nm,
            p.mean_nm
        );
        // The window is a whole number of electrical periods.
        assert!(s.window.exact);
        let q = &s.proposed.float;
        agree(&format!("{rpm} rpm mean torque"), p.mean_nm, q.mean_nm, 1.0);
        agree(&format!("{rpm} rpm torque p-p"), p.pp_nm, q.pp_nm, 1.0);
        agree(&format!("{rpm} rpm 12th harmonic"), p.h12_nm, q.h12_nm, 0.5);
        agree(
            &format!("{rpm} rpm iq* p-p"),
            p.iq_ref_pp_a,
            q.iq_ref_pp_a,
            1.0,
        );
    }
}

#[test]
fn current_harmonics_against_the_conventional_pi() {
    let r = harmonics::run(bench(), &Options::default()).unwrap();
    let m = &r.metrics;
    for (k, h) in harmonics::ORDERS.iter().enumerate() {
        at_most(
            &format!("order {h}: inverse model vs PI, dB"),
            m.proposed_vs_pi_db[k],
            HARMONICS_VS_PI_MAX_DB[k],
            GOAL_HARMONICS_VS_PI_DB,
        );
        agree(
            &format!("order {h} amplitude"),
            m.proposed.fixed.orders()[k],
            m.proposed.float.orders()[k],
            // against the fundamental: harmonics near the noise floor (0.06 A) differ by a
            // few mA from run to run of the same loop with another rounding
            m.proposed.float.fundamental_a,
        );
    }
    agree(
        "THD",
        m.proposed.fixed.thd_pct,
        m.proposed.float.thd_pct,
        0.1,
    );
    // Each order is compared with the least amplitude of the stable tunings.
    for (k, best) in m.pi_best_per_order.iter().enumerate() {
        let stable = m.pi_tunings.iter().filter(|p| p.eligible);
        let least = stable
            .map(|p| p.figures.orders()[k])
            .fold(f64::INFINITY, f64::min);
        assert_eq!(best.amplitude_a, least, "order {}", harmonics::ORDERS[k]);
        assert!(m
            .pi_tunings
            .iter()
            .any(|p| p.eligible && p.bandwidth_hz == best.bandwidth_hz));
    }
    // Both hold the command's fundamental (150 A).
    for f in [&m.proposed.fixed, &m.conventional_pi] {
        assert!(
            (f.fundamental_a - 150.0).abs() < 2.0,
            "fundamental {:.2} A",
            f.fundamental_a
        );
    }
    // The exact flux-map inverse tracks better than the inductance form.
    let e = |f: &harmonics::CurrentFigures| f.current_err_rms_a[0].hypot(f.current_err_rms_a[1]);
    println!(
        "current error rms: flux-map {:.2} A, inductance form {:.2} A",
        e(&m.proposed.fixed),
        e(&m.inductance_form)
    );
    assert!(e(&m.inductance_form) > 2.0 * e(&m.proposed.fixed));
}

/// The conventional PI is tuned for the delay: the baseline the figures use holds the
/// command without a limit cycle, and the former 1 kHz tuning is flagged as one. Checked two
/// ways: the tuning's own test (content away from the orders 6k against the noise floor) and
/// the steady-state peak-to-peak of iq, which the test does not use.
#[test]
fn the_pi_baseline_does_not_limit_cycle_and_the_former_tuning_does() {
    let b = bench();
    let t = b.tuning(&Options::default()).unwrap();
    for c in &t.candidates {
        println!(
            "{}: {:?}",
            c.label(),
            c.steady
                .iter()
                .map(|s| (s.rpm, s.unlocked_rms_a, s.iq_pp_a))
                .collect::<Vec<_>>()
        );
    }
    println!("threshold {:.3} A", t.limit_cycle_threshold_a);
    let base = t.baseline();
    assert!(base.eligible && base.within_rule && !base.limit_cycle);
    assert!(base.bandwidth_hz <= t.rule_bandwidth_hz + 1e-9);
    for s in &base.steady {
        // A third of the threshold: the baseline is not near the test's edge.
        assert!(
            s.unlocked_rms_a < t.limit_cycle_threshold_a / 3.0,
            "{} rpm: {:.3} A",
            s.rpm,
            s.unlocked_rms_a
        );
        // The dq harmonics of the machine (6th, 12th) are a few A peak-to-peak at most.
        assert!(s.iq_pp_a < 10.0, "{} rpm: iq p-p {:.2} A", s.rpm, s.iq_pp_a);
    }
    let former = t
        .candidates
        .iter()
        .find(|c| c.bandwidth_hz == tuning::FORMER_BANDWIDTH_HZ)
        .expect("the former tuning is run");
    assert!(former.limit_cycle && !former.eligible);
    assert!(
        former.steady.iter().all(|s| s.iq_pp_a > 40.0),
        "{:?}",
        former.steady
    );
    // The scenarios use the baseline: the step's PI and the harmonics' plots.
    let d = b.pi(&Options::default()).unwrap();
    assert_eq!(d, t.design);
    assert_eq!(d.bandwidth_hz(), base.bandwidth_hz);
}

/// With ideal sensors (no noise floor but the least one) the test flags no tuning that the
/// noisy plant keeps, and still flags the former one.
#[test]
fn the_limit_cycle_test_with_ideal_sensors_flags_no_stable_tuning() {
    let noisy = bench().tuning(&Options::default()).unwrap();
    let mut b = Bench::new(compiled()).unwrap();
    b.plant.sensors = pmsmc_sim::plant::SensorParams::ideal();
    let ideal = b.tuning(&Options::default()).unwrap();
    println!(
        "threshold {:.3} A: {:?}",
        ideal.limit_cycle_threshold_a,
        ideal
            .candidates
            .iter()
            .map(|c| (
                c.label(),
                c.steady
                    .iter()
                    .map(|s| s.unlocked_rms_a)
                    .collect::<Vec<_>>()
            ))
            .collect::<Vec<_>>()
    );
    assert_eq!(ideal.noise_floor_a, tuning::NOISE_FLOOR_MIN_A);
    for (i, n) in ideal.candidates.iter().zip(&noisy.candidates) {
        assert_eq!(i.bandwidth_hz, n.bandwidth_hz);
        assert!(
            !i.limit_cycle || n.limit_cycle,
            "{} flagged only without noise",
            i.label()
        );
        if !i.limit_cycle {
            for s in &i.steady {
                assert!(
                    s.unlocked_rms_a < ideal.limit_cycle_threshold_a / 3.0,
                    "{} {s:?}",
                    i.label()
                );
            }
        }
    }
    assert!(
        ideal.candidates[0].limit_cycle,
        "{}",
        ideal.candidates[0].label()
    );
}

#[test]
fn q_axis_step_against_the_time_optimal_bound_and_the_pi() {
    let b = bench();
    let r = step::run(b, &Options::default(), &b.plant).unwrap();
    for (k, s) in r.metrics.speeds.iter().enumerate() {
        let rpm = s.rpm;
        let beyond = s
            .proposed_minus_bound_90
            .expect("the inverse model and the bound reach 90 %");
        println!(
            "{rpm} rpm: samples to 90 %: inverse model {:?}, PI {:?}, bound {:?}",
            s.proposed.fixed.figures.samples_to_90,
            s.conventional_pi.figures.samples_to_90,
            s.bound.samples_to_90
        );
        at_most(
            &format!("{rpm} rpm: samples to 90 % beyond the bound"),
            beyond as f64,
            STEP_SAMPLES_BEYOND_BOUND_MAX[k] as f64,
            GOAL_STEP_SAMPLES_BEYOND_BOUND,
        );
        at_most(
            &format!("{rpm} rpm: overshoot, %"),
            s.proposed.fixed.figures.overshoot_pct,
            STEP_OVERSHOOT_MAX_PCT[k],
            GOAL_STEP_OVERSHOOT_PCT,
        );
        // The bound is greedy (the fastest rise of iq at each sample, id free), not a proof
        // of optimality: at 2000 rpm the inverse model beats it by 2 samples (its id stays
        // near zero, where the greedy direction spends voltage on id). A bound beaten by
        // more than 3 samples would be broken.
        assert!(s.pi_minus_bound_90.unwrap_or(0) >= -3 && beyond >= -3);
        assert_eq!(
            s.fixed_vs_f64_samples_90,
            Some(0),
            "{rpm} rpm: samples to 90 %"
        );
        assert!(s.fixed_vs_f64_overshoot_points.abs() < 0.5);
    }
}

#[test]
fn startup_torque_step() {
    let r = startup::run(bench(), &Options::default()).unwrap();
    for (k, s) in r.metrics.speeds.iter().enumerate() {
        let (f, q) = (&s.run.fixed, &s.run.float);
        let rpm = s.rpm;
        println!(
            "{rpm} rpm: within the declared ranges: {} (goal: yes), within the FEA grid: {}",
            f.within_declared_ranges, f.within_fea_grid
        );
        at_most(
            &format!("{rpm} rpm: peak |i|, A"),
            f.peak_abs_i_a,
            STARTUP_PEAK_I_MAX_A[k],
            s.declared_iq_a[1],
        );
        at_most(
            &format!("{rpm} rpm: torque overshoot, %"),
            f.torque_overshoot_pct,
            STARTUP_TORQUE_OVERSHOOT_MAX_PCT[k],
            GOAL_STARTUP_TORQUE_OVERSHOOT_PCT,
        );
        agree(
            &format!("{rpm} rpm peak |i|"),
            f.peak_abs_i_a,
            q.peak_abs_i_a,
            1.0,
        );
        agree(
            &format!("{rpm} rpm torque peak"),
            f.torque_peak_nm,
            q.torque_peak_nm,
            1.0,
        );
        // It ends at the command.
        assert!(
            (f.final_mean_nm - 150.0).abs() < 5.0,
            "{rpm} rpm: {:.1} Nm",
            f.final_mean_nm
        );
    }
    // The current stays within the declared ranges (the goal) at both speeds.
    for s in &r.metrics.speeds {
        assert!(s.run.fixed.within_declared_ranges, "{} rpm", s.rpm);
    }
}

#[test]
fn mismatched_plants() {
    let r = mismatch::run(bench(), &Options::default()).unwrap();
    for (k, c) in r.metrics.cases.iter().enumerate() {
        at_least(
            &format!("{}: p-p removed, %", c.name),
            c.ripple.removed_pp_pct.fixed,
            MISMATCH_REMOVED_PP_MIN_PCT[k],
            GOAL_RIPPLE_REMOVED_PCT[1],
        );
        at_most(
            &format!("{}: step overshoot, %", c.name),
            c.step.proposed.fixed.figures.overshoot_pct,
            MISMATCH_STEP_OVERSHOOT_MAX_PCT[k],
            GOAL_STEP_OVERSHOOT_PCT,
        );
        let (p, q) = (&c.ripple.proposed.fixed, &c.ripple.proposed.float);
        agree(&format!("{} torque p-p", c.name), p.pp_nm, q.pp_nm, 1.0);
        agree(
            &format!("{} mean torque", c.name),
            p.mean_nm,
            q.mean_nm,
            1.0,
        );
    }
    // The magnet flux -5 % lowers the plant's torque at the same current.
    let m = &r.metrics.cases[1].ripple.proposed.fixed;
    assert!(m.mean_nm < 147.0, "magnet -5 %: {:.1} Nm", m.mean_nm);
}

/// RK4 at Ts/20 against Ts/40: the ripple and step figures at 1000 rpm move by less than
/// 1 %.
#[test]
fn halving_the_plant_step_changes_the_metrics_by_under_one_percent() {
    let b = bench();
    let o = Options::default();
    let fine = PlantConfig {
        substeps: 2 * b.plant.substeps,
        ..b.plant
    };
    let (r1, _) = ripple::at_speed(b, &o, &b.plant, 1000.0).unwrap();
    let (r2, _) = ripple::at_speed(b, &o, &fine, 1000.0).unwrap();
    let close = |what: &str, a: f64, z: f64, floor: f64| {
        let d = 100.0 * (a - z).abs() / z.abs().max(floor);
        println!("{what}: Ts/20 {a:.5}, Ts/40 {z:.5}: {d:.4} %");
        assert!(d < SUBSTEP_HALVING_MAX_PCT, "{what}: {d:.3} %");
    };
    for (name, a, z) in [
        ("proposed", &r1.proposed.fixed, &r2.proposed.fixed),
        (
            "constant current",
            &r1.constant_current,
            &r2.constant_current,
        ),
    ] {
        close(&format!("{name} mean"), a.mean_nm, z.mean_nm, 1.0);
        close(&format!("{name} p-p"), a.pp_nm, z.pp_nm, 1.0);
        close(&format!("{name} 6th"), a.h6_nm, z.h6_nm, 0.5);
        close(&format!("{name} 12th"), a.h12_nm, z.h12_nm, 0.5);
        close(&format!("{name} 24th"), a.h24_nm, z.h24_nm, 0.5);
    }
    let (s1, _) = step::at_speed(b, &o, &b.plant, 1000.0).unwrap();
    let (s2, _) = step::at_speed(b, &o, &fine, 1000.0).unwrap();
    for (a, z) in [
        (&s1.proposed.fixed, &s2.proposed.fixed),
        (&s1.conventional_pi, &s2.conventional_pi),
    ] {
        assert_eq!(a.figures.samples_to_90, z.figures.samples_to_90);
        // The peak (an overshoot of a few tenths of a % is a difference of noise).
        let peak = |x: &step::StepRun| step::STEP_A * (1.0 + x.figures.overshoot_pct / 100.0);
        close("step peak iq", peak(a), peak(z), 1.0);
        close("step peak |id|", a.id_peak_abs_a, z.id_peak_abs_a, 1.0);
    }
    assert_eq!(s1.bound.samples_to_90, s2.bound.samples_to_90);
}

/// Driving the behavior model with the whole applied voltage (the PI's share included)
/// lets the compensation cancel the PI (docs/controllers.md, step 4): at 2000 rpm the
/// plant's torque sits several times further from the command than with the default.
#[test]
fn model_driven_by_the_whole_applied_voltage_holds_the_command_worse() {
    use pmsmc::spec::ModelVoltage;
    use pmsmc_sim::scenario::rig::Command;
    let b = bench();
    let c = compiled();
    let mut spec = c.spec.clone();
    spec.current_controller.as_mut().unwrap().model_voltage = ModelVoltage::Applied;
    let applied = Variant {
        program: pmsmc_sim::drive::program_for(c, &spec).unwrap(),
        spec,
    };
    let cmd = Command {
        torque: 150.0,
        ..Command::default()
    };
    let n = 4000;
    let mean = |t: &pmsmc_sim::scenario::rig::Trace| {
        pmsmc_sim::scenario::signal::mean(
            &t.window(n - 1200, 1200)
                .iter()
                .map(|r| r.torque)
                .collect::<Vec<_>>(),
        )
    };
    let good = b
        .pair("default", &b.proposed, &b.plant, 2000.0, n, &|_| cmd)
        .unwrap();
    let bad = b
        .pair("applied", &applied, &b.plant, 2000.0, n, &|_| cmd)
        .unwrap();
    let (tg, tb) = (mean(&good.fixed), mean(&bad.fixed));
    println!(
        "plant torque at 2000 rpm: model-based {tg:.2} Nm, applied {tb:.2} Nm (command 150 Nm)"
    );
    assert!((tg - 150.0).abs() < 1.0, "default: {tg:.2} Nm");
    assert!(
        (tb - 150.0).abs() > 2.0 && (tb - 150.0).abs() > 4.0 * (tg - 150.0).abs(),
        "applied: {tb:.2} Nm as near the command as the default's {tg:.2} Nm"
    );
}
