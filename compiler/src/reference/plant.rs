//! A simple float PMSM plant for closed-loop traces.
//!
//! The plant uses the full-precision f64 tables of the FEA behavior model (not the
//! controller's quantized tables) and deliberately not the controller's discretization:
//!
//! - state: the current `i = (id, iq)`; the rotor turns at a constant electrical speed
//!   `omega` (a speed-controlled dynamometer), `theta(t) = theta_k + omega (t - t_k)` inside
//!   the sample;
//! - dynamics: `di/dt = Linc(i, theta)^-1 (v - k_R R i - omega ke(i, theta))`, with `Linc`
//!   interpolated from the `l_dd`, `l_dq`, `l_qd`, `l_qq` tables and inverted at the point
//!   (the controller's model instead interpolates the node-wise inverse `Gamma` and takes one
//!   forward-Euler step per sample);
//! - integration: classical RK4 over `N` substeps per sample (default 8), the voltage held
//!   constant over the sample (zero-order hold);
//! - torque: the torque table at the actual current and angle;
//! - `k_R`: a resistance scale factor (temperature drift, modelling error), default 1.
//!
//! Current outside the table grid: the tables clamp the current to the grid (the state
//! itself is not clamped), so beyond the grid the plant continues with the edge values of
//! inductance, back-EMF and torque. That is fine for a simple plant; keep operating points
//! inside the grid when the numbers matter.

use crate::model::BehaviorModel;
use std::f64::consts::TAU;

/// The plant's current and torque at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantState {
    /// A
    pub id: f64,
    pub iq: f64,
    /// Nm, from the torque table at (id, iq, theta).
    pub torque: f64,
}

/// The float plant; see the module documentation.
#[derive(Clone, Debug)]
pub struct Plant {
    model: BehaviorModel,
    /// Nominal phase resistance, ohm.
    resistance: f64,
    resistance_scale: f64,
    /// Sampling period, s.
    ts: f64,
    substeps: usize,
    id: f64,
    iq: f64,
    /// Electrical angle of the last instant the plant was at (for `state()`'s torque), rad.
    theta: f64,
}

impl Plant {
    /// A plant at zero current and angle, with 8 RK4 substeps and resistance scale 1.
    pub fn new(model: &BehaviorModel, resistance: f64, ts: f64) -> Plant {
        Plant {
            model: model.clone(),
            resistance,
            resistance_scale: 1.0,
            ts,
            substeps: 8,
            id: 0.0,
            iq: 0.0,
            theta: 0.0,
        }
    }

    /// RK4 substeps per sample (at least 1; 0 is taken as 1).
    pub fn with_substeps(mut self, n: usize) -> Plant {
        self.substeps = n.max(1);
        self
    }

    /// The plant's resistance is `k` times the nominal one.
    pub fn with_resistance_scale(mut self, k: f64) -> Plant {
        self.resistance_scale = k;
        self
    }

    pub fn ts(&self) -> f64 {
        self.ts
    }

    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Current and torque now (torque at the last angle the plant was at, initially 0 rad).
    pub fn state(&self) -> PlantState {
        PlantState {
            id: self.id,
            iq: self.iq,
            torque: self.torque_at(self.id, self.iq, self.theta),
        }
    }

    pub fn set_current(&mut self, id: f64, iq: f64) {
        self.id = id;
        self.iq = iq;
    }

    /// Torque at (id, iq, theta), Nm: the table inside the grid; outside, the table at the
    /// nearest grid point plus the change of `1.5 p (psi_d iq - psi_q id)` with the
    /// linearly extrapolated fluxes.
    pub fn torque_at(&self, id: f64, iq: f64, theta: f64) -> f64 {
        let m = &self.model;
        let t = m.eval(&m.torque, id, iq, theta);
        let (c, d) = self.edge(id, iq);
        if d == [0.0, 0.0] {
            return t;
        }
        let k = 1.5 * m.pole_pairs as f64;
        let (pd0, pq0) = (
            m.eval(&m.psi_d, c[0], c[1], theta),
            m.eval(&m.psi_q, c[0], c[1], theta),
        );
        let (pd, pq) = self.flux_extrapolated(c, d, theta);
        t + k * ((pd * iq - pq * id) - (pd0 * c[1] - pq0 * c[0]))
    }

