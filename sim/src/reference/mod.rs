//! The f64 reference controller: the control step of `docs/controllers.md`, written directly
//! in double precision from that page and the published method.
//!
//! Owns: one control step in exact-as-f64 arithmetic ([`Reference`]) and the f64 evaluation
//! of the tables it reads ([`tables`]): either the behavior model itself (the series in theta
//! at every current node, bilinear in current) or the tables as the compiler stored them
//! (their dequantized numbers: the f64 meaning of what the fixed-point step evaluates); with
//! `current_reference = "mtpa"` the reference's tables read back, or its own solve on the
//! model ([`mtpa`]).
//! Must not: use the IR's nodes, the quantizer, the interpreter or any fixed-point code.
//! The reference is the independent second implementation the compiled controller is
//! compared against: against the stored tables, the difference is the fixed-point
//! arithmetic only (what `pmsmc check` bounds); against the model, it adds the tables'
//! representation error.
//!
//! Choices where `docs/controllers.md` leaves room (each also marked `CHOICE` below):
//! - `theta` is not clamped (it is periodic, a binary angle at run time): it is reduced to
//!   `[0, 2pi)`.
//! - A controller named in `spec.emit` whose spec section is missing is treated as not
//!   emitted (the spec loader refuses such a spec; `Reference::new` does not panic).
//! - When the current controller is not emitted, the outputs `vd`, `vq` are the applied
//!   voltage (`vd/vq_applied` after clamping), the voltage the model step used.
//! - "Grid point nearest (0, 0)": per axis the node with the smallest |value|; on a tie the
//!   lower index (the more negative current).

pub mod mtpa;
pub mod tables;

use pmsmc::model::BehaviorModel;
use pmsmc::spec::{
    CurrentController, FeedForward, LimitPriority, ModelVoltage, Range, Ranges, Spec,
    TorqueController, D_FIRST_SHARE,
};
use std::f64::consts::TAU;
pub use tables::Tables;

/// The inputs of one control step, SI units, theta in electrical rad. Inputs a configuration
/// does not use are ignored (see `docs/controllers.md`, "Inputs").
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefInputs {
    /// Measured d-axis current, A.
    pub id: f64,
    /// Measured q-axis current, A.
    pub iq: f64,
    /// Electrical rotor angle in the frame of the tables, rad.
    pub theta: f64,
    /// Electrical angular speed, rad/s.
    pub omega: f64,
    /// Torque command, Nm (torque-ripple controller emitted).
    pub torque_ref: f64,
    /// Current commands, A (torque-ripple controller not emitted).
    pub id_ref: f64,
    pub iq_ref: f64,
    /// The voltage the user's own current loop applies, V (current controller not emitted).
    pub vd_applied: f64,
    pub vq_applied: f64,
    /// The measured DC link, V, where the spec measures it (`[sensors]`
    /// `dc_link_v_per_count`; clamped to `[dc_link_min_v, full scale]`); otherwise ignored
    /// (`inverter.dc_link_v`).
    pub vdc: f64,
}

/// The state carried from step k to k+1 (`docs/controllers.md`, "State").
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefState {
    /// Behavior-model current `i_MB[k]`, A.
    pub id_model: f64,
    pub iq_model: f64,
    /// Torque PI integrator, A.
    pub torque_integ: f64,
    /// Current PI integrators, V.
    pub vd_integ: f64,
    pub vq_integ: f64,
    /// `i*[k-1]`, the previous command, A: due at this instant without a delay, due at the
    /// next sample with `delay_samples = 1`.
    pub id_ref_prev: f64,
    pub iq_ref_prev: f64,
    /// `i*[k-2]`, the command due at this instant with `delay_samples = 1`, A.
    pub id_ref_due: f64,
    pub iq_ref_due: f64,
    /// The torque command taken at the previous sample (with `ranges.torque_step_nm`), Nm.
    pub torque_ref_prev: f64,
    /// The model current of the previous sample (model tracking with a delay), A.
    pub id_model_prev: f64,
    pub iq_model_prev: f64,
}

/// The outputs of one control step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefOutputs {
    /// The limited voltage command, V (the applied voltage when the current controller is not
    /// emitted).
    pub vd: f64,
    pub vq: f64,
    /// The current command of this step, A.
    pub id_ref: f64,
    pub iq_ref: f64,
    /// Torque estimate T(`i_MB[k]`, theta), Nm.
    pub torque_est: f64,
    /// `i_MB[k]`, the model current the torque estimate was taken at, A.
    pub id_model: f64,
    pub iq_model: f64,
    /// Whether the voltage was limited this step (the anti-windup held the integrators).
    pub limited: bool,
    /// `|v|` before the limit, V (for tests near the limit).
    pub v_mag: f64,
    /// The status word (`controller.emit` has `"status"`): bit `k` set when the `k`-th
    /// clamped input (id, iq, omega, then torque_ref or id_ref and iq_ref, then vd_applied
    /// and vq_applied where they are inputs; the angle is not clamped) lies outside its
    /// declared range. Computed whether or not the program emits it.
    pub status: u32,
}

