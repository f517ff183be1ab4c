//! The conventional PI's bandwidth, chosen for the computation delay as a competent engineer
//! would: a small set of candidates at and below the rule `wc <= 1 / (3 Td)`, each run at a
//! constant command, the ones that oscillate by themselves (a limit cycle) dropped.
//!
//! `Td = (delay + 1/2) Ts` is the total delay from a sample to the voltage's effect: the
//! computation delay of `delay` samples plus half a PWM period (the zero-order hold's
//! mean delay). The candidates are the fractions [`RULE_FRACTIONS`] of the rule's bound, plus
//! the former fixed tuning [`FORMER_BANDWIDTH_HZ`] (above the bound; run so the tables can
//! say what it does, never chosen). Each runs on the nominal plant at the harmonics
//! scenario's command (`id* = 0`, `iq* = 150 A`) at every speed of [`SPEEDS_RPM`]; a run is a
//! limit cycle when the rms of its dq current away from the orders 6k (the rotor's) and
//! without its drift ([`unlocked_rms`]) exceeds [`LIMIT_CYCLE_FACTOR`] times the sensors'
//! noise floor. (A PI with one sample of delay oscillates at `fs/6`, where the discrete loop
//! `z^2 - z + K` with `K = wc_eff Ts` meets the unit circle at `K = 1`; the grid-mean
//! inductance the gains are designed on exceeds the saturated incremental one at 150 A, so
//! the effective crossover is higher than the nominal one.) The baseline is the widest stable
//! candidate within the rule; the harmonics are compared, order by order, with the best
//! stable candidate within the rule.
//!
//! Owns: the candidate set, the limit-cycle test, the choice. Must not: look at the proposed
//! controller (the baseline is tuned on its own).

use super::baseline::{ConventionalPi, PiDesign};
use super::harmonics::{current_figures, CurrentFigures, COMMAND_A, ORDERS};
use super::rig::{Command, Row, Trace};
use super::ripple::window;
use super::signal::{pp, unlocked_rms, Window};
use super::{Bench, Options};
use crate::plant::CurrentSensorParams;
use pmsmc::error::{Diagnostic, Result};
use serde::Serialize;
use std::f64::consts::TAU;

/// The candidates' bandwidths as fractions of the rule's bound `1 / (3 Td)`.
pub const RULE_FRACTIONS: [f64; 5] = [1.0, 0.9, 0.8, 0.7, 0.5];
/// The PI's bandwidth before it was tuned for the delay, Hz.
pub const FORMER_BANDWIDTH_HZ: f64 = 1000.0;
/// The speeds the scenarios run the PI at (harmonics and step), rpm.
pub const SPEEDS_RPM: [f64; 2] = [1000.0, 2000.0];
/// A limit cycle: content away from the orders 6k above this many times the noise floor.
pub const LIMIT_CYCLE_FACTOR: f64 = 10.0;
/// The noise floor's least value, A. With ideal sensors the stable tunings of the example
/// still hold 0.03 to 0.12 A away from the orders 6k (the inverter's dead time, the drift
/// a line does not remove), its limit cycles 4 A and more.
pub const NOISE_FLOOR_MIN_A: f64 = 0.05;

/// The steady state of one candidate at one speed.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Steady {
    pub rpm: f64,
    /// rms of the plant's dq current away from the orders 6k, drift removed, A.
    pub unlocked_rms_a: f64,
    /// Peak-to-peak of the plant's iq over the window, A.
    pub iq_pp_a: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Candidate {
    pub bandwidth_hz: f64,
    /// The bandwidth over the rule's bound.
    pub of_rule: f64,
    pub within_rule: bool,
    pub steady: Vec<Steady>,
    pub limit_cycle: bool,
    /// Within the rule and no limit cycle: a baseline the figures may use.
    pub eligible: bool,
    /// At the harmonics scenario's speed (the first of [`SPEEDS_RPM`]).
    pub harmonics: CurrentFigures,
}

impl Candidate {
    /// How the tables name it: "707 Hz (1/(3 Td))", "1000 Hz (former, limit cycle)".
    pub fn label(&self) -> String {
        let what = if !self.within_rule {
            "former".to_string()
        } else if self.of_rule == 1.0 {
            "1/(3 Td)".to_string()
        } else {
            format!("{}/(3 Td)", self.of_rule)
        };
        let lc = if self.limit_cycle {
            ", limit cycle: dropped"
        } else {
            ""
        };
        format!("{:.0} Hz ({what}{lc})", self.bandwidth_hz)
    }
}

