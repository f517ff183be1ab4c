//! The closed loop of the f64 reference controller and the float plant.
//!
//! Each sample k, at `t = k Ts`:
//! 1. measure the plant current `i[k]` (no noise), `theta[k] = theta0 + omega k Ts`, `omega`;
//! 2. run one [`Reference`] step with the scenario's commands at `t`;
//! 3. apply the controller's `(vd, vq)` to the plant over `[k Ts, (k+1) Ts]` (zero-order hold,
//!    no computation delay: the same timing the controller's behavior model assumes).
//!
//! When the spec does not emit the inverse-model current controller, the voltage comes from
//! [`UserCurrentLoop`], a conventional PI current loop standing in for the user's own, and is
//! passed to the reference as `vd/vq_applied`.
//!
//! This is where the full simulator (metrics, plots, the paper's experiments) grows: a
//! [`ClosedLoop`] is stepped one sample at a time and yields [`TraceRow`]s; metrics work on
//! `&[TraceRow]`.

use super::plant::{Plant, PlantState};
use super::{RefInputs, RefOutputs, RefState, Reference};
use crate::model::BehaviorModel;
use crate::spec::Spec;
use std::f64::consts::{PI, TAU};

/// A command over time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    Constant(f64),
    /// `before` for `t < t_step`, `after` from `t_step` on (s).
    Step {
        t_step: f64,
        before: f64,
        after: f64,
    },
}

impl Command {
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            Command::Constant(v) => v,
            Command::Step {
                t_step,
                before,
                after,
            } => {
                if t < t_step {
                    before
                } else {
                    after
                }
            }
        }
    }
}

impl Default for Command {
    fn default() -> Self {
        Command::Constant(0.0)
    }
}

/// One closed-loop experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scenario {
    /// Mechanical speed, rpm (constant: a speed-controlled dynamometer).
    pub rpm: f64,
    /// Torque command, Nm (used when the torque-ripple controller is emitted).
    pub torque_ref: Command,
    /// Current commands, A (used when the torque-ripple controller is not emitted).
    pub id_ref: Command,
    pub iq_ref: Command,
    /// Electrical angle at t = 0, rad.
    pub theta0: f64,
    /// Plant current at t = 0, A.
    pub initial_current: (f64, f64),
    /// The plant's resistance relative to the spec's (temperature drift).
    pub plant_resistance_scale: f64,
    /// RK4 substeps of the plant per sample.
    pub plant_substeps: usize,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            rpm: 0.0,
            torque_ref: Command::default(),
            id_ref: Command::default(),
            iq_ref: Command::default(),
            theta0: 0.0,
            initial_current: (0.0, 0.0),
            plant_resistance_scale: 1.0,
            plant_substeps: 8,
        }
    }
}

impl Scenario {
    /// Torque control at a constant speed.
    pub fn torque(rpm: f64, torque_ref: Command) -> Scenario {
        Scenario {
            rpm,
            torque_ref,
            ..Scenario::default()
        }
    }
    /// Current control at a constant speed.
    pub fn current(rpm: f64, id_ref: Command, iq_ref: Command) -> Scenario {
        Scenario {
            rpm,
            id_ref,
            iq_ref,
            ..Scenario::default()
        }
    }
}

/// One sample of a closed-loop trace: everything at `t = k Ts`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceRow {
    pub k: usize,
    /// s
    pub t: f64,
    /// Electrical angle, rad, in [0, 2pi).
    pub theta: f64,
    /// Electrical speed, rad/s.
    pub omega: f64,
    /// What the controller was given.
    pub inputs: RefInputs,
    /// What it returned.
    pub outputs: RefOutputs,
    /// The plant at this instant: the measured current and the true torque.
    pub plant: PlantState,
    /// The voltage applied to the plant over [t, t + Ts], V.
    pub vd: f64,
    pub vq: f64,
}