/// The f64 reference controller: spec constants and the tables it reads.
#[derive(Clone, Debug)]
pub struct Reference {
    tables: Tables,
    /// The grid of the model current (its clamp) and its reset node.
    id_axis: pmsmc::model::Axis,
    iq_axis: pmsmc::model::Axis,
    /// Phase resistance, ohm.
    r: f64,
    /// Sampling period, s.
    ts: f64,
    /// Vdc / sqrt(3), V.
    vmax: f64,
    ranges: Ranges,
    /// The command rate limit, A per sample.
    step: f64,
    torque: Option<TorqueController>,
    current: Option<CurrentController>,
    /// Dead time, s, and the band of its sign, A.
    dead_time: (f64, f64),
    vdc_v: f64,
    /// A measured DC link: its lowest and highest reading, V.
    bus: Option<(f64, f64)>,
    /// The `"mtpa"` current reference: its limits, the torque at the current limit, and
    /// whether the step saturates the torque (and flags it).
    mtpa: Option<(mtpa::Limits, f64, bool)>,
    /// The model (the `"mtpa"` reference's own solve, on [`Tables::Model`]).
    model: Box<BehaviorModel>,
    /// The map depends on the angle (the program has an angle input).
    has_angle: bool,
    /// Samples between the measurement and the voltage's application (0 or 1).
    delay: u32,
}

fn clamp_to(x: f64, r: Range) -> f64 {
    x.clamp(r.lo, r.hi)
}

impl Reference {
    /// The reference on the exact behavior model.
    pub fn new(spec: &Spec, model: &BehaviorModel) -> Reference {
        Reference::with_tables(spec, model, Tables::model(model, spec.ts))
    }

    /// The spec's DC link, `inverter.dc_link_v`, V.
    pub fn vdc(&self) -> f64 {
        self.vdc_v
    }

    /// The reference on the given tables (`Tables::compiled(&program)` for what a program
    /// stores).
    pub fn with_tables(spec: &Spec, model: &BehaviorModel, tables: Tables) -> Reference {
        // CHOICE: a controller in `emit` without its spec section counts as not emitted.
        let torque = if spec.emit.torque_ripple {
            spec.torque_controller
        } else {
            None
        };
        let current = if spec.emit.current {
            spec.current_controller
        } else {
            None
        };
        let bus = spec
            .sensors
            .and_then(|s| s.dc_link)
            .filter(|_| spec.pwm.is_none())
            .map(|d| (d.min_v, d.max_v));
        let mtpa = torque
            .and_then(|_| mtpa::Limits::new(spec, model))
            .map(|l| {
                let solve = mtpa::Solve::new(model, l);
                let t_hi = spec.ranges.torque.hi;
                let cap = solve.torque_cap(t_hi);
                let w_max = spec.ranges.omega.lo.abs().max(spec.ranges.omega.hi.abs());
                let saturates = cap < t_hi
                    || match &tables {
                        Tables::Compiled(_) => tables.has("torque_max"),
                        Tables::Model { .. } => !solve.feasible(cap, w_max),
                    };
                (l, cap, saturates)
            });
        Reference {
            bus,
            mtpa,
            model: Box::new(model.clone()),
            tables,
            id_axis: model.id.clone(),
            iq_axis: model.iq.clone(),
            r: spec.resistance,
            ts: spec.ts,
            vmax: spec.vmax(),
            ranges: spec.ranges,
            step: pmsmc::controller::current_step(spec, model),
            torque,
            current,
            delay: spec.delay_samples,
            dead_time: (spec.dead_time, spec.dead_time_band),
            vdc_v: spec.vdc,
            has_angle: model.theta.len > 1,
        }
    }

    pub fn tables(&self) -> &Tables {
        &self.tables
    }
    /// Sampling period, s.
    pub fn ts(&self) -> f64 {
        self.ts
    }
    /// Voltage limit Vdc / sqrt(3), V.
    pub fn vmax(&self) -> f64 {
        self.vmax
    }
    pub fn emits_torque_ripple(&self) -> bool {
        self.torque.is_some()
    }
    pub fn emits_current(&self) -> bool {
        self.current.is_some()
    }

    /// The model current's range per axis: the grid and the declared range together (the
    /// model follows the plant out of the grid; the tables continue as constants there).
    fn model_ranges(&self) -> [Range; 2] {
        let (a, b) = (&self.id_axis, &self.iq_axis);
        let rg = &self.ranges;
        [
            Range {
                lo: a.start.min(rg.id.lo),
                hi: a.end().max(rg.id.hi),
            },
            Range {
                lo: b.start.min(rg.iq.lo),
                hi: b.end().max(rg.iq.hi),
            },
        ]
    }