    /// The nearest grid point and the offset from it (zero inside the grid).
    fn edge(&self, id: f64, iq: f64) -> ([f64; 2], [f64; 2]) {
        let m = &self.model;
        let c = [
            id.clamp(m.id.start, m.id.end()),
            iq.clamp(m.iq.start, m.iq.end()),
        ];
        (c, [id - c[0], iq - c[1]])
    }

    /// Fluxes at `c + d` (c on the grid's boundary), extrapolated with the incremental
    /// inductances at `c`.
    fn flux_extrapolated(&self, c: [f64; 2], d: [f64; 2], theta: f64) -> (f64, f64) {
        let m = &self.model;
        let e = |g: &crate::model::Grid3| m.eval(g, c[0], c[1], theta);
        (
            e(&m.psi_d) + e(&m.l_dd) * d[0] + e(&m.l_dq) * d[1],
            e(&m.psi_q) + e(&m.l_qd) * d[0] + e(&m.l_qq) * d[1],
        )
    }

    /// di/dt at current `i`, angle `theta`, voltage `v`, speed `omega`. Outside the FEA grid
    /// the machine is continued linearly: the fluxes are extrapolated with the incremental
    /// inductances of the nearest grid point (clamping the fluxes instead would make the
    /// flux independent of the current there, an unphysical machine with spurious
    /// equilibria).
    fn derivative(&self, i: [f64; 2], theta: f64, v: [f64; 2], omega: f64) -> [f64; 2] {
        let m = &self.model;
        let (c, d) = self.edge(i[0], i[1]);
        let p = m.position(c[0], c[1], theta);
        let (ldd, ldq, lqd, lqq) = (
            m.l_dd.interp_pos(p),
            m.l_dq.interp_pos(p),
            m.l_qd.interp_pos(p),
            m.l_qq.interp_pos(p),
        );
        // ke = dpsi/dtheta + J psi; outside the grid psi moves with Linc * d.
        let ke_d = m.ke_d.interp_pos(p) - (lqd * d[0] + lqq * d[1]);
        let ke_q = m.ke_q.interp_pos(p) + (ldd * d[0] + ldq * d[1]);
        let r = self.resistance * self.resistance_scale;
        let u = [
            v[0] - r * i[0] - omega * ke_d,
            v[1] - r * i[1] - omega * ke_q,
        ];
        let det = ldd * lqq - ldq * lqd;
        // The interpolated matrix is a convex combination of node matrices that are each
        // positive definite in the sense of `BehaviorModel::derive`; it is not guaranteed
        // invertible in general, so guard against a (near) singular point by dropping the
        // cross terms there.
        if det.abs() > 1e-12 * (ldd * lqq).abs() {
            [
                (lqq * u[0] - ldq * u[1]) / det,
                (ldd * u[1] - lqd * u[0]) / det,
            ]
        } else {
            [u[0] / ldd, u[1] / lqq]
        }
    }

