//! One closed loop: a controller against its own instance of the independent plant, sample
//! by sample, recorded.
//!
//! Owns: the plant configuration of the scenarios ([`PlantConfig`]: RK4 sub-steps, the
//! computation delay, the inverter, the sensors, the mismatch knobs), the loop order of a
//! sample ([`Rig`], [`run`]), the controllers' common interface ([`Controller`]) with the two
//! implementations of the compiled controller: the program through the exact interpreter
//! ([`Fixed`]) and the f64 reference ([`Float`]). Must not: derive anything from the
//! controller's model (the plant is built from the raw FEA map by [`crate::plant`]).
//!
//! # A sample k
//! ```text
//! s_k   = machine.sample()                    // the plant at t_k
//! m_k   = sensors.measure(s_k)                // ADC-quantized, noisy phase currents; encoder angle
//! v_k   = controller(m_k, omega, command_k)   // dq voltage command
//! pwm_k = inverter.modulate(v_k, theta_m + (d + 1/2) omega Ts)
//! machine.step(inverter.applied(delay.push(pwm_k)))   // pwm_{k-d} over [t_k, t_k+1)
//! ```
//! `d = spec.delay_samples`: with 1, the voltage computed from the samples at k applies over
//! `[t_k+1, t_k+2)`. The firmware's inverse Park (the rig's, here) turns the dq command at the
//! measured angle advanced to the middle of the interval it applies in, the usual practice;
//! the controller's own delay compensation is what remains (the current and the tables one
//! sample ahead). The speed `omega` is the dynamometer's exact speed (a constant speed, so a
//! filtered encoder estimate converges to it).

use crate::plant::{
    CurrentSensorParams, Delay, EncoderParams, FluxInterp, FluxScale, Inverter, InverterParams,
    Limit, Machine, MachineParams, MachineSample, Modulation, SensedPhases, SensorParams, Sensors,
};
use crate::reference::{RefInputs, RefState, Reference};
use pmsmc::error::{Diagnostic, Result};
use pmsmc::interp::Interpreter;
use pmsmc::ir::{binary_angle, Program};
use pmsmc::spec::Spec;
use serde::Serialize;

/// RK4 steps per sampling period.
pub const SUBSTEPS: usize = 20;
/// Dead time of each inverter leg, s (an 800 V SiC or fast IGBT stage).
pub const DEAD_TIME_S: f64 = 1.0e-6;
/// Current band of the dead-time sign, A (about the PWM current ripple; see
/// [`crate::plant::inverter`]).
pub const DEAD_TIME_BAND_A: f64 = 1.0;
/// Current ADC: bits and full scale (+-), A, two phases sensed.
pub const ADC_BITS: u32 = 12;
pub const ADC_FULL_SCALE_A: f64 = 400.0;
/// Gaussian noise of each current reading, A rms.
pub const ADC_NOISE_A: f64 = 0.1;
/// Encoder counts per mechanical revolution (a 4096-line encoder, quadrature decoded).
pub const ENCODER_COUNTS: u32 = 16384;
/// Seed of the sensor noise.
pub const SEED: u64 = 7;

/// The plant of a scenario, besides the FEA data and the spec's machine constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantConfig {
    pub substeps: usize,
    pub delay_samples: usize,
    pub inverter: InverterParams,
    pub sensors: SensorParams,
    /// Mismatch: `R_plant = resistance_scale * spec R`.
    pub resistance_scale: f64,
    /// Mismatch: magnet flux and inductance scales.
    pub flux_scale: FluxScale,
}

impl PlantConfig {
    /// The scenarios' plant: the spec's Vdc and delay, the hexagon of SVM (the controller
    /// limits itself to its own declared limit), dead time, a 12-bit ADC with noise, a
    /// 16384-count encoder; nominal machine.
    pub fn realistic(spec: &Spec) -> PlantConfig {
        PlantConfig {
            substeps: SUBSTEPS,
            delay_samples: spec.delay_samples as usize,
            inverter: InverterParams {
                vdc: spec.vdc,
                dead_time: DEAD_TIME_S,
                pwm_period: spec.ts,
                device_drop: 0.0,
                current_band: DEAD_TIME_BAND_A,
                limit: Limit::Hexagon,
            },
            sensors: SensorParams {
                current: CurrentSensorParams {
                    bits: ADC_BITS,
                    full_scale: ADC_FULL_SCALE_A,
                    offset: [0.0; 3],
                    noise_rms: ADC_NOISE_A,
                    phases: SensedPhases::Two,
                },
                encoder: Some(EncoderParams {
                    counts_per_rev: ENCODER_COUNTS,
                    offset: 0.0,
                }),
                seed: SEED,
            },
            resistance_scale: 1.0,
            flux_scale: FluxScale::default(),
        }
    }