    /// The state at reset: all zero (the model current clamped to its range).
    pub fn reset_state(&self) -> RefState {
        let rg = &self.ranges;
        let mr = self.model_ranges();
        RefState {
            id_model: clamp_to(0.0, mr[0]),
            iq_model: clamp_to(0.0, mr[1]),
            torque_integ: clamp_to(0.0, self.integ_range()),
            vd_integ: 0.0,
            vq_integ: 0.0,
            id_ref_prev: clamp_to(0.0, rg.id),
            iq_ref_prev: clamp_to(0.0, rg.iq),
            id_ref_due: clamp_to(0.0, rg.id),
            iq_ref_due: clamp_to(0.0, rg.iq),
            torque_ref_prev: clamp_to(0.0, rg.torque),
            id_model_prev: clamp_to(0.0, mr[0]),
            iq_model_prev: clamp_to(0.0, mr[1]),
        }
    }

    /// Whether the torque controller adds the torque-inversion feed-forward.
    fn inversion(&self) -> bool {
        self.torque.is_some_and(|t| t.inversion)
    }

    /// The torque integrator's range: the q-axis range, or with the inversion (a correction
    /// to it) plus or minus the range's width.
    fn integ_range(&self) -> Range {
        let q = self.ranges.iq;
        if self.inversion() {
            Range {
                lo: -(q.hi - q.lo),
                hi: q.hi - q.lo,
            }
        } else {
            q
        }
    }

