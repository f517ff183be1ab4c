//! Unit tests of the scenario pieces on a synthetic linear motor (the closed loops on the
//! example are in `tests/tests/scenarios.rs`).

use super::baseline::{ConventionalPi, FullVoltage, PiDesign};
use super::rig::{Action, Command, Controller, Sensed};
use crate::plant::{FluxInterp, Machine, MachineParams};
use pmsmc::model::{AngleAxis, Axis, FluxMap, Grid3, Source};
use std::path::PathBuf;

/// psi_d = psi + ld id, psi_q = lq iq, constant over 12 positions; id, iq in -40..40 A.
pub(super) fn linear_map(psi: f64, ld: f64, lq: f64) -> FluxMap {
    let id = Axis {
        name: "id".into(),
        unit: "A",
        start: -40.0,
        step: 20.0,
        len: 5,
    };
    let iq = Axis {
        name: "iq".into(),
        ..id.clone()
    };
    let theta = AngleAxis {
        offset: 0.0,
        len: 12,
    };
    let dims = [5, 5, 12];
    let mut pd = Grid3::zeros("psi_d", "Vs", dims);
    let mut pq = Grid3::zeros("psi_q", "Vs", dims);
    for a in 0..5 {
        for b in 0..5 {
            for c in 0..12 {
                pd.set(a, b, c, psi + ld * id.node(a));
                pq.set(a, b, c, lq * iq.node(b));
            }
        }
    }
    FluxMap {
        source: Source {
            file: PathBuf::from("linear.csv"),
            rows: 300,
            fnv64: 0,
        },
        id,
        iq,
        theta,
        psi_d: pd,
        psi_q: pq,
        torque: None,
    }
}

fn sensed(m: &Machine) -> Sensed {
    let s = m.sample();
    Sensed {
        id: s.id,
        iq: s.iq,
        theta: s.theta,
        omega: s.omega,
        truth: s,
    }
}

#[test]
fn the_bound_pushes_along_the_q_row_of_the_inverse_inductance() {
    let map = linear_map(0.1, 0.5e-3, 1.0e-3);
    let flux = FluxInterp::new(&map, 4).unwrap();
    let m = Machine::new(&flux, &MachineParams::new(0.05, 1e-4)).unwrap();
    let d = PiDesign::from_data(&map, &flux, 0.05, 300.0, 1000.0);
    let mut b = FullVoltage::new(&flux, 300.0, 1, ConventionalPi::new(d, 1e-4));
    let c = Command {
        iq: 20.0,
        ..Command::default()
    };
    // Sample 0: the PI holds; sample 1: full voltage along +q (Linc diagonal).
    let a0: Action = b.step(&sensed(&m), &c).unwrap();
    assert!(a0.v[1] > 0.0 && a0.v[1] < 300.0);
    let a1 = b.step(&sensed(&m), &c).unwrap();
    assert!(
        a1.v[0].abs() < 1e-9 && (a1.v[1] - 300.0).abs() < 1e-9,
        "{:?}",
        a1.v
    );
}

#[test]
fn the_pi_tracks_a_linear_motor_and_respects_the_circle() {
    let map = linear_map(0.1, 0.5e-3, 1.0e-3);
    let flux = FluxInterp::new(&map, 4).unwrap();
    let ts = 1e-4;
    let mut m = Machine::new(&flux, &MachineParams::new(0.05, ts)).unwrap();
    m.set_speed(1000.0);
    let d = PiDesign::from_data(&map, &flux, 0.05, 300.0, 1000.0);
    let mut pi = ConventionalPi::new(d, ts);
    let c = Command {
        id: -5.0,
        iq: 20.0,
        ..Command::default()
    };
    for _ in 0..200 {
        let a = pi.step(&sensed(&m), &c).unwrap();
        assert!(a.v[0].hypot(a.v[1]) <= 300.0 + 1e-9);
        m.step(&crate::plant::DqHold(a.v));
    }
    let i = m.current();
    assert!(
        (i[0] + 5.0).abs() < 0.05 && (i[1] - 20.0).abs() < 0.05,
        "{i:?}"
    );
}