    /// What the JSON metrics file says about the plant.
    pub fn describe(&self) -> PlantDescription {
        let c = &self.sensors.current;
        PlantDescription {
            rk4_substeps: self.substeps,
            delay_samples: self.delay_samples,
            vdc_v: self.inverter.vdc,
            modulation: match self.inverter.limit {
                Limit::Hexagon => "SVM, hexagon limit",
                Limit::Circle => "SVM, circle limit",
            },
            dead_time_s: self.inverter.dead_time,
            dead_time_band_a: self.inverter.current_band,
            adc_bits: c.bits,
            adc_full_scale_a: c.full_scale,
            adc_noise_a_rms: c.noise_rms,
            encoder_counts_per_rev: self.sensors.encoder.map(|e| e.counts_per_rev),
            seed: self.sensors.seed,
            resistance_scale: self.resistance_scale,
            magnet_scale: self.flux_scale.magnet,
            inductance_scale: self.flux_scale.inductance,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct PlantDescription {
    pub rk4_substeps: usize,
    pub delay_samples: usize,
    pub vdc_v: f64,
    pub modulation: &'static str,
    pub dead_time_s: f64,
    pub dead_time_band_a: f64,
    pub adc_bits: u32,
    pub adc_full_scale_a: f64,
    pub adc_noise_a_rms: f64,
    pub encoder_counts_per_rev: Option<u32>,
    pub seed: u64,
    pub resistance_scale: f64,
    pub magnet_scale: f64,
    pub inductance_scale: f64,
}

/// One plant instance: machine, inverter, delay, sensors.
#[derive(Clone, Debug)]
pub struct Rig {
    machine: Machine,
    inverter: Inverter,
    sensors: Sensors,
    delay: Delay<Modulation>,
    ts: f64,
}

impl Rig {
    /// A plant at zero current, electrical angle `theta0`, turning at `rpm` (mechanical).
    pub fn new(
        flux: &FluxInterp,
        spec: &Spec,
        cfg: &PlantConfig,
        rpm: f64,
        theta0: f64,
    ) -> Result<Rig> {
        let mp = MachineParams {
            resistance: spec.resistance,
            resistance_scale: cfg.resistance_scale,
            flux_scale: cfg.flux_scale,
            ts: spec.ts,
            substeps: cfg.substeps,
        };
        let mut machine = Machine::new(flux, &mp)?;
        machine.set_speed_rpm(rpm);
        machine.set_angle(theta0);
        Ok(Rig {
            machine,
            inverter: Inverter::new(cfg.inverter)?,
            sensors: Sensors::new(cfg.sensors, spec.pole_pairs)?,
            delay: Delay::new(cfg.delay_samples, Modulation::zero()),
            ts: spec.ts,
        })
    }

    pub fn machine(&self) -> &Machine {
        &self.machine
    }

    /// Apply the controller's dq command `v` (V), computed at the measured angle
    /// `theta_meas`, through modulation and the delay, and advance one sample.
    pub fn apply(&mut self, v: [f64; 2], theta_meas: f64) -> MachineSample {
        let w = self.machine.speed();
        let at = theta_meas + (self.delay.delay() as f64 + 0.5) * w * self.ts;
        let m = self.delay.push(self.inverter.modulate(v, at));
        self.machine.step(&self.inverter.applied(&m))
    }
}

/// What a controller is given at a sample.
#[derive(Clone, Copy, Debug)]
pub struct Sensed {
    /// Measured dq current, A (Park of the read phase currents at the read angle).
    pub id: f64,
    pub iq: f64,
    /// Encoder angle, electrical rad.
    pub theta: f64,
    /// Electrical speed, rad/s.
    pub omega: f64,
    /// The plant itself: only the time-optimal bound (an oracle) reads it.
    pub truth: MachineSample,
}

/// The commands of a sample (each used when the controller takes it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    pub torque: f64,
    pub id: f64,
    pub iq: f64,
}

/// What a controller returns at a sample. NaN where a controller has no such signal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Action {
    /// The dq voltage command, V.
    pub v: [f64; 2],
    pub id_ref: f64,
    pub iq_ref: f64,
    pub torque_est: f64,
    pub model: [f64; 2],
}

impl Action {
    pub fn voltage(v: [f64; 2], id_ref: f64, iq_ref: f64) -> Action {
        Action {
            v,
            id_ref,
            iq_ref,
            torque_est: f64::NAN,
            model: [f64::NAN; 2],
        }
    }
}

/// A controller in the loop.
pub trait Controller {
    fn step(&mut self, s: &Sensed, cmd: &Command) -> Result<Action>;
    /// Results that left their fixed-point format (the interpreter; 0 for others).
    fn overflows(&self) -> u64 {
        0
    }
}

/// One recorded sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Row {
    pub k: usize,
    /// s
    pub t: f64,
    /// Plant: electrical angle (rad), dq current (A), torque (Nm), phase a current (A).
    pub theta: f64,
    pub id: f64,
    pub iq: f64,
    pub torque: f64,
    pub ia: f64,
    /// Measured dq current, A.
    pub id_meas: f64,
    pub iq_meas: f64,
    /// The commands given.
    pub cmd_torque: f64,
    /// The controller's current command and voltage.
    pub id_ref: f64,
    pub iq_ref: f64,
    pub vd: f64,
    pub vq: f64,
    pub torque_est: f64,
    pub id_model: f64,
    pub iq_model: f64,
}