    /// One control step: returns the outputs of step k and replaces `st` by the state k+1.
    pub fn step(&self, st: &mut RefState, inp: &RefInputs) -> RefOutputs {
        let t = &self.tables;
        let rg = &self.ranges;
        let r = self.r;
        let ts = self.ts;
        // the DC link: the measured one (clamped to its range) or the spec's; the circle limit
        // follows a measured bus
        let (vdc, vmax) = match self.bus {
            Some((lo, hi)) => {
                let v = inp.vdc.clamp(lo, hi);
                (v, v / 3f64.sqrt())
            }
            None => (self.vdc_v, self.vmax),
        };

        // Inputs, clamped to their declared ranges. CHOICE: theta is reduced, not clamped.
        let id = clamp_to(inp.id, rg.id);
        let iq = clamp_to(inp.iq, rg.iq);
        let theta = inp.theta.rem_euclid(TAU);
        let omega = clamp_to(inp.omega, rg.omega);
        // The angle `n` samples ahead. The voltage computed now acts over [k + d, k + d + 1].
        let d = self.delay as f64;
        let ahead = |n: f64| theta + n * omega * ts;
        let (th_est, th_v, th_cmd) = (ahead(d), ahead(d + 0.5), ahead(d + 1.0));

        // 1. Torque estimate at the model current (the current at k + d).
        let x = [st.id_model, st.iq_model];
        let torque_est = t.eval_unsliced("torque", x[0], x[1], th_est);

        // 2. Torque-ripple controller: the PI's unlimited command.
        let mut next = *st;
        let mut saturated = false;
        let (cmd, kp_e, iq_ff) = match &self.torque {
            Some(tc) => {
                let mut t_ref = clamp_to(inp.torque_ref, rg.torque);
                if let Some(s) = rg.torque_step {
                    t_ref = clamp_to(
                        st.torque_ref_prev + (t_ref - st.torque_ref_prev).clamp(-s, s),
                        rg.torque,
                    );
                    next.torque_ref_prev = t_ref;
                }
                // the current reference: the constant id*, or with "mtpa" the command within
                // the envelope at the speed scaled to the reference bus, id* from the tables
                // at the command, the feed-forward at (the command within the envelope, id*)
                let (t_lim, id_star) = match &self.mtpa {
                    Some((l, cap, flags)) => {
                        let u = omega.abs() * l.vref / vdc;
                        let solve = mtpa::Solve::new(&self.model, *l);
                        let t_max = t.envelope(u, *cap, &solve);
                        saturated = *flags && t_ref > t_max;
                        (t_ref.min(t_max), t.d_axis(t_ref, u, *cap, &solve))
                    }
                    None => (t_ref, tc.id_ref),
                };
                let e_t = t_lim - torque_est;
                // the feed-forward: the current whose torque is the command where it is due
                let ff = match (&self.mtpa, tc.inversion) {
                    (_, false) => 0.0,
                    (Some(_), true) => t.feedforward(id_star, t_lim, th_cmd),
                    (None, true) => t.torque_inverse(tc.id_ref, t_lim, th_cmd),
                };
                let u = ff + tc.kp * e_t + st.torque_integ + tc.ki * ts * e_t;
                (
                    [clamp_to(id_star, rg.id), clamp_to(u, rg.iq)],
                    Some(tc.kp * e_t),
                    ff,
                )
            }
            None => (
                [clamp_to(inp.id_ref, rg.id), clamp_to(inp.iq_ref, rg.iq)],
                None,
                0.0,
            ),
        };
        // The rate limit (with the current controller, which holds the previous command). A
        // constant d-axis command (the torque controller's id*) is its own previous value.
        let constant_id = self.torque.is_some() && self.mtpa.is_none();
        let rr = if constant_id {
            [cmd[0], st.iq_ref_prev]
        } else {
            [st.id_ref_prev, st.iq_ref_prev]
        };
        let (istar, di) = if self.current.is_some() {
            let d = [
                (cmd[0] - rr[0]).clamp(-self.step, self.step),
                (cmd[1] - rr[1]).clamp(-self.step, self.step),
            ];
            (
                [clamp_to(rr[0] + d[0], rg.id), clamp_to(rr[1] + d[1], rg.iq)],
                d,
            )
        } else {
            (cmd, [0.0, 0.0])
        };
        // Tracking anti-windup: the integrator takes what the issued command implies.
        if let Some(kpe) = kp_e {
            next.torque_integ = clamp_to(istar[1] - kpe - iq_ff, self.integ_range());
        }

        // 3. Inverse-model current controller.
        let mut limited = false;
        let mut v_mag = 0.0;
        let (v_app, v_model) = match &self.current {
            Some(cc) => {
                let at = |q: &str| t.eval(q, istar[0], istar[1], th_v);
                let (v_ff, l) = match cc.feedforward {
                    FeedForward::FluxMap => {
                        // the d column multiplies only a d-axis change: with a constant id*
                        // and no compensation it is not needed (nor stored)
                        let d_col = di[0] != 0.0 || cc.compensation;
                        let lz = |q: &str| if d_col { at(q) } else { 0.0 };
                        let l = [
                            [lz("linc_dd_per_ts"), at("linc_dq_per_ts")],
                            [lz("linc_qd_per_ts"), at("linc_qq_per_ts")],
                        ];
                        let ke = [at("ke_d"), at("ke_q")];
                        (
                            [
                                r * istar[0] + l[0][0] * di[0] + l[0][1] * di[1] + omega * ke[0],
                                r * istar[1] + l[1][0] * di[0] + l[1][1] * di[1] + omega * ke[1],
                            ],
                            l,
                        )
                    }
                    FeedForward::Inductance => {
                        let (ld, lq, psi) = (at("ld"), at("lq"), at("psi_m"));
                        (
                            [
                                r * istar[0] + ld / ts * di[0] - omega * lq * istar[1],
                                r * istar[1] + lq / ts * di[1] + omega * (ld * istar[0] + psi),
                            ],
                            [[ld / ts, 0.0], [0.0, lq / ts]],
                        )
                    }
                };
                // the compensated error, at most twice the command rate limit per axis
                let e_max = 2.0 * self.step;
                let c = [
                    (rr[0] - x[0]).clamp(-e_max, e_max),
                    (rr[1] - x[1]).clamp(-e_max, e_max),
                ];
                let v_comp = if cc.compensation {
                    [
                        l[0][0] * c[0] + l[0][1] * c[1],
                        l[1][0] * c[0] + l[1][1] * c[1],
                    ]
                } else {
                    [0.0, 0.0]
                };
                // the command due now: the previous one, or with a delay the one before
                let due = if self.delay == 1 {
                    let due_d = if constant_id { rr[0] } else { st.id_ref_due };
                    [due_d, st.iq_ref_due]
                } else {
                    rr
                };
                let e = [due[0] - id, due[1] - iq];
                let v_fb = [cc.kp_d * e[0] + st.vd_integ, cc.kp_q * e[1] + st.vq_integ];
                // dead-time compensation: Vdc td / Ts per phase with the sign of the
                // commanded phase current (ramped over the band), at the voltage's angle
                let v_dt = if self.dead_time.0 > 0.0 && self.has_angle {
                    let (s, c) = th_v.sin_cos();
                    let i_al = istar[0] * c - istar[1] * s;
                    let i_be = istar[0] * s + istar[1] * c;
                    let r3 = 0.75f64.sqrt();
                    let ph = [i_al, -0.5 * i_al + r3 * i_be, -0.5 * i_al - r3 * i_be];
                    let sg = ph.map(|i| (i / self.dead_time.1).clamp(-1.0, 1.0));
                    let vdt = vdc * self.dead_time.0 / ts;
                    let v_al = 2.0 / 3.0 * vdt * (sg[0] - 0.5 * (sg[1] + sg[2]));
                    let v_be = vdt / 3.0f64.sqrt() * (sg[1] - sg[2]);
                    [v_al * c + v_be * s, v_be * c - v_al * s]
                } else {
                    [0.0, 0.0]
                };
                let v = [
                    v_ff[0] + v_comp[0] + v_fb[0] + v_dt[0],
                    v_ff[1] + v_comp[1] + v_fb[1] + v_dt[1],
                ];
                let mag2 = v[0] * v[0] + v[1] * v[1];
                v_mag = mag2.sqrt();
                limited = mag2 > vmax * vmax;
                // s = min(1, Vmax/|v|), s = 1 at |v| = 0 (|v| <= Vmax there).
                let s = if limited { vmax / v_mag } else { 1.0 };
                if !limited {
                    next.vd_integ = (st.vd_integ + cc.ki_d * ts * e[0]).clamp(-vmax, vmax);
                    next.vq_integ = (st.vq_integ + cc.ki_q * ts * e[1]).clamp(-vmax, vmax);
                }
                next.id_ref_prev = istar[0];
                next.iq_ref_prev = istar[1];
                if self.delay == 1 {
                    next.id_ref_due = rr[0];
                    next.iq_ref_due = rr[1];
                }
                let mut applied = [s * v[0], s * v[1]];
                // the d axis first: vd within a share of the limit, vq within what is left
                if limited && cc.voltage_limit == LimitPriority::DAxisFirst {
                    let d = v[0].clamp(-D_FIRST_SHARE * vmax, D_FIRST_SHARE * vmax);
                    let q = (vmax * vmax - d * d).sqrt();
                    applied = [d, v[1].clamp(-q, q)];
                }
                match cc.model_voltage {
                    ModelVoltage::ModelBased => (
                        applied,
                        [
                            applied[0] - s * v_fb[0] - v_dt[0],
                            applied[1] - s * v_fb[1] - v_dt[1],
                        ],
                    ),
                    ModelVoltage::Applied => {
                        (applied, [applied[0] - v_dt[0], applied[1] - v_dt[1]])
                    }
                }
            }
            None => {
                let a = [
                    inp.vd_applied.clamp(-vmax, vmax),
                    inp.vq_applied.clamp(-vmax, vmax),
                ];
                (a, a)
            }
        };

        // 4. Behavior-model step: forward Euler with Ts Gamma(m), driven by `v_model`.
        let m = |q: &str| t.eval_unsliced(q, x[0], x[1], th_v);
        let g = [
            [m("ts_gamma_dd"), m("ts_gamma_dq")],
            [m("ts_gamma_qd"), m("ts_gamma_qq")],
        ];
        let ke = [m("ke_d"), m("ke_q")];
        let u = [
            v_model[0] - r * x[0] - omega * ke[0],
            v_model[1] - r * x[1] - omega * ke[1],
        ];
        let mr = self.model_ranges();
        // model tracking: while the voltage is limited, a share of the model's error against
        // the measurement (with a delay, against the model's previous value)
        let mut tr = [0.0, 0.0];
        if let Some(cc) = self.current.filter(|c| c.model_tracking > 0.0) {
            let at = if self.delay == 1 {
                next.id_model_prev = x[0];
                next.iq_model_prev = x[1];
                [st.id_model_prev, st.iq_model_prev]
            } else {
                x
            };
            if limited {
                tr = [
                    cc.model_tracking * (id - at[0]),
                    cc.model_tracking * (iq - at[1]),
                ];
            }
        }
        // with the d-axis-first limit the torque integrator does not grow while the voltage is
        // limited
        let d_first = self
            .current
            .is_some_and(|c| c.voltage_limit == LimitPriority::DAxisFirst);
        if limited && d_first && next.torque_integ.abs() > st.torque_integ.abs() {
            next.torque_integ = st.torque_integ;
        }
        next.id_model = clamp_to(x[0] + g[0][0] * u[0] + g[0][1] * u[1] + tr[0], mr[0]);
        next.iq_model = clamp_to(x[1] + g[1][0] * u[0] + g[1][1] * u[1] + tr[1], mr[1]);
        *st = next;

        // The status word, from the inputs and the declared ranges.
        let outside = |x: f64, lo: f64, hi: f64| x < lo || x > hi;
        let mut flags = vec![
            outside(inp.id, rg.id.lo, rg.id.hi),
            outside(inp.iq, rg.iq.lo, rg.iq.hi),
            outside(inp.omega, rg.omega.lo, rg.omega.hi),
        ];
        if self.torque.is_some() {
            flags.push(outside(inp.torque_ref, rg.torque.lo, rg.torque.hi));
        } else {
            flags.push(outside(inp.id_ref, rg.id.lo, rg.id.hi));
            flags.push(outside(inp.iq_ref, rg.iq.lo, rg.iq.hi));
        }
        if self.current.is_none() {
            flags.push(outside(inp.vd_applied, -vmax, vmax));
            flags.push(outside(inp.vq_applied, -vmax, vmax));
        }
        if self.mtpa.is_some_and(|m| m.2) {
            flags.push(saturated);
        }
        let status = flags
            .iter()
            .enumerate()
            .map(|(k, &f)| (f as u32) << k)
            .sum();

        RefOutputs {
            status,
            vd: v_app[0],
            vq: v_app[1],
            id_ref: istar[0],
            iq_ref: istar[1],
            torque_est,
            id_model: x[0],
            iq_model: x[1],
            limited,
            v_mag,
        }
    }
}

