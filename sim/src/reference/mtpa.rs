//! The `"mtpa"` current reference of the torque controller in f64, from docs/controllers.md
//! ("The current reference"): the torque envelope, the least-current and field-weakening
//! d-axis command and the q-axis feed-forward at it, either read from a program's stored
//! tables or solved here on the behavior model.
//!
//! Owns: the reference's own solve on the model (the least current by a search over the
//! current angle, the torque at the current limit as the largest torque on the current
//! circle, the field weakening and the envelope by scans over the current angle along the
//! constant-torque curve), written from that page and independent of
//! `pmsmc::model::operating` and `pmsmc::controller::mtpa`. Must not: read the IR's nodes or
//! call the compiler's solves.

use pmsmc::model::BehaviorModel;
use pmsmc::spec::{Modulation, Spec};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Share of the d-axis span the field-weakening table goes above the least current's id
/// (docs/controllers.md).
pub const FW_ABOVE: f64 = 0.25;

/// The drive's limits of the reference (docs/controllers.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Phase resistance, ohm.
    pub r: f64,
    /// The bus the tables are for: the lowest measured one, or `inverter.dc_link_v`, V.
    pub vref: f64,
    /// `(4/3) vref td / Ts`, V.
    pub dead_time_v: f64,
    /// `(1 - margin)` times the modulator's steady-state limit at `vref`, V.
    pub v_limit: f64,
    pub current_max: f64,
    pub id_span: (f64, f64),
    pub iq_span: (f64, f64),
}

impl Limits {
    /// The limits of `spec`'s `"mtpa"` reference (`None` for the constant reference).
    pub fn new(spec: &Spec, model: &BehaviorModel) -> Option<Limits> {
        let m = spec.torque_controller?.mtpa()?;
        let vref = match spec.sensors.and_then(|s| s.dc_link) {
            Some(d) => d.min_v,
            None => spec.vdc,
        };
        let steady = match spec.pwm.map(|p| p.modulation) {
            Some(Modulation::Sine) => vref / 2.0,
            _ => vref / 3f64.sqrt(),
        };
        let rg = &spec.ranges;
        Some(Limits {
            r: spec.resistance,
            vref,
            dead_time_v: 4.0 / 3.0 * vref * spec.dead_time / spec.ts,
            v_limit: (1.0 - m.voltage_margin) * steady,
            current_max: m.current_max,
            id_span: (
                model.id.start.max(rg.id.lo),
                model.id.end().min(rg.id.hi).min(0.0),
            ),
            iq_span: (
                model.iq.start.max(rg.iq.lo).max(0.0),
                model.iq.end().min(rg.iq.hi),
            ),
        })
    }
}