/// A conventional PI current loop, the user's own, for specs without the inverse-model
/// current controller: `v = Kp e + integ + omega ke(i*, theta)` on the error between the
/// command due now (the previous step's `i*`) and the measured current, circle-limited,
/// with conditional integration. Gains: the spec's `current_controller` if present, else a
/// bandwidth design `Kp = wc Linc(0, 0)`, `Ki = wc R` with `wc = 2 pi / (20 Ts)`.
#[derive(Clone, Debug)]
pub struct UserCurrentLoop {
    kp: [f64; 2],
    ki: [f64; 2],
    integ: [f64; 2],
    /// The command due now, A.
    iref: [f64; 2],
    ts: f64,
    vmax: f64,
}

impl UserCurrentLoop {
    pub fn new(spec: &Spec, model: &BehaviorModel) -> UserCurrentLoop {
        let (kp, ki) = match &spec.current_controller {
            Some(cc) => ([cc.kp_d, cc.kp_q], [cc.ki_d, cc.ki_q]),
            None => {
                let wc = 2.0 * PI / (20.0 * spec.ts);
                let ld = model.eval(&model.l_dd, 0.0, 0.0, 0.0);
                let lq = model.eval(&model.l_qq, 0.0, 0.0, 0.0);
                (
                    [wc * ld, wc * lq],
                    [wc * spec.resistance, wc * spec.resistance],
                )
            }
        };
        UserCurrentLoop {
            kp,
            ki,
            integ: [0.0; 2],
            iref: [0.0; 2],
            ts: spec.ts,
            vmax: spec.vmax(),
        }
    }

    /// The voltage for this sample.
    pub fn voltage(
        &mut self,
        model: &BehaviorModel,
        id: f64,
        iq: f64,
        theta: f64,
        omega: f64,
    ) -> [f64; 2] {
        let e = [self.iref[0] - id, self.iref[1] - iq];
        let ke = [
            model.eval(&model.ke_d, self.iref[0], self.iref[1], theta),
            model.eval(&model.ke_q, self.iref[0], self.iref[1], theta),
        ];
        let v = [
            self.kp[0] * e[0] + self.integ[0] + omega * ke[0],
            self.kp[1] * e[1] + self.integ[1] + omega * ke[1],
        ];
        let mag = v[0].hypot(v[1]);
        if mag > self.vmax {
            let s = self.vmax / mag;
            [s * v[0], s * v[1]]
        } else {
            let (ts, vmax) = (self.ts, self.vmax);
            for ((integ, ki), e) in self.integ.iter_mut().zip(self.ki).zip(e) {
                *integ = (*integ + ki * ts * e).clamp(-vmax, vmax);
            }
            v
        }
    }

    /// Record the command the controller produced this step (due at the next sample).
    pub fn set_command(&mut self, id_ref: f64, iq_ref: f64) {
        self.iref = [id_ref, iq_ref];
    }
}

/// The reference controller and the plant, stepped together.
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    pub reference: Reference,
    pub plant: Plant,
    pub state: RefState,
    pub user_loop: Option<UserCurrentLoop>,
    pub scenario: Scenario,
    /// Electrical speed, rad/s.
    pub omega: f64,
    /// The next sample's index.
    pub k: usize,
}

impl ClosedLoop {
    pub fn new(spec: &Spec, model: &BehaviorModel, scenario: &Scenario) -> ClosedLoop {
        let reference = Reference::new(spec, model);
        let mut plant = Plant::new(model, spec.resistance, spec.ts)
            .with_substeps(scenario.plant_substeps)
            .with_resistance_scale(scenario.plant_resistance_scale);
        plant.set_current(scenario.initial_current.0, scenario.initial_current.1);
        let user_loop = if reference.emits_current() {
            None
        } else {
            Some(UserCurrentLoop::new(spec, model))
        };
        ClosedLoop {
            state: reference.reset_state(),
            reference,
            plant,
            user_loop,
            scenario: *scenario,
            omega: scenario.rpm * TAU / 60.0 * spec.pole_pairs as f64,
            k: 0,
        }
    }

