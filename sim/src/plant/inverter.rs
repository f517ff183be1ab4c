//! The two-level three-phase inverter as an average-value model, and the frame transforms.
//!
//! # Frames (the data's conventions)
//! Amplitude-invariant Clarke and Park, electrical angle `theta` in the frame of the tables:
//!
//! ```text
//! x_alpha = (2 x_a - x_b - x_c) / 3,         x_beta = (x_b - x_c) / sqrt(3)
//! x_d + j x_q = (x_alpha + j x_beta) e^{-j theta}
//! x_a = x_d cos(theta) - x_q sin(theta),     x_b, x_c: the same at theta - 2pi/3, theta + 2pi/3
//! ```
//!
//! The zero sequence `(x_a + x_b + x_c) / 3` is dropped (a star winding with an isolated
//! neutral). These are the transforms the FEA data use: the PM270L8 CSV's phase fluxes and
//! currents map to its `psi_d`, `psi_q`, `id`, `iq` columns with them, and the no-load flux
//! lies on +d (checked in the tests). With `J psi = (-psi_q, psi_d)`, `v_dq = R i + dpsi/dt +
//! omega J psi` is the rotor-frame form of `v_abc = R i_abc + dpsi_abc/dt`.
//!
//! # Modulation
//! [`Inverter::modulate`] turns a dq voltage command and an angle into three duties by
//! space-vector modulation: the phase references plus the min-max zero sequence
//! `-(max + min) / 2`, duty `1/2 + v_pole / Vdc`. Its linear range is the hexagon
//! `max - min <= Vdc` (radius `Vdc / sqrt(3)` at the flats, `2 Vdc / 3` at the vertices). A
//! command beyond the limit is scaled down along its own direction: to the hexagon
//! ([`Limit::Hexagon`], so the vertices give `2 Vdc / 3`), or to the circle of radius
//! `Vdc / sqrt(3)` ([`Limit::Circle`]).
//!
//! # Dead time and device drop
//! Per leg and PWM period, the dead time `t_d` moves the effective duty against the current:
//! `d_eff = clamp(d - (t_d / T_pwm) sgn(i), 0, 1)`, and a conducting device drops `v_drop`:
//! `v_pole = (d_eff - 1/2) Vdc - v_drop sgn(i)`. `sgn` is the sign of the phase current, or
//! `clamp(i / band, -1, 1)` with a current band `band > 0` (the PWM ripple straddling zero
//! near a zero crossing). The machine evaluates it at every RK4 stage ([`Applied`]). Use a
//! band of about the PWM current ripple (1 A or more) with dead time: the hard sign makes the
//! machine's right-hand side discontinuous, and RK4 falls to first order at each zero
//! crossing (PM270L8, 20 ms at 2000 rpm, 2 us dead time: halving Ts/20 changes the current by
//! 1.3e-3 A with a 1 A band, by 0.07 A with the hard sign; without dead time by 1e-9 A).
//!
//! # Computation delay
//! The loop driver owns it: the voltage computed from the samples at k applies from k+1.
//! [`Delay`] holds the modulation for `delay_samples` periods. The modulation angle is the
//! driver's choice; for a command to apply over `[t_{k+1}, t_{k+2})` the usual choice is
//! `theta_k + 1.5 omega Ts` (the middle of that interval).

use crate::plant::machine::{Angle, VoltageSource};
use pmsmc::error::{Diagnostic, Result};

const SQRT3: f64 = 1.732_050_807_568_877_2;

/// `[x_alpha, x_beta]` of phase values (amplitude-invariant; zero sequence dropped).
#[inline]
pub fn clarke(abc: [f64; 3]) -> [f64; 2] {
    [
        (2.0 * abc[0] - abc[1] - abc[2]) / 3.0,
        (abc[1] - abc[2]) / SQRT3,
    ]
}

/// Phase values of a stationary-frame vector (no zero sequence).
#[inline]
pub fn inverse_clarke(ab: [f64; 2]) -> [f64; 3] {
    let h = 0.5 * SQRT3 * ab[1];
    [ab[0], -0.5 * ab[0] + h, -0.5 * ab[0] - h]
}

/// Stationary frame to the rotor frame at electrical angle theta.
#[inline]
pub fn park(ab: [f64; 2], theta: f64) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    park_at(ab, s, c)
}

/// [`park`] with the angle given by its sine and cosine.
#[inline]
pub fn park_at(ab: [f64; 2], sin: f64, cos: f64) -> [f64; 2] {
    [cos * ab[0] + sin * ab[1], -sin * ab[0] + cos * ab[1]]
}

