//! The drop-in stages of `examples/pm270l8/drive.toml`: ADC and encoder counts
//! in, PWM compare values out.
//!
//! (a) A closed loop from counts to compare values: the independent plant's phase currents
//!     and mechanical angle turned into counts by an ADC and encoder model, the compare
//!     values turned into voltages by the plant's inverter model (`pmsmc::sim`, which reads
//!     only the spec's sensor and PWM numbers, never the IR). The interpreter, the emitted C
//!     (FFI) and the emitted Rust (proc-macro) give identical bits at every step, and the
//!     loop makes the commanded torque.
//!     The DC link sags from 800 V to 620 V halfway: the measured bus moves the limit and the
//!     modulator's gain with it.
//! (b) The same three agree on random vectors over the declared ranges (out-of-range counts
//!     included), and such counts saturate and set their status bit instead of wrapping; the
//!     voltage never leaves the hexagon of the bus as measured.

use pmsmc::interp::Interpreter;
use pmsmc_sim::drive::{drive_on_bus, output};
use pmsmc_tests::{c_drive, pm270drive, random_vector, rng};

fn compiled() -> pmsmc::Compiled {
    let spec =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pm270l8/drive.toml");
    pmsmc::compile(&spec).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn closed_loop_from_counts_to_compare_values_is_bit_exact_and_makes_the_torque() {
    let cmp = compiled();
    let p = &cmp.program;
    let pw = cmp.spec.pwm.expect("drive.toml has [pwm]");
    let n = 6000;
    let mut trace = vec![];
    let mut outs = vec![];
    let (mut t_sum, mut t_min, mut t_max, mut count) = (0.0, f64::MAX, f64::MIN, 0usize);
    let status = p.outputs.iter().position(|o| o.name == "status").unwrap();
    drive_on_bus(
        &cmp,
        p,
        1000.0,
        n,
        |_| [150.0, 0.0, 0.0],
        |k| if k < n / 2 { 800.0 } else { 620.0 },
        |smp| {
            trace.push(smp.inputs.to_vec());
            outs.push((smp.outputs.to_vec(), smp.state.to_vec()));
            for c in ["cmp_a", "cmp_b", "cmp_c"] {
                let v = output(p, c, smp.outputs);
                assert!(
                    (0.0..=pw.full()).contains(&v) && v.fract() == 0.0,
                    "{c} = {v} at step {}",
                    smp.k
                );
            }
            if smp.k >= n / 2 + n / 10 {
                t_sum += smp.plant.torque;
                t_min = t_min.min(smp.plant.torque);
                t_max = t_max.max(smp.plant.torque);
                count += 1;
                assert_eq!(
                    smp.outputs[status], 0,
                    "no sensor saturates in steady state (step {})",
                    smp.k
                );
            }
        },
    );
    let mean = t_sum / count as f64;
    eprintln!("closed loop through counts and compare values, 1000 rpm, 150 Nm: mean {mean:.2} Nm, ripple {:.2} Nm p-p", t_max - t_min);
    assert!(
        (mean - 150.0).abs() < 3.0,
        "mean plant torque {mean:.2} Nm against the 150 Nm command"
    );
    // at constant current the torque ripple is about 25 Nm peak to peak at 150 Nm
    let pp = t_max - t_min;
    assert!(
        pp < 5.0,
        "torque ripple {pp:.2} Nm p-p with ADC, encoder and PWM in the loop"
    );
    let mut s_r = pm270drive::State::reset();
    let mut s_c = c_drive::reset();
    for (k, inp) in trace.iter().enumerate() {
        let i = pm270drive::Inputs::from_raw(inp);
        let o_r = pm270drive::step(&mut s_r, &i);
        let o_c = c_drive::step(&mut s_c, &i);
        assert_eq!(o_r.to_raw()[..], outs[k].0[..], "Rust output, step {k}");
        assert_eq!(o_c.to_raw()[..], outs[k].0[..], "C output, step {k}");
        assert_eq!(s_r.to_raw()[..], outs[k].1[..], "Rust state, step {k}");
        assert_eq!(s_c.to_raw()[..], outs[k].1[..], "C state, step {k}");
    }
}

#[test]
fn random_counts_bit_exact_and_out_of_range_counts_saturate_and_are_flagged() {
    let cmp = compiled();
    let p = &cmp.program;
    let mut it = Interpreter::new(p);
    let mut r = rng(0xd21e);
    let status = p.outputs.iter().position(|o| o.name == "status").unwrap();
    let port = |name: &str| p.inputs.iter().position(|x| x.name == name).unwrap();
    let (ia, enc, vdc) = (port("ia_counts"), port("encoder_count"), port("vdc_counts"));
    let gain = cmp
        .spec
        .sensors
        .and_then(|s| s.dc_link)
        .unwrap()
        .v_per_count;
    let mut limited = 0usize;
    let mut flagged = [0usize; 2];
    for case in 0..30_000 {
        let (mut inp, st) = random_vector(p, &mut r);
        // every tenth case: a count far outside its range (a wrapped or garbage reading)
        if case % 10 == 3 {
            inp[ia] = if case % 20 == 3 { 70_000 } else { -5 };
        }
        if case % 10 == 7 {
            inp[enc] = 1 << 20;
        }
        let mut s_i = st.clone();
        let o_i = it.step(&mut s_i, &inp);
        let i = pm270drive::Inputs::from_raw(&inp);
        let mut s_r = pm270drive::State::from_raw(&st);
        let o_r = pm270drive::step(&mut s_r, &i);
        let mut s_c = pm270drive::State::from_raw(&st);
        let o_c = c_drive::step(&mut s_c, &i);
        assert_eq!(o_r.to_raw()[..], o_i[..], "Rust outputs, case {case}");
        assert_eq!(o_c.to_raw()[..], o_i[..], "C outputs, case {case}");
        assert_eq!(s_r.to_raw()[..], s_i[..], "Rust state, case {case}");
        assert_eq!(s_c.to_raw()[..], s_i[..], "C state, case {case}");
        // the voltage stays within the hexagon of the measured bus (its corner, 2/3 Vdc),
        // at most a count of the ADC and the bound of vd, vq beyond it
        let bus = (inp[vdc].clamp(0, 4095) as f64 * gain).clamp(560.0, 1023.75);
        let v = output(p, "vd", &o_i).hypot(output(p, "vq", &o_i));
        assert!(
            v <= 2.0 / 3.0 * (bus + gain) + 1.0,
            "|v| = {v} V beyond the hexagon of a {bus} V bus, case {case}"
        );
        if v > 0.55 * bus {
            limited += 1;
        }
        let word = o_i[status];
        if case % 10 == 3 {
            assert_ne!(word & 1, 0, "ia_counts {} not flagged", inp[ia]);
            flagged[0] += 1;
        }
        if case % 10 == 7 {
            assert_ne!(word & 4, 0, "encoder_count {} not flagged", inp[enc]);
            flagged[1] += 1;
        }
    }
    assert!(flagged.iter().all(|&f| f > 1000));
    assert!(limited > 1000, "{limited} cases near the limit");
    assert_eq!(it.overflows, 0, "the overflow proof promises no wrap");
}

/// Three current ADCs (`current_phases = 3`, the three-phase Clarke transform) and sine PWM:
/// the interpreter's closed loop through counts and compare values makes the torque, and a
/// phase reading out of range is flagged.
#[test]
fn three_phase_currents_and_sine_pwm_close_the_loop() {
    let base =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pm270l8/drive.toml");
    let cmp = pmsmc_tests::variant_of(
        &base,
        "drive3",
        &[
            ("current_phases", "current_phases = 3"),
            ("modulation", "modulation = \"sine\""),
        ],
    );
    let p = &cmp.program;
    assert!(p.inputs.iter().any(|x| x.name == "ic_counts"));
    let n = 4000;
    let (mut t_sum, mut count) = (0.0, 0usize);
    drive_on_bus(
        &cmp,
        p,
        1000.0,
        n,
        |_| [150.0, 0.0, 0.0],
        |_| 800.0,
        |smp| {
            if smp.k >= n / 2 {
                t_sum += smp.plant.torque;
                count += 1;
            }
        },
    );
    let mean = t_sum / count as f64;
    assert!(
        (mean - 150.0).abs() < 3.0,
        "three phases, sine PWM: mean torque {mean:.2} Nm"
    );
    let mut it = Interpreter::new(p);
    let mut s = it.reset_state();
    let ic = p.inputs.iter().position(|x| x.name == "ic_counts").unwrap();
    let status = p.outputs.iter().position(|o| o.name == "status").unwrap();
    let mut inp: Vec<i64> = p.inputs.iter().map(|_| 2048).collect();
    inp[ic] = 5000;
    let o = it.step(&mut s, &inp);
    assert_ne!(
        o[status] & 4,
        0,
        "ic_counts 5000 of a 12-bit ADC not flagged"
    );
}