    /// Advance one sample with `(vd, vq)` held, from electrical angle `theta` at the start of
    /// the sample, at electrical speed `omega`. Returns the state at the end of the sample.
    pub fn step(&mut self, vd: f64, vq: f64, theta: f64, omega: f64) -> PlantState {
        let v = [vd, vq];
        let n = self.substeps;
        let h = self.ts / n as f64;
        let mut i = [self.id, self.iq];
        let add = |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
        for k in 0..n {
            let t0 = theta + omega * h * k as f64;
            let th = omega * h;
            let k1 = self.derivative(i, t0, v, omega);
            let k2 = self.derivative(add(i, k1, h / 2.0), t0 + th / 2.0, v, omega);
            let k3 = self.derivative(add(i, k2, h / 2.0), t0 + th / 2.0, v, omega);
            let k4 = self.derivative(add(i, k3, h), t0 + th, v, omega);
            i = [
                i[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                i[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            ];
        }
        self.id = i[0];
        self.iq = i[1];
        self.theta = (theta + omega * self.ts).rem_euclid(TAU);
        self.state()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::fixtures::*;
    use nalgebra::{Matrix2, Vector2};

    /// The exact solution of the linear motor over one sample: di/dt = A i + b.
    fn exact(i0: [f64; 2], v: [f64; 2], omega: f64, t: f64) -> [f64; 2] {
        let a = Matrix2::new(-R / LD, omega * LQ / LD, -omega * LD / LQ, -R / LQ);
        let b = Vector2::new(v[0] / LD, (v[1] - omega * PSI) / LQ);
        let e = (a * t).exp();
        let x = e * Vector2::new(i0[0], i0[1])
            + a.try_inverse().unwrap() * (e - Matrix2::identity()) * b;
        [x[0], x[1]]
    }

    #[test]
    fn zero_voltage_at_standstill_stays_at_zero() {
        let model = linear_model();
        let mut p = Plant::new(&model, R, 100e-6);
        for k in 0..100 {
            let s = p.step(0.0, 0.0, 0.3 * k as f64, 0.0);
            assert_eq!((s.id, s.iq), (0.0, 0.0));
            assert!(s.torque.abs() < 1e-15);
        }
    }

    #[test]
    fn linear_motor_matches_the_exact_solution() {
        let model = linear_model();
        let ts = 100e-6;
        let mut p = Plant::new(&model, R, ts);
        p.set_current(-5.0, 10.0);
        let (v, omega) = ([-12.0, 150.0], 1500.0); // near the steady state, inside the grid
        let mut want = [-5.0, 10.0];
        for k in 0..20 {
            let s = p.step(v[0], v[1], omega * ts * k as f64, omega);
            want = exact(want, v, omega, ts);
            assert!(
                (s.id - want[0]).abs() < 1e-7 * want[0].abs().max(1.0),
                "{} vs {}",
                s.id,
                want[0]
            );
            assert!(
                (s.iq - want[1]).abs() < 1e-7 * want[1].abs().max(1.0),
                "{} vs {}",
                s.iq,
                want[1]
            );
            let t = 1.5 * POLE_PAIRS as f64 * (PSI + (LD - LQ) * s.id) * s.iq;
            assert!((s.torque - t).abs() < 1e-9 * t.abs().max(1.0));
        }
        // Standstill: first-order lag to v / R on each axis.
        let mut p = Plant::new(&model, R, ts).with_substeps(8);
        let s = p.step(1.0, 0.5, 0.0, 0.0);
        let lag = |v: f64, l: f64| v / R * (1.0 - (-R * ts / l).exp());
        assert!((s.id - lag(1.0, LD)).abs() < 1e-12);
        assert!((s.iq - lag(0.5, LQ)).abs() < 1e-12);
    }

    #[test]
    fn rk4_converges_with_substeps() {
        let model = linear_model();
        // A long sample at high speed, so the integration error is well above rounding.
        let ts = 400e-6;
        // Near the steady state (-50.5 V, 238.5 V), so the current stays inside the grid.
        let (v, omega, i0) = ([-45.0, 235.0], 2500.0, [-10.0, 20.0]);
        let want = exact(i0, v, omega, ts);
        let err = |n: usize| {
            let mut p = Plant::new(&model, R, ts).with_substeps(n);
            p.set_current(i0[0], i0[1]);
            let s = p.step(v[0], v[1], 0.0, omega);
            (s.id - want[0]).hypot(s.iq - want[1])
        };
        let errs: Vec<f64> = [2, 4, 8, 16].iter().map(|&n| err(n)).collect();
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            // Fourth order: halving the step divides the error by about 16.
            assert!(ratio > 12.0 && ratio < 20.0, "errors {errs:?}");
        }
        assert!(errs[3] < 1e-6, "errors {errs:?}");
    }

    #[test]
    fn resistance_scale_changes_the_steady_state() {
        let model = linear_model();
        let ts = 100e-6;
        let mut p1 = Plant::new(&model, R, ts);
        let mut p2 = Plant::new(&model, R, ts).with_resistance_scale(1.25);
        for _ in 0..20000 {
            p1.step(0.5, 0.0, 0.0, 0.0);
            p2.step(0.5, 0.0, 0.0, 0.0);
        }
        // Steady state at standstill: id = v / (k R), here inside the grid (10 A and 8 A).
        assert!((p1.state().id - 10.0).abs() < 1e-6, "{:?}", p1.state());
        assert!((p2.state().id - 8.0).abs() < 1e-6, "{:?}", p2.state());
    }
}