#[test]
fn the_rig_applies_the_spec_delay_and_the_realistic_plant_is_deterministic() {
    use super::rig::{PlantConfig, Rig};
    let map = linear_map(0.1, 0.5e-3, 1.0e-3);
    let flux = FluxInterp::new(&map, 4).unwrap();
    let mut spec = crate::reference::fixtures::spec();
    for delay in [0u32, 1] {
        spec.delay_samples = delay;
        let cfg = PlantConfig::realistic(&spec);
        assert_eq!(cfg.delay_samples, delay as usize);
        let mut rig = Rig::new(&flux, &spec, &cfg, 0.0, 0.0).unwrap();
        // 100 V on q at sample 0 only: with a delay of 1 it acts over the second sample.
        let s1 = rig.apply([0.0, 100.0], 0.0);
        let s2 = rig.apply([0.0, 0.0], 0.0);
        let s3 = rig.apply([0.0, 0.0], 0.0);
        if delay == 0 {
            assert!(s1.iq > 1.0, "{}", s1.iq);
        } else {
            assert!(s1.iq.abs() < 1e-9 && s2.iq > 1.0, "{} {}", s1.iq, s2.iq);
        }
        assert!(s3.iq < s2.iq.max(s1.iq));
    }
    // The same seed gives the same readings: two rigs, the same run.
    let cfg = PlantConfig::realistic(&spec);
    let d = PiDesign::from_data(&map, &flux, spec.resistance, spec.vmax(), 1000.0);
    let cmd = |_k: usize| Command {
        iq: 20.0,
        ..Command::default()
    };
    let go = || {
        let mut rig = Rig::new(&flux, &spec, &cfg, 1000.0, 0.0).unwrap();
        super::rig::run(
            "pi",
            &mut rig,
            &mut ConventionalPi::new(d, spec.ts),
            50,
            &cmd,
            None,
        )
        .unwrap()
    };
    let (a, b) = (go(), go());
    assert!(a.csv() == b.csv(), "two runs with the same seed differ");
    // The readings are noisy and quantized: not the plant's exact current.
    assert!(a.rows.iter().any(|r| r.iq_meas != r.iq));
}

/// The limit-cycle test on the linear motor with one sample of delay: the loop
/// `z^2 - z + K` (`K = wc Ts`, Kp = L wc) is stable for `K < 1`. At the rule's bound
/// `wc = 1 / (3 * 1.5 Ts)` (`K = 0.22`) the current holds its command within the noise;
/// at `K = 1.5` it oscillates (bounded by the voltage limit), and the test says so.
#[test]
fn the_limit_cycle_test_flags_a_pi_past_the_delay_and_passes_one_at_the_rule() {
    use super::rig::{PlantConfig, Rig};
    use super::signal::whole_periods;
    use super::tuning::{noise_floor, steady_state, LIMIT_CYCLE_FACTOR};
    use std::f64::consts::TAU;
    let map = linear_map(0.1, 0.5e-3, 1.0e-3);
    let flux = FluxInterp::new(&map, 4).unwrap();
    let mut spec = crate::reference::fixtures::spec();
    spec.delay_samples = 1;
    let ts = spec.ts;
    let cfg = PlantConfig::realistic(&spec);
    let threshold = LIMIT_CYCLE_FACTOR * noise_floor(&cfg.sensors.current);
    // 1500 rpm, 4 pole pairs: 100 Hz, 100 samples per period at 100 us.
    let rpm = 1500.0;
    let w = whole_periods(1.0 / (rpm / 60.0 * 4.0 * ts), 10);
    assert!(w.exact && w.samples == 1000);
    let cmd = |_k: usize| Command {
        iq: 20.0,
        ..Command::default()
    };
    let steady = |wc: f64| {
        let d = PiDesign::from_data(&map, &flux, spec.resistance, spec.vmax(), wc / TAU);
        let mut rig = Rig::new(&flux, &spec, &cfg, rpm, 0.0).unwrap();
        let t = super::rig::run(
            "pi",
            &mut rig,
            &mut ConventionalPi::new(d, ts),
            3000,
            &cmd,
            None,
        )
        .unwrap();
        steady_state(&t, 2000, &w, rpm)
    };
    let good = steady(1.0 / (3.0 * 1.5 * ts));
    let bad = steady(1.5 / ts);
    println!("threshold {threshold:.3} A; at the rule {good:?}; K = 1.5 {bad:?}");
    assert!(good.unlocked_rms_a < threshold / 3.0, "{good:?}");
    assert!(bad.unlocked_rms_a > 3.0 * threshold, "{bad:?}");
    // Independently of the spectrum: the oscillation's peak-to-peak.
    assert!(good.iq_pp_a < 2.0 && bad.iq_pp_a > 10.0, "{good:?} {bad:?}");
}