/// The best stable candidate for one harmonic order.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Best {
    pub amplitude_a: f64,
    pub bandwidth_hz: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Tuning {
    /// `(delay + 1/2) Ts`, s.
    pub total_delay_s: f64,
    /// `1 / (3 Td) / 2 pi`, Hz.
    pub rule_bandwidth_hz: f64,
    /// `sqrt(noise^2 + LSB^2 / 12)` of a current reading, at least [`NOISE_FLOOR_MIN_A`], A.
    pub noise_floor_a: f64,
    /// `LIMIT_CYCLE_FACTOR` times the floor, A.
    pub limit_cycle_threshold_a: f64,
    pub candidates: Vec<Candidate>,
    /// Index into `candidates` of the baseline.
    pub chosen: usize,
    pub design: PiDesign,
    /// Per order of [`ORDERS`], the least amplitude among the eligible candidates.
    pub best_per_order: [Best; 4],
    /// The least THD among the eligible candidates, %, and whose.
    pub best_thd: Best,
    #[serde(skip)]
    pub options: Options,
    /// The harmonics window: its first sample, its extent.
    #[serde(skip)]
    pub from: usize,
    #[serde(skip)]
    pub window: Window,
    /// Each candidate's run at the harmonics scenario's speed.
    #[serde(skip)]
    pub traces: Vec<Trace>,
}

impl Tuning {
    pub fn baseline(&self) -> &Candidate {
        &self.candidates[self.chosen]
    }

    /// One line for the summary: the rule, each candidate, the choice.
    pub fn describe(&self) -> String {
        let list: Vec<String> = self.candidates.iter().map(|c| c.label()).collect();
        format!(
            "wc tuned for the total delay Td = (delay + 1/2) Ts = {:.0} us by the rule wc <= 1/(3 Td) = 2 pi {:.0} Hz: \
             candidates {}; a candidate whose dq current at a constant command (iq* = {} A, {} rpm) holds more than {:.2} A rms \
             away from the orders 6k, drift removed ({LIMIT_CYCLE_FACTOR} x the sensors' noise floor {:.3} A) is a limit cycle and dropped; \
             the baseline is the widest stable one within the rule, {:.0} Hz (Kp = {:.2} / {:.2} V/A, Ki = {:.1} V/(A s)), \
             and each harmonic order is compared with the best stable one",
            self.total_delay_s * 1e6,
            self.rule_bandwidth_hz,
            list.join(", "),
            COMMAND_A[1],
            SPEEDS_RPM.map(|r| format!("{r}")).join(" and "),
            self.limit_cycle_threshold_a,
            self.noise_floor_a,
            self.design.bandwidth_hz(),
            self.design.kp_d,
            self.design.kp_q,
            self.design.ki,
        )
    }
}

/// The Markdown section on the baseline: the rule, every candidate with its steady state
/// and verdict, and which figures use which tuning.
pub fn section(t: &Tuning) -> String {
    let mut s = format!(
        "The conventional PI (Kp = L wc, Ki = R wc on the grid-mean inductances) is tuned for the total delay Td = (delay + 1/2) Ts = {:.0} us \
         by the rule wc <= 1/(3 Td) = 2 pi {:.0} Hz. Each candidate runs on the nominal plant at a constant command (id* = {} A, iq* = {} A); \
         a run whose dq current holds more than {:.2} A rms away from the orders 6k, its drift removed ({LIMIT_CYCLE_FACTOR} x the sensors' noise floor {:.3} A), \
         is a limit cycle, and the candidate is dropped. The former fixed tuning, {FORMER_BANDWIDTH_HZ:.0} Hz, is above the rule; it is run to show what it does.\n\n",
        t.total_delay_s * 1e6,
        t.rule_bandwidth_hz,
        COMMAND_A[0],
        COMMAND_A[1],
        t.limit_cycle_threshold_a,
        t.noise_floor_a,
    );
    s += "| tuning | Kp d / q (V/A) |";
    for r in SPEEDS_RPM {
        s += &format!(" {r} rpm: rms away from 6k (A) | iq p-p (A) |");
    }
    s += " verdict |\n|---|---|";
    for _ in SPEEDS_RPM {
        s += "---|---|";
    }
    s += "---|\n";
    for (k, c) in t.candidates.iter().enumerate() {
        let d = t.design.with_bandwidth(c.bandwidth_hz);
        s += &format!(
            "| {:.0} Hz | {:.2} / {:.2} |",
            c.bandwidth_hz, d.kp_d, d.kp_q
        );
        for st in &c.steady {
            s += &format!(" {:.2} | {:.1} |", st.unlocked_rms_a, st.iq_pp_a);
        }
        let verdict = match (c.limit_cycle, c.within_rule, k == t.chosen) {
            (true, _, _) => "limit cycle: dropped",
            (false, false, _) => "above the rule: not used",
            (false, true, true) => "stable: the baseline",
            (false, true, false) => "stable",
        };
        s += &format!(" {verdict} |\n");
    }
    let hz = |b: &Best| format!("{:.0} Hz", b.bandwidth_hz);
    s += &format!(
        "\nThe baseline is the widest stable tuning within the rule, {:.0} Hz. The step and mismatch scenarios, their tables and `step_*.svg`, `mismatch_step_iq.svg`, \
         and `harmonics_phase_current.svg`, `harmonics_dq_error.svg` use it (the time-optimal bound holds the current with it before the step). \
         The harmonics table lists every tuning and compares each order with the best stable one for that order \
         (5th: {}, 7th: {}, 11th: {}, 13th: {}; THD: {}); `harmonics_fft.svg` shows every stable tuning.\n",
        t.design.bandwidth_hz(),
        hz(&t.best_per_order[0]),
        hz(&t.best_per_order[1]),
        hz(&t.best_per_order[2]),
        hz(&t.best_per_order[3]),
        hz(&t.best_thd),
    );
    s
}