/// Rotor frame to the stationary frame.
#[inline]
pub fn inverse_park(dq: [f64; 2], theta: f64) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    inverse_park_at(dq, s, c)
}

/// [`inverse_park`] with the angle given by its sine and cosine.
#[inline]
pub fn inverse_park_at(dq: [f64; 2], sin: f64, cos: f64) -> [f64; 2] {
    [cos * dq[0] - sin * dq[1], sin * dq[0] + cos * dq[1]]
}

/// Phase values to dq at electrical angle theta (Clarke then Park).
#[inline]
pub fn abc_to_dq(abc: [f64; 3], theta: f64) -> [f64; 2] {
    park(clarke(abc), theta)
}

/// dq to phase values at electrical angle theta.
#[inline]
pub fn dq_to_abc(dq: [f64; 2], theta: f64) -> [f64; 3] {
    inverse_clarke(inverse_park(dq, theta))
}

/// How a command beyond the linear range is limited.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// Scale to the SVM hexagon (`2 Vdc / 3` at the vertices, `Vdc / sqrt(3)` at the flats).
    Hexagon,
    /// Scale to the inscribed circle of radius `Vdc / sqrt(3)`.
    Circle,
}

/// The inverter's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InverterParams {
    /// DC-link voltage, V.
    pub vdc: f64,
    /// Dead time per switching transition pair, s (0: ideal).
    pub dead_time: f64,
    /// PWM period, s (usually the sampling period).
    pub pwm_period: f64,
    /// On-state drop of a conducting device, V (0: ideal).
    pub device_drop: f64,
    /// Current band of the dead-time sign, A (0: the hard sign).
    pub current_band: f64,
    pub limit: Limit,
}

impl InverterParams {
    /// An ideal inverter (no dead time, no drop) with the hexagon limit.
    pub fn ideal(vdc: f64, pwm_period: f64) -> InverterParams {
        InverterParams {
            vdc,
            dead_time: 0.0,
            pwm_period,
            device_drop: 0.0,
            current_band: 0.0,
            limit: Limit::Hexagon,
        }
    }
}

/// The inverter; see the module documentation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inverter {
    p: InverterParams,
}

/// One PWM period's modulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Modulation {
    /// Duties of the legs a, b, c, in `[0, 1]`.
    pub duties: [f64; 3],
    /// The stationary-frame voltage the duties give on an ideal inverter (after the limit), V.
    pub v_alpha_beta: [f64; 2],
    /// The stationary-frame command before the limit, V.
    pub command_alpha_beta: [f64; 2],
    /// Whether the limit scaled the command down.
    pub limited: bool,
}

impl Modulation {
    /// The modulation of zero voltage (all duties 1/2).
    pub fn zero() -> Modulation {
        Modulation {
            duties: [0.5; 3],
            v_alpha_beta: [0.0; 2],
            command_alpha_beta: [0.0; 2],
            limited: false,
        }
    }
}

