//! Closed loops of the compiled program (run by the exact interpreter) with the independent
//! plant ([`crate::plant`]), at a constant speed: the experiments of the method, with their
//! statistics.
//!
//! Owns: driving the program's inputs from the plant and a command (`drive`), collecting
//! the signals of the last tenth of a run (`simulate`). Must not: know about any back end
//! (the interpreter is bit for bit what they run). The scenarios grow here.

use crate::plant::{
    DqHold, FluxInterp, Inverter, InverterParams, Limit, Machine, MachineParams, MachineSample,
    Modulation,
};
use pmsmc::error::{Diagnostic, Result};
use pmsmc::interp::Interpreter;
use pmsmc::ir::{binary_angle, Program};
use pmsmc::vectors::{Kind, Record, Vectors};
use pmsmc::Compiled;

/// The plant's current and torque at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantState {
    /// A
    pub id: f64,
    pub iq: f64,
    /// Nm
    pub torque: f64,
}

/// The signals of the last tenth of a run.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// The plant's torque, Nm.
    pub torque: Vec<f64>,
    /// The q-axis current command, A.
    pub iq_ref: Vec<f64>,
    /// Plant current minus the command due at that sample, A.
    pub iq_err: Vec<f64>,
    pub id_err: Vec<f64>,
    pub mean_id_ref: f64,
    pub mean_iq_ref: f64,
}

/// One sample of a closed loop: what the program was given and returned, and the plant
/// at that instant (before the sample's voltage is applied).
pub struct Sample<'a> {
    pub k: usize,
    pub inputs: &'a [i64],
    pub outputs: &'a [i64],
    /// The program's state after the step.
    pub state: &'a [i64],
    pub plant: PlantState,
}

/// The engineering value of output `name` in a raw output vector of `p`.
pub fn output(p: &Program, name: &str, raw: &[i64]) -> f64 {
    let k = p
        .outputs
        .iter()
        .position(|o| o.name == name)
        .unwrap_or_else(|| panic!("the program has no output {name}"));
    p.fmt(p.outputs[k].value).to_f64(raw[k])
}

/// The plant of `c`: its FEA data, nominal parameters, at `rpm`.
pub fn plant(c: &Compiled, rpm: f64) -> pmsmc::error::Result<Machine> {
    let flux = FluxInterp::new(&c.map, c.spec.pole_pairs)?;
    let mut m = Machine::new(&flux, &MachineParams::new(c.spec.resistance, c.spec.ts))?;
    m.set_speed_rpm(rpm);
    Ok(m)
}

/// The inputs [`drive`] sets (any program's inputs are among them).
pub const DRIVEN_INPUTS: [&str; 12] = [
    "id",
    "iq",
    "theta",
    "omega",
    "torque_ref",
    "id_ref",
    "iq_ref",
    "ia_counts",
    "ib_counts",
    "ic_counts",
    "encoder_count",
    "vdc_counts",
];

/// The counts a program with `[sensors]` reads at a plant sample: each phase current
/// through an ADC (`round(i / gain + offset)`, saturated to the ADC's range) and the
/// mechanical angle through the encoder (`(offset + floor(theta_mech N / 2 pi)) mod N`).
/// Independent of the IR: the spec's numbers and the plant's sample only.
pub fn sensor_counts(sn: &pmsmc::spec::Sensors, smp: &MachineSample) -> ([f64; 3], f64) {
    let adc = |i: f64| {
        (i / sn.a_per_count + sn.offset_counts)
            .round()
            .clamp(0.0, sn.adc_max())
    };
    let counts = smp.i_abc.map(adc);
    let n = sn.encoder_counts as f64;
    let e = (sn.encoder_offset as f64 + (smp.theta_mech / std::f64::consts::TAU * n).floor())
        .rem_euclid(n);
    (counts, e)
}

/// The inverter a program with `[pwm]` drives: the legs' duties are the compare values over
/// the compare value of 100 % duty; a DC link of `vdc` and the spec's dead time (hard
/// current sign).
pub fn pwm_inverter(spec: &pmsmc::spec::Spec, vdc: f64) -> Inverter {
    Inverter::new(InverterParams {
        dead_time: spec.dead_time,
        limit: Limit::Hexagon,
        ..InverterParams::ideal(vdc, spec.ts)
    })
    .expect("a validated spec makes an inverter")
}

/// The modulation of three compare values.
pub fn modulation_of(pw: &pmsmc::spec::Pwm, cmp: [f64; 3]) -> Modulation {
    Modulation {
        duties: cmp.map(|c| (c / pw.full()).clamp(0.0, 1.0)),
        ..Modulation::zero()
    }
}