/// A recorded run.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    pub label: String,
    pub rows: Vec<Row>,
    /// Interpreter results outside their format (must be 0).
    pub overflows: u64,
    /// RK4 stages that met an irregular inductance (must be 0).
    pub fallbacks: u64,
}

impl Trace {
    /// The rows as CSV (a header line, then one line per sample).
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "k,t_s,theta_rad,id_a,iq_a,torque_nm,ia_a,id_meas_a,iq_meas_a,cmd_torque_nm,id_ref_a,iq_ref_a,vd_v,vq_v,torque_est_nm,id_model_a,iq_model_a\n",
        );
        for r in &self.rows {
            s += &format!(
                "{},{:.9},{:.9},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                r.k,
                r.t,
                r.theta,
                r.id,
                r.iq,
                r.torque,
                r.ia,
                r.id_meas,
                r.iq_meas,
                r.cmd_torque,
                r.id_ref,
                r.iq_ref,
                r.vd,
                r.vq,
                r.torque_est,
                r.id_model,
                r.iq_model
            );
        }
        s
    }
    pub fn col(&self, f: impl Fn(&Row) -> f64) -> Vec<f64> {
        self.rows.iter().map(f).collect()
    }
    /// Rows `from..from+len` (clipped).
    pub fn window(&self, from: usize, len: usize) -> &[Row] {
        let a = from.min(self.rows.len());
        let b = from.saturating_add(len).min(self.rows.len());
        &self.rows[a..b]
    }
}

/// Run `ctl` against `rig` for up to `n` samples; `cmd(k)` gives the commands of sample k.
/// Stops after the first sample for which `stop` holds.
pub fn run(
    label: &str,
    rig: &mut Rig,
    ctl: &mut dyn Controller,
    n: usize,
    cmd: &dyn Fn(usize) -> Command,
    stop: Option<&dyn Fn(&Row) -> bool>,
) -> Result<Trace> {
    let mut rows = Vec::with_capacity(n);
    for k in 0..n {
        let s = rig.machine.sample();
        let m = rig.sensors.measure(&s);
        let c = cmd(k);
        let a = ctl.step(
            &Sensed {
                id: m.id,
                iq: m.iq,
                theta: m.theta,
                omega: s.omega,
                truth: s,
            },
            &c,
        )?;
        let row = Row {
            k,
            t: s.t,
            theta: s.theta,
            id: s.id,
            iq: s.iq,
            torque: s.torque,
            ia: s.i_abc[0],
            id_meas: m.id,
            iq_meas: m.iq,
            cmd_torque: c.torque,
            id_ref: a.id_ref,
            iq_ref: a.iq_ref,
            vd: a.v[0],
            vq: a.v[1],
            torque_est: a.torque_est,
            id_model: a.model[0],
            iq_model: a.model[1],
        };
        rows.push(row);
        rig.apply(a.v, m.theta);
        if stop.is_some_and(|f| f(&row)) {
            break;
        }
    }
    Ok(Trace {
        label: label.to_string(),
        rows,
        overflows: ctl.overflows(),
        fallbacks: rig.machine.fallbacks(),
    })
}