    /// Run one sample and return its row.
    pub fn step(&mut self) -> TraceRow {
        let ts = self.reference.ts();
        let t = self.k as f64 * ts;
        let omega = self.omega;
        let theta = (self.scenario.theta0 + omega * t).rem_euclid(TAU);
        let (id, iq) = (self.plant.state().id, self.plant.state().iq);
        let plant_now = PlantState {
            id,
            iq,
            torque: self.plant.torque_at(id, iq, theta),
        };
        let mut inputs = RefInputs {
            id,
            iq,
            theta,
            omega,
            torque_ref: self.scenario.torque_ref.at(t),
            id_ref: self.scenario.id_ref.at(t),
            iq_ref: self.scenario.iq_ref.at(t),
            vd_applied: 0.0,
            vq_applied: 0.0,
        };
        if let Some(ul) = &mut self.user_loop {
            let v = ul.voltage(self.reference.model(), id, iq, theta, omega);
            inputs.vd_applied = v[0];
            inputs.vq_applied = v[1];
        }
        let outputs = self.reference.step(&mut self.state, &inputs);
        if let Some(ul) = &mut self.user_loop {
            ul.set_command(outputs.id_ref, outputs.iq_ref);
        }
        // With the current controller, outputs.vd/vq is the limited command; without, the
        // clamped applied voltage.
        let (vd, vq) = (outputs.vd, outputs.vq);
        self.plant.step(vd, vq, theta, omega);
        self.k += 1;
        TraceRow {
            k: self.k - 1,
            t,
            theta,
            omega,
            inputs,
            outputs,
            plant: plant_now,
            vd,
            vq,
        }
    }
}