/// Run `p` (a quantized program of `c`'s model and spec, possibly of a variant of the spec)
/// for `n` samples at `rpm` against the plant, from reset, with ideal sensors and inverter
/// and the spec's computation delay. A program with `[sensors]` reads ADC and encoder counts
/// ([`sensor_counts`]); one with `[pwm]` drives the plant through the inverter
/// ([`pwm_inverter`]) with its compare values. `cmd(k)` gives the commands `[torque_ref, id_ref, iq_ref]` of
/// sample `k` (each used when the program has that input); `each` sees every sample. Panics
/// if a result leaves its format (the overflow proof promises none does). The spec's
/// `sampling.delay_samples` is applied: with 1, the voltage of sample k acts from k + 1.
pub fn drive(
    c: &Compiled,
    p: &Program,
    rpm: f64,
    n: usize,
    cmd: impl Fn(usize) -> [f64; 3],
    each: impl FnMut(&Sample),
) {
    drive_on_bus(c, p, rpm, n, cmd, |_| c.spec.vdc, each)
}

/// [`drive`] with the DC link at `bus(k)` volts in sample `k`: what a program with a
/// measured DC link reads (`vdc_counts`, through the ADC model) and, with `[pwm]`, what
/// the inverter gives. A program without that input assumes `inverter.dc_link_v`; one
/// without `[pwm]` drives the plant with its dq voltages directly (no inverter).
pub fn drive_on_bus(
    c: &Compiled,
    p: &Program,
    rpm: f64,
    n: usize,
    cmd: impl Fn(usize) -> [f64; 3],
    bus: impl Fn(usize) -> f64,
    mut each: impl FnMut(&Sample),
) {
    let spec = &c.spec;
    let mut plant = plant(c, rpm).expect("the compiled map makes a plant");
    let mut it = Interpreter::new(p);
    let mut s = it.reset_state();
    let omega = plant.speed();
    let fin = |name: &str| {
        let port = p.inputs.iter().find(|x| x.name == name).expect("input");
        p.fmt(port.node)
    };
    // With `sampling.delay_samples = 1` the voltage computed from sample k applies from k + 1.
    let mut pending = [0.0f64; 2];
    let mut pending_m = Modulation::zero();
    for k in 0..n {
        let smp = plant.sample();
        let st = PlantState {
            id: smp.id,
            iq: smp.iq,
            torque: smp.torque,
        };
        let cm = cmd(k);
        let counts = spec.sensors.map(|sn| sensor_counts(&sn, &smp));
        let count = |name: &str| -> i64 {
            let (adc, enc) = counts.expect("a program with count inputs has [sensors]");
            match name {
                "ia_counts" => adc[0] as i64,
                "ib_counts" => adc[1] as i64,
                "ic_counts" => adc[2] as i64,
                _ => enc as i64,
            }
        };
        let vdc = bus(k);
        let vdc_counts = || -> i64 {
            let d = spec
                .sensors
                .and_then(|s| s.dc_link)
                .expect("a program with vdc_counts measures the DC link");
            (vdc / d.v_per_count)
                .round()
                .clamp(0.0, ((1u64 << d.adc_bits) - 1) as f64) as i64
        };
        let inp: Vec<i64> = p
            .inputs
            .iter()
            .map(|port| match port.name.as_str() {
                n @ ("ia_counts" | "ib_counts" | "ic_counts" | "encoder_count") => count(n),
                "vdc_counts" => vdc_counts(),
                "id" => fin("id").quantize(st.id),
                "iq" => fin("iq").quantize(st.iq),
                "theta" => binary_angle(smp.theta) as i64,
                "omega" => fin("omega").quantize(omega),
                "torque_ref" => fin("torque_ref").quantize(cm[0]),
                "id_ref" => fin("id_ref").quantize(cm[1]),
                "iq_ref" => fin("iq_ref").quantize(cm[2]),
                other => panic!("input {other} is not driven by this experiment"),
            })
            .collect();
        let o = it.step(&mut s, &inp);
        each(&Sample {
            k,
            inputs: &inp,
            outputs: &o,
            state: &s,
            plant: st,
        });
        if let Some(pw) = spec.pwm {
            let cmp = ["cmp_a", "cmp_b", "cmp_c"].map(|n| output(p, n, &o));
            let m = modulation_of(&pw, cmp);
            let applied = if spec.delay_samples == 1 {
                std::mem::replace(&mut pending_m, m)
            } else {
                m
            };
            let inverter = pwm_inverter(spec, vdc);
            plant.step(&inverter.applied(&applied));
            continue;
        }
        let v = [output(p, "vd", &o), output(p, "vq", &o)];
        let applied = if spec.delay_samples == 1 {
            std::mem::replace(&mut pending, v)
        } else {
            v
        };
        plant.step(&DqHold(applied));
    }
    assert_eq!(
        it.overflows, 0,
        "the overflow proof promises no result leaves its format"
    );
}