#[derive(Clone, Copy, Debug)]
enum In {
    Id,
    Iq,
    Theta,
    Omega,
    TorqueRef,
    IdRef,
    IqRef,
}

/// The compiled program, run by the exact interpreter.
pub struct Fixed<'p> {
    p: &'p Program,
    it: Interpreter<'p>,
    state: Vec<i64>,
    inputs: Vec<In>,
    /// Output indices: vd, vq, id_ref, iq_ref, torque_est, id_model, iq_model.
    out: [Option<usize>; 7],
}

impl<'p> Fixed<'p> {
    pub fn new(p: &'p Program) -> Result<Fixed<'p>> {
        let inputs = p
            .inputs
            .iter()
            .map(|port| {
                Ok(match port.name.as_str() {
                    "id" => In::Id,
                    "iq" => In::Iq,
                    "theta" => In::Theta,
                    "omega" => In::Omega,
                    "torque_ref" => In::TorqueRef,
                    "id_ref" => In::IdRef,
                    "iq_ref" => In::IqRef,
                    other => {
                        return Err(Diagnostic::internal(format!(
                            "the scenarios do not drive the program input {other}"
                        )))
                    }
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let find = |n: &str| p.outputs.iter().position(|o| o.name == n);
        let out = [
            find("vd"),
            find("vq"),
            find("id_ref"),
            find("iq_ref"),
            find("torque_est"),
            find("id_model"),
            find("iq_model"),
        ];
        if out[0].is_none() || out[1].is_none() {
            return Err(Diagnostic::internal(
                "the scenarios need a program with the current controller (outputs vd, vq)",
            ));
        }
        let it = Interpreter::new(p);
        let state = it.reset_state();
        Ok(Fixed {
            p,
            it,
            state,
            inputs,
            out,
        })
    }
}

impl Controller for Fixed<'_> {
    fn step(&mut self, s: &Sensed, c: &Command) -> Result<Action> {
        let p = self.p;
        let raw: Vec<i64> = self
            .inputs
            .iter()
            .zip(&p.inputs)
            .map(|(k, port)| {
                let q = |x: f64| p.fmt(port.node).quantize(x);
                match k {
                    In::Id => q(s.id),
                    In::Iq => q(s.iq),
                    In::Theta => binary_angle(s.theta) as i64,
                    In::Omega => q(s.omega),
                    In::TorqueRef => q(c.torque),
                    In::IdRef => q(c.id),
                    In::IqRef => q(c.iq),
                }
            })
            .collect();
        let o = self.it.step(&mut self.state, &raw);
        let get = |j: usize| match self.out[j] {
            Some(i) => p.fmt(p.outputs[i].value).to_f64(o[i]),
            None => f64::NAN,
        };
        Ok(Action {
            v: [get(0), get(1)],
            id_ref: get(2),
            iq_ref: get(3),
            torque_est: get(4),
            model: [get(5), get(6)],
        })
    }
    fn overflows(&self) -> u64 {
        self.it.overflows
    }
}

/// The f64 reference controller of the same spec (on the program's stored tables).
pub struct Float {
    r: Reference,
    st: RefState,
}

impl Float {
    pub fn new(r: Reference) -> Float {
        let st = r.reset_state();
        Float { r, st }
    }
}

impl Controller for Float {
    fn step(&mut self, s: &Sensed, c: &Command) -> Result<Action> {
        let o = self.r.step(
            &mut self.st,
            &RefInputs {
                id: s.id,
                iq: s.iq,
                theta: s.theta,
                omega: s.omega,
                torque_ref: c.torque,
                id_ref: c.id,
                iq_ref: c.iq,
                // the rig's bus is the spec's constant one (a measured bus reads it too)
                vdc: self.r.vdc(),
                ..RefInputs::default()
            },
        );
        Ok(Action {
            v: [o.vd, o.vq],
            id_ref: o.id_ref,
            iq_ref: o.iq_ref,
            torque_est: o.torque_est,
            model: [o.id_model, o.iq_model],
        })
    }
}
