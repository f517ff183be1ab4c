//! The baselines the proposed controller is measured against, in f64: a conventional
//! synchronous-frame PI current controller with decoupling, and the time-optimal bound of a
//! current step under the voltage limit.
//!
//! Owns: the PI's design from the FEA data's grid means ([`PiDesign`]), the PI itself
//! ([`ConventionalPi`]) and the bound ([`FullVoltage`]). Which bandwidth the PI gets is
//! [`super::tuning`]'s. Must not: use the controller's model,
//! tables or gains; the PI is designed from the raw data through the plant's interpolant,
//! which passes through the data's nodes.

use super::rig::{Action, Command, Controller, Sensed};
use crate::plant::FluxInterp;
use pmsmc::error::Result;
use pmsmc::model::FluxMap;
use serde::Serialize;
use std::f64::consts::TAU;

/// The constant-parameter machine a conventional drive is designed on, and its gains.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PiDesign {
    /// Grid means of the apparent inductances, H, and the magnet flux, Vs.
    pub ld_h: f64,
    pub lq_h: f64,
    pub psi_pm_vs: f64,
    pub r_ohm: f64,
    /// Crossover, rad/s.
    pub wc_rad_s: f64,
    /// `Kp = L wc` (V/A) and `Ki = R wc` (V/(A s)) per axis.
    pub kp_d: f64,
    pub kp_q: f64,
    pub ki: f64,
    /// The circle limit, V.
    pub vmax_v: f64,
    /// The dead-time compensation it is given, the same as the proposed controller's (so the
    /// comparison is of the current control, not of who compensates the inverter): the
    /// voltage lost per phase `Vdc td / Ts`, V (0: none), and the current band of its sign, A.
    pub dead_time_v: f64,
    pub dead_time_band_a: f64,
    /// The compensation's angle is advanced by `omega` times this, s: to the middle of the
    /// interval its voltage applies over, `(delay + 1/2) Ts`, as the proposed controller does.
    pub dead_time_advance_s: f64,
}

impl PiDesign {
    /// From the data at its nodes: `psi_pm` the mean over theta of `psi_d(0, 0)`; `Ld` the
    /// mean over every node with `id != 0` of `(psi_d(id, iq) - psi_d(0, iq)) / id`; `Lq` the
    /// mean over every node with `iq != 0` of `psi_q / iq`, each first averaged over theta.
    /// `psi_d(0, iq)` is the node's value where the grid has `id = 0`, else the plant's
    /// interpolant there (which passes through the nodes). The gains are for the crossover
    /// `wc = 2 pi bandwidth_hz`.
    pub fn from_data(
        map: &FluxMap,
        flux: &FluxInterp,
        r: f64,
        vmax: f64,
        bandwidth_hz: f64,
    ) -> PiDesign {
        let [na, nb, nc] = map.psi_d.dims;
        let avg = |g: &pmsmc::model::Grid3, a: usize, b: usize| {
            (0..nc).map(|c| g.at(a, b, c)).sum::<f64>() / nc.max(1) as f64
        };
        let zero_id = (0..na).find(|&a| map.id.node(a).abs() < 1e-9 * map.id.step.abs().max(1.0));
        let psi_d0 = |b: usize| match zero_id {
            Some(a) => avg(&map.psi_d, a, b),
            None => {
                (0..nc)
                    .map(|c| flux.psi_nominal(0.0, map.iq.node(b), map.theta.node(c))[0])
                    .sum::<f64>()
                    / nc.max(1) as f64
            }
        };
        let (mut ld, mut nd, mut lq, mut nq) = (0.0, 0usize, 0.0, 0usize);
        for b in 0..nb {
            let iq = map.iq.node(b);
            let at0 = psi_d0(b);
            for a in 0..na {
                let id = map.id.node(a);
                if Some(a) != zero_id && id != 0.0 {
                    ld += (avg(&map.psi_d, a, b) - at0) / id;
                    nd += 1;
                }
                if iq.abs() > 1e-9 * map.iq.step.abs().max(1.0) {
                    lq += avg(&map.psi_q, a, b) / iq;
                    nq += 1;
                }
            }
        }
        let ld = ld / nd.max(1) as f64;
        let lq = lq / nq.max(1) as f64;
        let psi = (0..nc)
            .map(|c| flux.psi_nominal(0.0, 0.0, map.theta.node(c))[0])
            .sum::<f64>()
            / nc.max(1) as f64;
        PiDesign {
            ld_h: ld,
            lq_h: lq,
            psi_pm_vs: psi,
            r_ohm: r,
            wc_rad_s: 0.0,
            kp_d: 0.0,
            kp_q: 0.0,
            ki: 0.0,
            vmax_v: vmax,
            dead_time_v: 0.0,
            dead_time_band_a: 1.0,
            dead_time_advance_s: 0.0,
        }
        .with_bandwidth(bandwidth_hz)
    }

    /// The same machine with the gains for the crossover `wc = 2 pi hz`: `Kp = L wc`,
    /// `Ki = R wc`.
    pub fn with_bandwidth(self, hz: f64) -> PiDesign {
        let wc = TAU * hz;
        PiDesign {
            wc_rad_s: wc,
            kp_d: self.ld_h * wc,
            kp_q: self.lq_h * wc,
            ki: self.r_ohm * wc,
            ..self
        }
    }

    /// The crossover, Hz.
    pub fn bandwidth_hz(&self) -> f64 {
        self.wc_rad_s / TAU
    }
}