/// Run the reference controller and the float plant for `n_steps` samples.
pub fn run_reference(
    spec: &Spec,
    model: &BehaviorModel,
    n_steps: usize,
    scenario: &Scenario,
) -> Vec<TraceRow> {
    let mut cl = ClosedLoop::new(spec, model, scenario);
    (0..n_steps).map(|_| cl.step()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::fixtures::*;

    fn first_within(
        trace: &[TraceRow],
        from: usize,
        f: impl Fn(&TraceRow) -> bool,
    ) -> Option<usize> {
        (from..trace.len()).find(|&k| trace[k..].iter().all(&f))
    }

    /// First sample from `from` on where `f` holds.
    fn first_hit(trace: &[TraceRow], from: usize, f: impl Fn(&TraceRow) -> bool) -> Option<usize> {
        (from..trace.len()).find(|&k| f(&trace[k]))
    }

    #[test]
    fn current_loop_tracks_a_q_axis_step() {
        let model = linear_model();
        let spec = current_only_spec();
        let ts = spec.ts;
        let t_step = 20.0 * ts;
        // (rpm, band the measured iq stays in from sample 21 on, A). At speed the step
        // leaves a small model/plant mismatch (see the comment below), so the band widens.
        for (rpm, band) in [(0.0, 0.2), (300.0, 0.2), (1000.0, 0.4)] {
            let sc = Scenario::current(
                rpm,
                Command::Constant(0.0),
                Command::Step {
                    t_step,
                    before: 0.0,
                    after: 20.0,
                },
            );
            let tr = run_reference(&spec, &model, 4000, &sc);
            // The step needs L/Ts * 20 A = 200 V plus the back-EMF: within Vmax = 346 V.
            assert!(tr.iter().all(|r| r.vd.hypot(r.vq) < spec.vmax()));
            // The command issued at sample 20 is due at sample 21 (dead-beat): iq is within
            // 1 % of 20 A at sample 21 ...
            assert!(
                (tr[21].plant.iq - 20.0).abs() < 0.2,
                "rpm {rpm}: {:?}",
                tr[21].plant
            );
            // ... and stays close. At speed the forward-Euler model takes the back-EMF at the
            // start of the sample (ke at iq = 0) while the plant's cross-coupling acts on the
            // rising iq: the model and the plant part by a fraction of an ampere in d, which
            // only the PI feedback and the electrical time constant remove.
            let worst = tr[21..]
                .iter()
                .map(|r| (r.plant.iq - 20.0).abs())
                .fold(0.0, f64::max);
            assert!(worst < band, "rpm {rpm}: |iq - 20| up to {worst}");
            let dmax = tr.iter().map(|r| r.plant.id.abs()).fold(0.0, f64::max);
            assert!(dmax < 0.002 * rpm + 1e-9, "rpm {rpm}: |id| up to {dmax}");
            let last = tr.last().unwrap();
            assert!(
                last.plant.id.abs() < 0.01 && (last.plant.iq - 20.0).abs() < 0.01,
                "{last:?}"
            );
            // The model follows the plant.
            assert!((last.outputs.iq_model - last.plant.iq).abs() < 0.01);
        }
    }

    #[test]
    fn compensation_recovers_from_voltage_saturation() {
        // A 0 -> 35 A step at 1000 rpm needs 350 V + back-EMF > Vmax = 346 V: the voltage
        // saturates. With compensation the controller keeps asking for the full voltage until
        // the current arrives; without, the feed-forward's L di*/dt is spent in the first
        // sample and only the PI brings the rest.
        let model = linear_model();
        let sc = Scenario::current(
            1000.0,
            Command::Constant(0.0),
            Command::Step {
                t_step: 0.0,
                before: 0.0,
                after: 35.0,
            },
        );
        let rise = |comp: bool| {
            let mut spec = current_only_spec();
            spec.current_controller.as_mut().unwrap().compensation = comp;
            let tr = run_reference(&spec, &model, 4000, &sc);
            assert!((tr[0].vd.hypot(tr[0].vq) - spec.vmax()).abs() < 1e-9 * spec.vmax());
            first_hit(&tr, 0, |r| r.plant.iq > 0.99 * 35.0)
        };
        let with = rise(true).expect("arrives with compensation");
        assert!(with <= 3, "with compensation: 99 % at sample {with}");
        let without = rise(false).unwrap_or(usize::MAX);
        assert!(
            without > 5 * with,
            "99 % at sample {with} with, {without} without compensation"
        );
    }

    #[test]
    fn torque_control_follows_the_command() {
        let model = linear_model();
        let spec = fixtures_spec();
        let sc = Scenario::torque(
            500.0,
            Command::Step {
                t_step: 10.0 * spec.ts,
                before: 0.0,
                after: 6.0,
            },
        );
        let tr = run_reference(&spec, &model, 600, &sc);
        let k = first_within(&tr, 10, |r| (r.outputs.torque_est - 6.0).abs() < 0.06)
            .expect("torque settles");
        assert!(k < 100, "torque estimate within 1 % from sample {k}");
        let last = tr.last().unwrap();
        // Linear motor at id = 0: T = 1.5 p Psi iq, so iq* = 6 / 0.6 = 10 A.
        assert!((last.outputs.iq_ref - 10.0).abs() < 0.01, "{last:?}");
        assert!((last.plant.torque - 6.0).abs() < 0.06, "{last:?}");
        assert!(last.outputs.id_ref == 0.0);
    }

    #[test]
    fn integrators_remove_a_resistance_error() {
        // The plant's resistance is 30 % higher than the controller's: the model is wrong,
        // the PI feedback must bring the measured current onto the command.
        let model = linear_model();
        let spec = current_only_spec();
        let mut sc = Scenario::current(1000.0, Command::Constant(-10.0), Command::Constant(20.0));
        sc.plant_resistance_scale = 1.3;
        let tr = run_reference(&spec, &model, 40000, &sc);
        let last = tr.last().unwrap();
        assert!((last.plant.iq - 20.0).abs() < 0.05, "{last:?}");
        assert!((last.plant.id + 10.0).abs() < 0.05, "{last:?}");
    }

    #[test]
    fn torque_control_with_the_users_current_loop() {
        let model = linear_model();
        let mut spec = fixtures_spec();
        spec.emit.current = false;
        let sc = Scenario::torque(300.0, Command::Constant(3.0));
        let tr = run_reference(&spec, &model, 4000, &sc);
        let last = tr.last().unwrap();
        assert!((last.outputs.torque_est - 3.0).abs() < 0.03, "{last:?}");
        assert!((last.plant.torque - 3.0).abs() < 0.05, "{last:?}");
    }

    fn fixtures_spec() -> Spec {
        crate::reference::fixtures::spec()
    }
}