/// Test fixtures shared by the reference, plant and closed-loop tests: a synthetic linear
/// motor and a hand-built spec.
#[cfg(test)]
pub(crate) mod fixtures {
    use pmsmc::model::{AngleAxis, Axis, BehaviorModel, FluxMap, Grid3, Source};
    use pmsmc::spec::*;
    use std::path::PathBuf;

    pub const PSI: f64 = 0.1;
    pub const LD: f64 = 0.5e-3;
    pub const LQ: f64 = 1.0e-3;
    pub const POLE_PAIRS: u32 = 4;
    pub const R: f64 = 0.05;

    /// psi_d = Psi + Ld id, psi_q = Lq iq, constant over theta; id, iq in -40..40 A step 20,
    /// 12 positions. No torque column (derived from the fluxes).
    pub fn linear_model() -> BehaviorModel {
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
        let mut psi_d = Grid3::zeros("psi_d", "Vs", dims);
        let mut psi_q = Grid3::zeros("psi_q", "Vs", dims);
        for a in 0..5 {
            for b in 0..5 {
                for c in 0..12 {
                    psi_d.set(a, b, c, PSI + LD * id.node(a));
                    psi_q.set(a, b, c, LQ * iq.node(b));
                }
            }
        }
        let map = FluxMap {
            source: Source {
                file: PathBuf::from("linear.csv"),
                rows: 300,
                fnv64: 0,
            },
            id,
            iq,
            theta,
            psi_d,
            psi_q,
            torque: None,
        };
        BehaviorModel::derive(&map, POLE_PAIRS).expect("the linear motor is consistent")
    }