/// The synchronous-frame PI with decoupling: per axis `v = Kp e + integ + v_dec`,
/// `v_dec = (-omega Lq iq, omega (Ld id + psi_pm))` on the measured current, the circle limit
/// `|v| <= Vmax` (scaled along the command), and conditional integration (the integrators
/// hold while limited). `e = i* - i_measured`; `i*` the command of the sample.
#[derive(Clone, Debug)]
pub struct ConventionalPi {
    d: PiDesign,
    ts: f64,
    integ: [f64; 2],
}

impl ConventionalPi {
    pub fn new(d: PiDesign, ts: f64) -> ConventionalPi {
        ConventionalPi {
            d,
            ts,
            integ: [0.0; 2],
        }
    }
}

impl Controller for ConventionalPi {
    fn step(&mut self, s: &Sensed, c: &Command) -> Result<Action> {
        let d = &self.d;
        let e = [c.id - s.id, c.iq - s.iq];
        let dec = [
            -s.omega * d.lq_h * s.iq,
            s.omega * (d.ld_h * s.id + d.psi_pm_vs),
        ];
        let at = s.theta + s.omega * d.dead_time_advance_s;
        let comp = dead_time_dq(d.dead_time_v, d.dead_time_band_a, [c.id, c.iq], at);
        let v = [
            d.kp_d * e[0] + self.integ[0] + dec[0] + comp[0],
            d.kp_q * e[1] + self.integ[1] + dec[1] + comp[1],
        ];
        let m = v[0].hypot(v[1]);
        let v = if m > d.vmax_v {
            [v[0] * d.vmax_v / m, v[1] * d.vmax_v / m]
        } else {
            for (x, e) in self.integ.iter_mut().zip(e) {
                *x = (*x + d.ki * self.ts * e).clamp(-d.vmax_v, d.vmax_v);
            }
            v
        };
        Ok(Action::voltage(v, c.id, c.iq))
    }
}

/// The usual dead-time compensation in dq: each phase voltage raised by `vdt` times the
/// sign of its current (ramped over `band`), the phase currents from the dq command at
/// `theta`, back to dq by the amplitude-invariant Park transform.
fn dead_time_dq(vdt: f64, band: f64, i: [f64; 2], theta: f64) -> [f64; 2] {
    if vdt == 0.0 {
        return [0.0, 0.0];
    }
    let mut v = [0.0, 0.0];
    for k in 0..3 {
        let a = theta - k as f64 * 2.0 * std::f64::consts::PI / 3.0;
        let (sa, ca) = a.sin_cos();
        let ip = i[0] * ca - i[1] * sa;
        let u = vdt * (ip / band).clamp(-1.0, 1.0);
        v[0] += 2.0 / 3.0 * u * ca;
        v[1] -= 2.0 / 3.0 * u * sa;
    }
    v
}

/// The time-optimal bound of a q-axis current step: from sample `from` on, the full voltage
/// `Vmax` in the direction that raises the plant's iq fastest, `v = Vmax g / |g|` with `g` the
/// q row of the plant's `Linc^-1` at its present state (id free). An oracle: it reads the
/// plant's true current and its flux interpolant. Before `from`, `hold` controls.
pub struct FullVoltage<'a, C: Controller> {
    flux: &'a FluxInterp,
    vmax: f64,
    from: usize,
    k: usize,
    hold: C,
}

impl<'a, C: Controller> FullVoltage<'a, C> {
    /// `flux` must be the plant's own (with its mismatch scale).
    pub fn new(flux: &'a FluxInterp, vmax: f64, from: usize, hold: C) -> Self {
        FullVoltage {
            flux,
            vmax,
            from,
            k: 0,
            hold,
        }
    }
}

impl<C: Controller> Controller for FullVoltage<'_, C> {
    fn step(&mut self, s: &Sensed, c: &Command) -> Result<Action> {
        let k = self.k;
        self.k += 1;
        if k < self.from {
            return self.hold.step(s, c);
        }
        let t = &s.truth;
        let l = self.flux.eval(t.id, t.iq, t.theta).linc;
        let det = l[0][0] * l[1][1] - l[0][1] * l[1][0];
        // q row of Linc^-1: (-L_qd, L_dd) / det.
        let g = [-l[1][0] / det, l[0][0] / det];
        let m = g[0].hypot(g[1]);
        Ok(Action::voltage(
            [self.vmax * g[0] / m, self.vmax * g[1] / m],
            c.id,
            c.iq,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pi_design_of_a_linear_motor_is_its_constants() {
        let map = super::super::tests::linear_map(0.1, 0.5e-3, 1.0e-3);
        let flux = FluxInterp::new(&map, 4).unwrap();
        let d = PiDesign::from_data(&map, &flux, 0.05, 300.0, 1000.0);
        assert!((d.ld_h - 0.5e-3).abs() < 1e-12, "{}", d.ld_h);
        assert!((d.lq_h - 1.0e-3).abs() < 1e-12, "{}", d.lq_h);
        assert!((d.psi_pm_vs - 0.1).abs() < 1e-12);
        assert!((d.kp_q - 1.0e-3 * TAU * 1000.0).abs() < 1e-9);
        assert!((d.ki - 0.05 * TAU * 1000.0).abs() < 1e-9);
        let h = d.with_bandwidth(500.0);
        assert!((h.kp_d - 0.5e-3 * TAU * 500.0).abs() < 1e-9);
        assert!((h.bandwidth_hz() - 500.0).abs() < 1e-9 && h.ld_h == d.ld_h);
    }
}