/// [`drive`] with constant commands; the statistics of the last tenth of the run.
pub fn simulate(c: &Compiled, p: &Program, rpm: f64, cmd: [f64; 3], n: usize) -> Run {
    let tail = (n / 10).max(1);
    let mut r = Run::default();
    let mut due = (0.0, 0.0);
    drive(
        c,
        p,
        rpm,
        n,
        |_| cmd,
        |smp| {
            let (id_ref, iq_ref) = (
                output(p, "id_ref", smp.outputs),
                output(p, "iq_ref", smp.outputs),
            );
            if smp.k >= n - tail {
                r.torque.push(smp.plant.torque);
                r.iq_ref.push(iq_ref);
                r.iq_err.push(smp.plant.iq - due.1);
                r.id_err.push(smp.plant.id - due.0);
                r.mean_id_ref += id_ref / tail as f64;
                r.mean_iq_ref += iq_ref / tail as f64;
            }
            due = (id_ref, iq_ref);
        },
    );
    r
}

/// Peak-to-peak.
pub fn pp(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - v.iter().cloned().fold(f64::INFINITY, f64::min)
}
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}
pub fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Build and quantize the program for a variant of the spec on the same model.
pub fn program_for(c: &Compiled, spec: &pmsmc::spec::Spec) -> pmsmc::error::Result<Program> {
    let mut p = pmsmc::controller::build(spec, &c.model)?;
    pmsmc::quantize::quantize(&mut p)?;
    Ok(p)
}
/// The inputs [`drive`] sets.
const DRIVEN: [&str; 12] = DRIVEN_INPUTS;

/// A closed loop of `n` steps from reset: the program (run by the interpreter) against the
/// independent plant of `c`'s FEA data ([`drive`]), at a constant speed of 40 %
/// of the declared maximum (at most 1000 rpm), with command steps after a tenth and after
/// half of the run (torque 20 % and 35 % of the declared maximum, or the q current 20 % and
/// 40 % of its maximum where the program takes current commands).
pub fn closed_loop(c: &Compiled, p: &Program, n: usize) -> Result<Vectors> {
    if let Some(port) = p.inputs.iter().find(|x| !DRIVEN.contains(&x.name.as_str())) {
        return Err(Diagnostic::internal(format!(
            "{}: input {} is not one the closed-loop driver sets",
            p.prefix, port.name
        )));
    }
    for out in ["vd", "vq"] {
        if !p.outputs.iter().any(|o| o.name == out) {
            return Err(Diagnostic::internal(format!(
                "{}: the closed loop needs output {out}, which the program does not have",
                p.prefix
            )));
        }
    }
    let s = &c.spec;
    let rpm_max = s.ranges.omega.hi / s.pole_pairs as f64 * 60.0 / std::f64::consts::TAU;
    let rpm = (0.4 * rpm_max).min(1000.0);
    let (t_hi, iq_hi) = (s.ranges.torque.hi.max(0.0), s.ranges.iq.hi.max(0.0));
    let level = |k: usize, a: f64, b: f64| {
        if k < n / 10 {
            0.0
        } else if k < n / 2 {
            a
        } else {
            b
        }
    };
    let mut records = Vec::with_capacity(n);
    let mut before = Interpreter::new(p).reset_state();
    drive(
        c,
        p,
        rpm,
        n,
        |k| {
            [
                level(k, 0.2 * t_hi, 0.35 * t_hi),
                0.0,
                level(k, 0.2 * iq_hi, 0.4 * iq_hi),
            ]
        },
        |smp| {
            records.push(Record {
                state: std::mem::replace(&mut before, smp.state.to_vec()),
                inputs: smp.inputs.to_vec(),
                outputs: smp.outputs.to_vec(),
                next: smp.state.to_vec(),
            })
        },
    );
    Ok(Vectors {
        kind: Kind::Trace,
        what: format!(
            "closed loop of {n} steps from reset against the plant of the FEA data at {rpm:.0} rpm, ideal sensors; commands step at {} and {} (torque {:.1} then {:.1} Nm, or iq {:.1} then {:.1} A)",
            n / 10,
            n / 2,
            0.2 * t_hi,
            0.35 * t_hi,
            0.2 * iq_hi,
            0.4 * iq_hi
        ),
        records,
    })
}