/// The noise floor of a current reading, A: `sqrt(noise^2 + LSB^2 / 12)`, at least
/// [`NOISE_FLOOR_MIN_A`].
pub fn noise_floor(c: &CurrentSensorParams) -> f64 {
    let lsb = if c.bits == 0 {
        0.0
    } else {
        c.full_scale / f64::from(1u32 << (c.bits - 1).min(30))
    };
    (c.noise_rms.powi(2) + lsb * lsb / 12.0)
        .sqrt()
        .max(NOISE_FLOOR_MIN_A)
}

/// The steady state of a run over the window `w` from sample `from`.
pub fn steady_state(t: &Trace, from: usize, w: &Window, rpm: f64) -> Steady {
    let rows = t.window(from, w.samples);
    let col = |g: fn(&Row) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let iq = col(|r| r.iq);
    Steady {
        rpm,
        unlocked_rms_a: unlocked_rms(&col(|r| r.id), w.periods, 6)
            .hypot(unlocked_rms(&iq, w.periods, 6)),
        iq_pp_a: pp(&iq),
    }
}

/// Run every candidate and choose. `data` is the PI designed from the data (grid means,
/// dead-time compensation); only its bandwidth changes.
pub fn tune(b: &Bench, o: &Options, data: PiDesign) -> Result<Tuning> {
    let td = (b.plant.delay_samples as f64 + 0.5) * b.ts();
    let rule_hz = 1.0 / (3.0 * td) / TAU;
    let floor = noise_floor(&b.plant.sensors.current);
    let threshold = LIMIT_CYCLE_FACTOR * floor;
    let cmd = Command {
        torque: 0.0,
        id: COMMAND_A[0],
        iq: COMMAND_A[1],
    };
    let mut bands: Vec<(f64, f64)> = RULE_FRACTIONS.iter().map(|&f| (f * rule_hz, f)).collect();
    if FORMER_BANDWIDTH_HZ > rule_hz {
        bands.insert(0, (FORMER_BANDWIDTH_HZ, FORMER_BANDWIDTH_HZ / rule_hz));
    }
    let (from, w) = window(b, o, SPEEDS_RPM[0]);
    let mut candidates = vec![];
    let mut traces = vec![];
    for (hz, of_rule) in bands {
        let design = data.with_bandwidth(hz);
        let mut steady = vec![];
        let mut first = None;
        for rpm in SPEEDS_RPM {
            let (f, wr) = window(b, o, rpm);
            let t = b.run(
                &format!("conventional PI {hz:.0} Hz"),
                &b.plant,
                rpm,
                &mut ConventionalPi::new(design, b.ts()),
                f + wr.samples,
                &|_| cmd,
            )?;
            steady.push(steady_state(&t, f, &wr, rpm));
            if first.is_none() {
                first = Some(t);
            }
        }
        let t = first.unwrap_or_default();
        let limit_cycle = steady.iter().any(|s| s.unlocked_rms_a > threshold);
        let within_rule = of_rule <= 1.0;
        candidates.push(Candidate {
            bandwidth_hz: hz,
            of_rule,
            within_rule,
            steady,
            limit_cycle,
            eligible: within_rule && !limit_cycle,
            harmonics: current_figures(&t, from, &w),
        });
        traces.push(t);
    }
    let chosen = (0..candidates.len())
        .filter(|&k| candidates[k].eligible)
        .max_by(|&a, &z| candidates[a].bandwidth_hz.total_cmp(&candidates[z].bandwidth_hz))
        .ok_or_else(|| {
            Diagnostic::internal(format!(
                "every tuning of the conventional PI limit-cycles on this plant (bandwidths {} Hz, threshold {threshold:.3} A rms away from the orders 6k)",
                candidates
                    .iter()
                    .map(|c| format!("{:.0}", c.bandwidth_hz))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?;
    let best = |f: &dyn Fn(&CurrentFigures) -> f64| {
        candidates
            .iter()
            .filter(|c| c.eligible)
            .map(|c| Best {
                amplitude_a: f(&c.harmonics),
                bandwidth_hz: c.bandwidth_hz,
            })
            .min_by(|a, z| a.amplitude_a.total_cmp(&z.amplitude_a))
            .unwrap_or(Best {
                amplitude_a: f64::NAN,
                bandwidth_hz: f64::NAN,
            })
    };
    let best_per_order = [0, 1, 2, 3].map(|k| best(&|h: &CurrentFigures| h.orders()[k]));
    debug_assert_eq!(ORDERS.len(), best_per_order.len());
    Ok(Tuning {
        total_delay_s: td,
        rule_bandwidth_hz: rule_hz,
        noise_floor_a: floor,
        limit_cycle_threshold_a: threshold,
        design: data.with_bandwidth(candidates[chosen].bandwidth_hz),
        chosen,
        best_per_order,
        best_thd: best(&|h: &CurrentFigures| h.thd_pct),
        candidates,
        options: *o,
        from,
        window: w,
        traces,
    })
}