impl Inverter {
    pub fn new(p: InverterParams) -> Result<Inverter> {
        let pos = |name: &str, v: f64, zero_ok: bool| {
            if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
                Ok(())
            } else {
                Err(Diagnostic::input(format!(
                    "the inverter's {name} must be finite and {}, got {v}",
                    if zero_ok { "non-negative" } else { "positive" }
                )))
            }
        };
        pos("DC-link voltage", p.vdc, false)?;
        pos("PWM period", p.pwm_period, false)?;
        pos("dead time", p.dead_time, true)?;
        pos("device drop", p.device_drop, true)?;
        pos("current band", p.current_band, true)?;
        if p.dead_time >= p.pwm_period {
            return Err(Diagnostic::input(format!(
                "the inverter's dead time ({} s) must be shorter than the PWM period ({} s)",
                p.dead_time, p.pwm_period
            )));
        }
        Ok(Inverter { p })
    }

    pub fn params(&self) -> &InverterParams {
        &self.p
    }

    /// The largest voltage magnitude available in every direction, `Vdc / sqrt(3)`.
    pub fn max_linear_voltage(&self) -> f64 {
        self.p.vdc / SQRT3
    }

    /// Modulate a dq command (V) at electrical angle `theta` (rad).
    pub fn modulate(&self, v_dq: [f64; 2], theta: f64) -> Modulation {
        self.modulate_alpha_beta(inverse_park(v_dq, theta))
    }

    /// Modulate a stationary-frame command (V). A non-finite command gives zero voltage.
    pub fn modulate_alpha_beta(&self, cmd: [f64; 2]) -> Modulation {
        if !(cmd[0].is_finite() && cmd[1].is_finite()) {
            return Modulation {
                command_alpha_beta: cmd,
                limited: true,
                ..Modulation::zero()
            };
        }
        let vdc = self.p.vdc;
        let refs = inverse_clarke(cmd);
        let spread = |r: &[f64; 3]| {
            let mx = r[0].max(r[1]).max(r[2]);
            let mn = r[0].min(r[1]).min(r[2]);
            (mx, mn)
        };
        let (mx, mn) = spread(&refs);
        let scale = match self.p.limit {
            Limit::Hexagon => {
                let s = mx - mn;
                if s > vdc {
                    vdc / s
                } else {
                    1.0
                }
            }
            Limit::Circle => {
                let m = cmd[0].hypot(cmd[1]);
                let r = vdc / SQRT3;
                if m > r {
                    r / m
                } else {
                    1.0
                }
            }
        };
        let limited = scale < 1.0;
        let v = [cmd[0] * scale, cmd[1] * scale];
        let refs = [refs[0] * scale, refs[1] * scale, refs[2] * scale];
        let zero = -0.5 * (mx + mn) * scale;
        let mut duties = [0.0; 3];
        for k in 0..3 {
            duties[k] = (0.5 + (refs[k] + zero) / vdc).clamp(0.0, 1.0);
        }
        Modulation {
            duties,
            v_alpha_beta: v,
            command_alpha_beta: cmd,
            limited,
        }
    }

    /// Sign of a phase current for the dead-time and drop models.
    #[inline]
    fn sgn(&self, i: f64) -> f64 {
        if self.p.current_band > 0.0 {
            (i / self.p.current_band).clamp(-1.0, 1.0)
        } else if i > 0.0 {
            1.0
        } else if i < 0.0 {
            -1.0
        } else {
            0.0
        }
    }

    /// Average pole voltages over a PWM period (relative to the DC-link midpoint), V, with the
    /// dead time and device drop for the phase currents `i_abc`.
    #[inline]
    pub fn pole_voltages(&self, m: &Modulation, i_abc: [f64; 3]) -> [f64; 3] {
        let vdc = self.p.vdc;
        let td = self.p.dead_time / self.p.pwm_period;
        let mut out = [0.0; 3];
        for k in 0..3 {
            let s = self.sgn(i_abc[k]);
            let d = (m.duties[k] - td * s).clamp(0.0, 1.0);
            out[k] = (d - 0.5) * vdc - self.p.device_drop * s;
        }
        out
    }

    /// The stationary-frame voltage the machine sees (zero sequence dropped), V.
    #[inline]
    pub fn applied_alpha_beta(&self, m: &Modulation, i_abc: [f64; 3]) -> [f64; 2] {
        clarke(self.pole_voltages(m, i_abc))
    }

    /// The machine's voltage source for one period of this modulation.
    pub fn applied<'a>(&'a self, m: &'a Modulation) -> Applied<'a> {
        Applied { inv: self, m }
    }
}

/// One PWM period of an inverter's output as the machine's [`VoltageSource`]: the dead time
/// and drop follow the phase currents at each RK4 stage.
#[derive(Clone, Copy, Debug)]
pub struct Applied<'a> {
    inv: &'a Inverter,
    m: &'a Modulation,
}

impl VoltageSource for Applied<'_> {
    #[inline]
    fn voltage_dq(&self, at: &Angle, i_abc: [f64; 3]) -> [f64; 2] {
        park_at(self.inv.applied_alpha_beta(self.m, i_abc), at.sin, at.cos)
    }
}

/// A delay of a whole number of samples: `push(x)` returns what was pushed `delay` calls
/// ago (the initial value before that). `delay = 0` returns `x` itself.
#[derive(Clone, Debug)]
pub struct Delay<T: Clone> {
    queue: std::collections::VecDeque<T>,
}

impl<T: Clone> Delay<T> {
    pub fn new(delay: usize, initial: T) -> Delay<T> {
        Delay {
            queue: std::iter::repeat_n(initial, delay).collect(),
        }
    }
    pub fn push(&mut self, x: T) -> T {
        match self.queue.pop_front() {
            Some(out) => {
                self.queue.push_back(x);
                out
            }
            None => x,
        }
    }
    pub fn delay(&self) -> usize {
        self.queue.len()
    }
}