/// Bisection for the boundary of `ok` on `[a, b]` where `ok(a) != ok(b)` (to 2^-44 of the
/// bracket).
fn bisect(mut a: f64, mut b: f64, ok: impl Fn(f64) -> bool) -> f64 {
    let oa = ok(a);
    for _ in 0..44 {
        let m = 0.5 * (a + b);
        if ok(m) == oa {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// The largest of `f` on `[a, b]`, by a scan of `n` steps and a golden-section search.
fn maximize(a: f64, b: f64, n: usize, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let xs: Vec<f64> = (0..=n).map(|k| a + (b - a) * k as f64 / n as f64).collect();
    let (k, _) = xs
        .iter()
        .map(|&x| f(x))
        .enumerate()
        .max_by(|p, q| p.1.total_cmp(&q.1))
        .expect("samples");
    let (mut lo, mut hi) = (xs[k.saturating_sub(1)], xs[(k + 1).min(n)]);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..40 {
        let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if f(x1) >= f(x2) {
            hi = x2;
        } else {
            lo = x1;
        }
    }
    let x = 0.5 * (lo + hi);
    if f(x) >= f(xs[k]) {
        (x, f(x))
    } else {
        (xs[k], f(xs[k]))
    }
}

/// The reference's own solves on the behavior model.
pub struct Solve<'m> {
    m: &'m BehaviorModel,
    pub l: Limits,
}

impl<'m> Solve<'m> {
    pub fn new(m: &'m BehaviorModel, l: Limits) -> Solve<'m> {
        Solve { m, l }
    }

    /// The mean over the period: the model at its `N` sample angles, averaged.
    pub fn mean_torque(&self, id: f64, iq: f64) -> f64 {
        let n = self.m.theta.len;
        (0..n)
            .map(|c| self.m.eval(&self.m.torque, id, iq, self.m.theta.node(c)))
            .sum::<f64>()
            / n as f64
    }

    /// The largest current magnitude along the angle `beta` (from the q axis towards
    /// negative id) within the spans.
    fn reach(&self, beta: f64) -> f64 {
        let (s, c) = beta.sin_cos();
        let by_d = if s > 1e-12 {
            -self.l.id_span.0 / s
        } else {
            f64::INFINITY
        };
        let by_q = if c > 1e-12 {
            self.l.iq_span.1 / c
        } else {
            f64::INFINITY
        };
        by_d.min(by_q)
    }

    fn at(beta: f64, i: f64) -> (f64, f64) {
        (-i * beta.sin(), i * beta.cos())
    }

    /// The least current magnitude along `beta` with the mean torque `t` (`None` where the
    /// spans end first).
    fn magnitude_for(&self, t: f64, beta: f64) -> Option<f64> {
        let top = self.reach(beta);
        let tq = |i: f64| {
            let (d, q) = Self::at(beta, i);
            self.mean_torque(d, q)
        };
        if tq(top) < t {
            return None;
        }
        // zero current already makes it (zero torque): the bisection needs a bracket
        if tq(0.0) >= t {
            return Some(0.0);
        }
        Some(bisect(0.0, top, |i| tq(i) >= t))
    }

    /// The least current for the mean torque `t > 0`: the smallest magnitude over the
    /// current angle (0 to 90 deg from the q axis).
    pub fn mtpa(&self, t: f64) -> Option<(f64, f64)> {
        let (beta, neg) = maximize(0.0, FRAC_PI_2, 180, |b| {
            -self.magnitude_for(t, b).unwrap_or(f64::INFINITY)
        });
        neg.is_finite().then(|| Self::at(beta, -neg))
    }

    /// The torque at the current limit: the largest mean torque on the circle
    /// `|i| = current_max` within the spans (up to `t_hi`).
    pub fn torque_cap(&self, t_hi: f64) -> f64 {
        let imax = self.l.current_max;
        let (_, t) = maximize(0.0, FRAC_PI_2, 360, |b| {
            let (d, q) = Self::at(b, imax.min(self.reach(b)));
            self.mean_torque(d, q)
        });
        t.min(t_hi)
    }

    /// The steady-state voltage at `(id, iq)` and `w`: the largest `|R i + v_dt i/|i| + w
    /// ke|` over twice the model's angle samples.
    pub fn voltage(&self, id: f64, iq: f64, w: f64) -> f64 {
        let n = self.m.theta.len;
        let mag = id.hypot(iq);
        let (ud, uq) = if mag > 0.0 {
            (id / mag, iq / mag)
        } else {
            (0.0, 0.0)
        };
        let l = &self.l;
        (0..2 * n)
            .map(|j| {
                let th = self.m.theta.offset + TAU * j as f64 / (2 * n) as f64;
                let kd = self.m.eval(&self.m.ke_d, id, iq, th);
                let kq = self.m.eval(&self.m.ke_q, id, iq, th);
                (l.r * id + l.dead_time_v * ud + w * kd)
                    .hypot(l.r * iq + l.dead_time_v * uq + w * kq)
            })
            .fold(0.0, f64::max)
    }

    /// The point of `C(t)` at the current angle `beta`, if the spans reach it.
    fn curve(&self, t: f64, beta: f64) -> Option<(f64, f64)> {
        self.magnitude_for(t, beta).map(|i| Self::at(beta, i))
    }

    /// The largest id of `C(t)` whose voltage at `w` is within the limit: the smallest
    /// current angle with it, by a scan of the angle and a bisection (`None` where no angle
    /// is).
    pub fn weakened(&self, t: f64, w: f64) -> Option<f64> {
        let ok = |b: f64| {
            self.curve(t, b)
                .is_some_and(|(d, q)| self.voltage(d, q, w) <= self.l.v_limit)
        };
        let n = 720;
        let step = FRAC_PI_2 / n as f64;
        // the first reachable angle (the curve's top, its largest id)
        let first = (0..=n).find(|&k| self.curve(t, k as f64 * step).is_some())?;
        if ok(first as f64 * step) {
            let top = bisect(
                (first as f64 - 1.0).max(0.0) * step,
                first as f64 * step,
                |b| self.curve(t, b).is_some(),
            );
            let b = if self.curve(t, top).is_some() {
                top
            } else {
                first as f64 * step
            };
            return self.curve(t, b).map(|p| p.0);
        }
        let k = (first..=n).find(|&k| ok(k as f64 * step))?;
        let b = bisect((k - 1) as f64 * step, k as f64 * step, ok);
        let b = if ok(b) { b } else { k as f64 * step };
        self.curve(t, b).map(|p| p.0)
    }

    /// Whether `C(t)` has a current within both limits at `w`.
    pub fn feasible(&self, t: f64, w: f64) -> bool {
        let n = 360;
        (0..=n).any(|k| {
            let b = FRAC_PI_2 * k as f64 / n as f64;
            self.curve(t, b).is_some_and(|(d, q)| {
                d.hypot(q) <= self.l.current_max && self.voltage(d, q, w) <= self.l.v_limit
            })
        })
    }

    /// The envelope at `w`: the largest torque up to `t_cap` with a current within both
    /// limits, by bisection on the torque (0 where even a torque of `t_cap / 100` is out of
    /// reach).
    pub fn envelope(&self, w: f64, t_cap: f64) -> f64 {
        if self.feasible(t_cap, w) {
            return t_cap;
        }
        // the bracket's low end 1 % of the cap above zero torque: C(0) is the d axis, and
        // near it the scan's angles (a quarter degree apart) miss the curve's weakened
        // stretch
        let lo = 1e-2 * t_cap;
        if !self.feasible(lo, w) {
            return 0.0;
        }
        bisect(lo, t_cap, |t| self.feasible(t, w))
    }

    /// The least current's id at the torque command `t` as the table holds it: 0 (within
    /// the span) at and below zero torque, the current limit's above `t_cap`.
    pub fn id_mtpa_node(&self, t: f64, t_cap: f64) -> f64 {
        let zero = 0f64.clamp(self.l.id_span.0, self.l.id_span.1);
        if t <= 0.0 {
            return zero;
        }
        self.mtpa(t.min(t_cap)).map_or(zero, |p| p.0)
    }

    /// The field-weakening table's value at `(t, w)`, given the envelope `t_max` there:
    /// within it, the largest id within the voltage limit on `C(t)`, at most `FW_ABOVE` of
    /// the d-axis span above the least current's; above it, the value at its edge.
    pub fn id_fw_node(&self, t: f64, w: f64, t_max: f64, t_cap: f64) -> f64 {
        let t = t.max(0.0).min(t_max);
        let above = FW_ABOVE * (self.l.id_span.1 - self.l.id_span.0);
        let m = self.id_mtpa_node(t, t_cap);
        self.weakened(t, w).map_or(m, |id| id.min(m + above))
    }
}