    fn col(name: &str, unit: &str) -> Column {
        Column {
            name: name.into(),
            unit: unit.into(),
            to_si: 1.0,
            spec_line: 0,
        }
    }

    /// Both controllers, flux-map feed-forward, compensation on; Ts = 100 us, Vdc = 600 V.
    pub fn spec() -> Spec {
        Spec {
            path: PathBuf::from("pmsmc.toml"),
            name: "linear test motor".into(),
            prefix: "lin".into(),
            emit: Emit {
                torque_ripple: true,
                current: true,
                status: false,
            },
            tables: TableSource {
                file: PathBuf::from("linear.csv"),
                format: TableFormat::Csv,
                point_column: None,
                columns: Columns {
                    id: col("id", "A"),
                    iq: col("iq", "A"),
                    theta: Some(col("theta", "rad")),
                    theta_frame: AngleFrame::Electrical,
                    theta_offset: 0.0,
                    psi_d: col("psi_d", "Vs"),
                    psi_q: col("psi_q", "Vs"),
                    torque: None,
                },
                snap_current: 0.0,
                snap_angle: 0.0,
                duplicates: DuplicateRule::Error,
                periodicity_tolerance: 0.0,
            },
            pole_pairs: POLE_PAIRS,
            resistance: R,
            ts: 100e-6,
            delay_samples: 0,
            vdc: 600.0,
            limit: VoltageLimit::Circle,
            dead_time: 0.0,
            dead_time_band: 2.0,
            ranges: Ranges {
                id: Range {
                    lo: -40.0,
                    hi: 40.0,
                },
                iq: Range {
                    lo: -40.0,
                    hi: 40.0,
                },
                omega: Range {
                    lo: -3000.0,
                    hi: 3000.0,
                },
                torque: Range {
                    lo: -30.0,
                    hi: 30.0,
                },
                current_step: None,
                torque_step: None,
            },
            torque_controller: Some(TorqueController {
                kp: 0.5,
                ki: 2000.0,
                id_ref: 0.0,
                reference: CurrentReference::Constant,
                inversion: false,
            }),
            current_controller: Some(CurrentController {
                feedforward: FeedForward::FluxMap,
                compensation: true,
                model_voltage: ModelVoltage::ModelBased,
                model_tracking: 0.0,
                voltage_limit: LimitPriority::Radial,
                kp_d: 1.0,
                kp_q: 1.0,
                ki_d: 100.0,
                ki_q: 100.0,
            }),
            target: Target {
                name: "generic".into(),
                word_bits: 32,
                table_bits: 16,
                mul_64: true,
                hardware_divide: true,
                fpu: false,
                optimize: Optimize::Size,
                table_bytes_max: None,
                tables: pmsmc::spec::TableForms::Auto,
            },
            budget: Budget::defaults(600.0 / 3f64.sqrt(), 40.0, 30.0),
            model: ModelOptions::default(),
            hls: None,
            sensors: None,
            pwm: None,
            spans: Default::default(),
        }
    }

    /// Current control only.
    pub fn current_only_spec() -> Spec {
        let mut s = spec();
        s.emit.torque_ripple = false;
        s
    }

    /// Textbook linear-dq steady-state voltages, R i + omega J psi.
    pub fn textbook_voltage(id: f64, iq: f64, omega: f64) -> [f64; 2] {
        [R * id - omega * LQ * iq, R * iq + omega * (PSI + LD * id)]
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::*;
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    /// A steady state at (id, iq): model, command and measurement all at the same current.
    fn steady(id: f64, iq: f64) -> RefState {
        RefState {
            id_model: id,
            iq_model: iq,
            id_ref_prev: id,
            iq_ref_prev: iq,
            ..RefState::default()
        }
    }

    fn inputs(id: f64, iq: f64, theta: f64, omega: f64) -> RefInputs {
        RefInputs {
            id,
            iq,
            theta,
            omega,
            id_ref: id,
            iq_ref: iq,
            ..RefInputs::default()
        }
    }

    #[test]
    fn reset_state_is_zero_with_the_model_at_zero_current() {
        let model = linear_model();
        let r = Reference::new(&current_only_spec(), &model);
        let st = r.reset_state();
        assert_eq!(st, RefState::default());
        // A grid without a node at 0 (id -30, -10, 10, 30; iq from 5): the model current's
        // range is the grid and the declared range together, and it starts at 0 A.
        let mut m2 = model.clone();
        m2.id.start = -30.0;
        m2.id.len = 4;
        m2.iq.start = 5.0;
        let r2 = Reference::new(&current_only_spec(), &m2);
        let st2 = r2.reset_state();
        assert_eq!((st2.id_model, st2.iq_model), (0.0, 0.0));
        assert_eq!(r2.model_ranges()[1].lo, r2.ranges.iq.lo.min(5.0));
    }

    #[test]
    fn steady_state_flux_map_ff_is_textbook_voltage() {
        let model = linear_model();
        let spec = current_only_spec();
        let r = Reference::new(&spec, &model);
        for &(id, iq, theta, omega) in &[
            (-13.7, 27.3, 1.234, 1200.0),
            (0.0, 20.0, 0.0, 419.0),
            (-35.0, -12.5, 5.9, -800.0),
            (7.5, 33.3, 3.3, 2500.0),
        ] {
            let mut st = steady(id, iq);
            let out = r.step(&mut st, &inputs(id, iq, theta, omega));
            let want = textbook_voltage(id, iq, omega);
            assert!(rel(out.vd, want[0]) < 1e-9, "vd {} vs {}", out.vd, want[0]);
            assert!(rel(out.vq, want[1]) < 1e-9, "vq {} vs {}", out.vq, want[1]);
            assert_eq!((out.id_ref, out.iq_ref), (id, iq));
            assert_eq!((out.id_model, out.iq_model), (id, iq));
            // The integrators see zero error.
            assert_eq!((st.vd_integ, st.vq_integ), (0.0, 0.0));
            // Compensation is zero: the same step without it gives the same voltage.
            let mut s2 = spec.clone();
            s2.current_controller.as_mut().unwrap().compensation = false;
            let out2 = Reference::new(&s2, &model)
                .step(&mut steady(id, iq), &inputs(id, iq, theta, omega));
            assert_eq!((out.vd, out.vq), (out2.vd, out2.vq));
            // The inductance form gives the same voltages for the linear motor.
            let mut s3 = spec.clone();
            s3.current_controller.as_mut().unwrap().feedforward = FeedForward::Inductance;
            let out3 = Reference::new(&s3, &model)
                .step(&mut steady(id, iq), &inputs(id, iq, theta, omega));
            assert!(
                rel(out3.vd, want[0]) < 1e-9,
                "inductance vd {} vs {}",
                out3.vd,
                want[0]
            );
            assert!(
                rel(out3.vq, want[1]) < 1e-9,
                "inductance vq {} vs {}",
                out3.vq,
                want[1]
            );
            // The model stays where it is, up to the Euler step's R (x - i*) = 0 residual.
            assert!((st.id_model - id).abs() < 1e-9 && (st.iq_model - iq).abs() < 1e-9);
        }
    }

    #[test]
    fn feedforward_and_compensation_are_dead_beat_for_the_model() {
        // Linear motor at standstill: the model reaches the new command in one step except
        // for the Euler resistance term Ts R/L (i* - x).
        let model = linear_model();
        let mut spec = current_only_spec();
        spec.vdc = 1e6;
        let r = Reference::new(&spec, &model);
        let mut st = steady(0.0, 0.0);
        st.id_model = -2.0; // the model lags the command: compensation acts
        let mut inp = inputs(0.0, 0.0, 0.7, 0.0);
        inp.iq_ref = 10.0;
        r.step(&mut st, &inp);
        assert!((st.iq_model - 10.0).abs() < 1e-9 + spec.ts * R / LQ * 10.0);
        assert!((st.id_model - 0.0).abs() < 1e-9 + spec.ts * R / LD * 2.0);
        assert_eq!((st.id_ref_prev, st.iq_ref_prev), (0.0, 10.0));
    }

    #[test]
    fn voltage_limit_keeps_direction_and_holds_integrators() {
        let model = linear_model();
        let mut big = current_only_spec();
        big.vdc = 1e9; // no limit: the raw sum
        let small = current_only_spec();
        let vmax = small.vmax();
        let (rb, rs) = (Reference::new(&big, &model), Reference::new(&small, &model));
        let mut st0 = steady(0.0, 0.0);
        st0.vd_integ = 3.0;
        st0.vq_integ = -2.0;
        st0.id_model = 5.0;
        let mut inp = inputs(1.0, -1.0, 2.0, 1500.0);
        inp.id_ref = -30.0;
        inp.iq_ref = 35.0;
        let (mut sb, mut ss) = (st0, st0);
        let vb = rb.step(&mut sb, &inp);
        let vs = rs.step(&mut ss, &inp);
        let mb = vb.vd.hypot(vb.vq);
        assert!(mb > 1.5 * vmax, "the command must be large: {mb}");
        let ms = vs.vd.hypot(vs.vq);
        assert!(rel(ms, vmax) < 1e-9, "|v| = {ms}, Vmax = {vmax}");
        assert!(rel(vs.vd, vb.vd * vmax / mb) < 1e-9);
        assert!(rel(vs.vq, vb.vq * vmax / mb) < 1e-9);
        // Limited: the integrators hold. Unlimited: they integrate.
        assert_eq!((ss.vd_integ, ss.vq_integ), (3.0, -2.0));
        assert_ne!((sb.vd_integ, sb.vq_integ), (3.0, -2.0));
        // The model was driven by the limited voltage.
        assert_ne!(ss.iq_model, sb.iq_model);
        // A small command is not limited.
        let mut st = steady(0.0, 0.0);
        let out = rs.step(&mut st, &inputs(0.0, 0.0, 0.0, 0.0));
        assert_eq!((out.vd, out.vq), (0.0, 0.0));
    }

    #[test]
    fn inputs_are_clamped_to_the_declared_ranges() {
        let model = linear_model();
        let spec = current_only_spec();
        let r = Reference::new(&spec, &model);
        let mut a = steady(0.0, 0.0);
        let mut b = steady(0.0, 0.0);
        let mut inp = inputs(0.0, 0.0, 0.0, 9000.0);
        inp.iq_ref = 100.0;
        inp.id_ref = -100.0;
        let oa = r.step(&mut a, &inp);
        inp.omega = 3000.0;
        inp.iq_ref = 40.0;
        inp.id_ref = -40.0;
        let ob = r.step(&mut b, &inp);
        // the status word tells the two apart: omega, id_ref and iq_ref (bits 2, 3, 4 of the
        // current controller's inputs id, iq, omega, id_ref, iq_ref) were clamped in the first
        assert_eq!((oa.status, ob.status), (0b11100, 0));
        assert_eq!(RefOutputs { status: 0, ..oa }, ob);
        assert_eq!(a, b);
        assert_eq!((oa.id_ref, oa.iq_ref), (-40.0, 40.0));
    }

    #[test]
    fn torque_inversion_gives_the_current_of_the_commanded_torque() {
        let model = linear_model();
        let mut spec = fixtures::spec();
        spec.torque_controller.as_mut().unwrap().inversion = true;
        spec.delay_samples = 1;
        let r = Reference::new(&spec, &model);
        let mut st = r.reset_state();
        let mut inp = inputs(0.0, 0.0, 1.0, 500.0);
        inp.torque_ref = 12.0;
        // the model at the command: the PI's error is zero only at a steady point; take the
        // first step from reset, where the integrator is 0 and the PI adds kp e + ki ts e
        let out = r.step(&mut st, &inp);
        let e = 12.0 - out.torque_est;
        let ff = out.iq_ref - 0.5 * e - 2000.0 * spec.ts * e;
        let th = 1.0 + 2.0 * 500.0 * spec.ts; // two samples ahead with the delay
        let t = model.eval(&model.torque, 0.0, ff, th);
        assert!((t - 12.0).abs() < 1e-6, "T(ff) = {t}");
        // the integrator holds only the PI's share
        assert!(rel(st.torque_integ, 2000.0 * spec.ts * e) < 1e-9);
    }

    #[test]
    fn torque_pi_integrator_tracks_the_issued_command() {
        let model = linear_model();
        let spec = fixtures::spec();
        let r = Reference::new(&spec, &model);
        let mut st = r.reset_state();
        let mut inp = inputs(0.0, 0.0, 0.0, 0.0);
        inp.torque_ref = 1e6; // clamped to 30 Nm
        inp.id_ref = 7.0; // ignored: the torque controller sets id_ref
        let out = r.step(&mut st, &inp);
        let e = 30.0;
        assert!(rel(st.torque_integ, 2000.0 * spec.ts * e) < 1e-12);
        assert!(rel(out.iq_ref, 0.5 * e + st.torque_integ) < 1e-12);
        assert_eq!(out.id_ref, 0.0);
        // Held far from the command (the model at 0 A), the command stops at iq_hi and the
        // integrator tracks it (tracking anti-windup): iq_hi - Kp e, no wind-up beyond.
        for _ in 0..1000 {
            st.id_model = 0.0;
            st.iq_model = 0.0;
            let o = r.step(&mut st, &inp);
            assert!(o.iq_ref <= 40.0);
        }
        assert!(
            (st.torque_integ - (40.0 - 0.5 * e)).abs() < 1e-9,
            "{}",
            st.torque_integ
        );
    }

    #[test]
    fn without_current_controller_the_applied_voltage_drives_the_model() {
        let model = linear_model();
        let mut spec = fixtures::spec();
        spec.emit.current = false;
        let r = Reference::new(&spec, &model);
        let mut st = r.reset_state();
        let mut inp = inputs(0.0, 0.0, 0.0, 0.0);
        inp.vd_applied = 0.0;
        inp.vq_applied = 1e4; // clamped to Vmax
        let out = r.step(&mut st, &inp);
        assert_eq!(out.vq, spec.vmax());
        assert!(rel(st.iq_model, spec.ts / LQ * spec.vmax()) < 1e-9);
        assert_eq!(
            (st.vd_integ, st.vq_integ, st.id_ref_prev, st.iq_ref_prev),
            (0.0, 0.0, 0.0, 0.0)
        );
    }
}
