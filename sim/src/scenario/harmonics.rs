//! `harmonics`: phase-current harmonics in steady state at 1000 rpm, the inverse-model
//! current controller alone (`emit = ["current"]`) against the conventional PI
//! ([`super::baseline::ConventionalPi`]) in every tuning of [`super::tuning`], at the same
//! constant command `id* = 0`, `iq* = 150 A`, each on its own plant. Each order is compared
//! with the best stable tuning for that order; the plots show the baseline tuning.
//!
//! The plant's phase-a current over a window of whole electrical periods gives the
//! amplitudes of orders 5, 7, 11, 13 (FFT over the exact window) and the THD (orders 2 to
//! [`THD_ORDERS`] over the fundamental).

use super::figure::{Bars, Figure, Line, Lines, Pen};
use super::rig::{Command, Row, Trace};
use super::ripple::{ms, window};
use super::signal::{db, order_spectrum, rel_pct, rms, thd, Window};
use super::tuning::Best;
use super::{f2, Bench, Options, Pair};
use pmsmc::error::Result;
use pmsmc::spec::FeedForward;
use serde::Serialize;

pub const RPM: f64 = 1000.0;
pub const COMMAND_A: [f64; 2] = [0.0, 150.0];
pub const ORDERS: [usize; 4] = [5, 7, 11, 13];
/// THD over orders 2..=THD_ORDERS.
pub const THD_ORDERS: usize = 50;

#[derive(Clone, Debug, Serialize)]
pub struct CurrentFigures {
    /// Fundamental amplitude, A.
    pub fundamental_a: f64,
    /// Amplitudes of orders 5, 7, 11, 13, A.
    pub h5_a: f64,
    pub h7_a: f64,
    pub h11_a: f64,
    pub h13_a: f64,
    /// %.
    pub thd_pct: f64,
    /// Plant current minus the (constant) command, rms per axis, A.
    pub current_err_rms_a: [f64; 2],
    #[serde(skip)]
    pub spectrum: Vec<f64>,
}

impl CurrentFigures {
    pub fn orders(&self) -> [f64; 4] {
        [self.h5_a, self.h7_a, self.h11_a, self.h13_a]
    }
}

pub fn current_figures(t: &Trace, from: usize, w: &Window) -> CurrentFigures {
    let rows = t.window(from, w.samples);
    let ia: Vec<f64> = rows.iter().map(|r| r.ia).collect();
    let err = |f: fn(&Row) -> f64| rms(&rows.iter().map(f).collect::<Vec<f64>>());
    let s = order_spectrum(&ia, w.periods, THD_ORDERS);
    CurrentFigures {
        fundamental_a: s[1],
        h5_a: s[5],
        h7_a: s[7],
        h11_a: s[11],
        h13_a: s[13],
        thd_pct: 100.0 * thd(&s),
        current_err_rms_a: [err(|r| r.id - COMMAND_A[0]), err(|r| r.iq - COMMAND_A[1])],
        spectrum: s,
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Metrics {
    pub rpm: f64,
    pub command_a: [f64; 2],
    pub window: Window,
    pub proposed: Pair<CurrentFigures>,
    /// The same controller with the inductance-form feed-forward instead of
    /// the flux-map inverse (fixed point).
    pub inductance_form: CurrentFigures,
    /// The baseline PI (the tuning's choice) and its bandwidth, Hz.
    pub conventional_pi: CurrentFigures,
    pub pi_bandwidth_hz: f64,
    /// Every tuning of the PI that was run, stable or not.
    pub pi_tunings: Vec<PiTuning>,
    /// Per order 5, 7, 11, 13 the best stable tuning within the rule, and for the THD.
    pub pi_best_per_order: [Best; 4],
    pub pi_best_thd: Best,
    /// Proposed (fixed point) against the best stable PI, dB per order 5, 7, 11, 13, and
    /// for the THD.
    pub proposed_vs_pi_db: [f64; 4],
    pub thd_vs_pi_db: f64,
    /// Fixed point against f64: per order 5, 7, 11, 13 `|fixed - f64|` in % of the
    /// fundamental (the scale harmonics are stated on; a relative difference of two
    /// amplitudes at the noise floor says nothing), and for the THD `|fixed - f64| / f64`, %.
    pub fixed_vs_f64_pct: [f64; 5],
}

/// One tuning of the PI at this operating point.
#[derive(Clone, Debug, Serialize)]
pub struct PiTuning {
    pub label: String,
    pub bandwidth_hz: f64,
    pub limit_cycle: bool,
    /// Within the rule and stable: the figures may use it.
    pub eligible: bool,
    pub figures: CurrentFigures,
}

pub struct Harmonics {
    pub metrics: Metrics,
    pub from: usize,
    pub proposed: Pair<Trace>,
    pub inductance_form: Trace,
    pub pi: Trace,
}

impl Harmonics {
    pub fn traces(&self) -> Vec<(String, &Trace)> {
        vec![
            ("harmonics_inverse_model_fixed".into(), &self.proposed.fixed),
            ("harmonics_inverse_model_f64".into(), &self.proposed.float),
            (
                "harmonics_inductance_form_fixed".into(),
                &self.inductance_form,
            ),
            ("harmonics_conventional_pi".into(), &self.pi),
        ]
    }
}

pub fn run(b: &Bench, o: &Options) -> Result<Harmonics> {
    let (from, w) = window(b, o, RPM);
    let n = from + w.samples;
    let cmd = Command {
        torque: 0.0,
        id: COMMAND_A[0],
        iq: COMMAND_A[1],
    };
    let cfg = &b.plant;
    let prop = b.pair("inverse model", &b.current, cfg, RPM, n, &|_| cmd)?;
    let tuning = b.tuning(o)?;
    if tuning.from != from || tuning.window != w || super::tuning::SPEEDS_RPM[0] != RPM {
        return Err(pmsmc::error::Diagnostic::internal(
            "the PI's tuning ran another window than the harmonics scenario",
        ));
    }
    let pi = tuning.traces[tuning.chosen].clone();
    let mut spec = b.current.spec.clone();
    if let Some(cc) = spec.current_controller.as_mut() {
        cc.feedforward = FeedForward::Inductance;
    }
    let program = crate::drive::program_for(b.c, &spec)?;
    let ind = b.run(
        "inductance form",
        cfg,
        RPM,
        &mut super::rig::Fixed::new(&program)?,
        n,
        &|_| cmd,
    )?;
    let f = prop.map(|t| current_figures(t, from, &w));
    let fp = tuning.baseline().harmonics.clone();
    let best = tuning.best_per_order;
    let (a, q) = (f.fixed.orders(), f.float.orders());
    let metrics = Metrics {
        rpm: RPM,
        command_a: COMMAND_A,
        window: w,
        proposed_vs_pi_db: [0, 1, 2, 3].map(|k| db(a[k], best[k].amplitude_a)),
        thd_vs_pi_db: db(f.fixed.thd_pct, tuning.best_thd.amplitude_a),
        pi_bandwidth_hz: tuning.design.bandwidth_hz(),
        pi_tunings: tuning
            .candidates
            .iter()
            .map(|c| PiTuning {
                label: c.label(),
                bandwidth_hz: c.bandwidth_hz,
                limit_cycle: c.limit_cycle,
                eligible: c.eligible,
                figures: c.harmonics.clone(),
            })
            .collect(),
        pi_best_per_order: best,
        pi_best_thd: tuning.best_thd,
        fixed_vs_f64_pct: [
            100.0 * (a[0] - q[0]).abs() / f.float.fundamental_a,
            100.0 * (a[1] - q[1]).abs() / f.float.fundamental_a,
            100.0 * (a[2] - q[2]).abs() / f.float.fundamental_a,
            100.0 * (a[3] - q[3]).abs() / f.float.fundamental_a,
            rel_pct(f.fixed.thd_pct, f.float.thd_pct),
        ],
        proposed: f,
        inductance_form: current_figures(&ind, from, &w),
        conventional_pi: fp,
    };
    Ok(Harmonics {
        metrics,
        from,
        proposed: prop,
        inductance_form: ind,
        pi,
    })
}

pub fn table(m: &Metrics) -> String {
    let row = |name: &str, c: &CurrentFigures| {
        format!(
            "| {name} | {} | {} | {} | {} | {} % | {} / {} |\n",
            f2(c.h5_a),
            f2(c.h7_a),
            f2(c.h11_a),
            f2(c.h13_a),
            f2(c.thd_pct),
            f2(c.current_err_rms_a[0]),
            f2(c.current_err_rms_a[1]),
        )
    };
    let mut t = format!(
        "harmonics: phase current at {} rpm, id* = {} A, iq* = {} A, amplitudes in A\n\n| | 5th | 7th | 11th | 13th | THD | current error rms d / q (A) |\n|---|---|---|---|---|---|---|\n",
        m.rpm, m.command_a[0], m.command_a[1]
    );
    t += &row("inverse model, fixed point", &m.proposed.fixed);
    t += &row("inverse model, f64", &m.proposed.float);
    t += &row(
        "inverse model, inductance form (eq. 4), fixed point",
        &m.inductance_form,
    );
    for p in &m.pi_tunings {
        let base = if p.bandwidth_hz == m.pi_bandwidth_hz {
            ", the baseline"
        } else {
            ""
        };
        t += &row(&format!("conventional PI, {}{base}", p.label), &p.figures);
    }
    let b = &m.pi_best_per_order;
    let hz = |x: &Best| format!("{:.0}", x.bandwidth_hz);
    t += &format!(
        "| best stable PI per order (its bandwidth, Hz) | {} ({}) | {} ({}) | {} ({}) | {} ({}) | {} % ({}) | |\n",
        f2(b[0].amplitude_a),
        hz(&b[0]),
        f2(b[1].amplitude_a),
        hz(&b[1]),
        f2(b[2].amplitude_a),
        hz(&b[2]),
        f2(b[3].amplitude_a),
        hz(&b[3]),
        f2(m.pi_best_thd.amplitude_a),
        hz(&m.pi_best_thd),
    );
    let d = m.proposed_vs_pi_db;
    t += &format!(
        "| inverse model vs the best stable PI | {:+.1} dB | {:+.1} dB | {:+.1} dB | {:+.1} dB | {:+.1} dB | |\n",
        d[0], d[1], d[2], d[3], m.thd_vs_pi_db
    );
    t
}

pub fn plots(r: &Harmonics) -> Vec<(String, Figure)> {
    let m = &r.metrics;
    let two = (2.0 * m.window.samples as f64 / m.window.periods as f64).round() as usize;
    let pf = r.proposed.fixed.window(r.from, two);
    let pi = r.pi.window(r.from, two);
    let col = |rows: &[Row], f: fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let orders: Vec<usize> = vec![5, 7, 11, 13, 17, 19, 23, 25];
    let pick = |c: &CurrentFigures| orders.iter().map(|&h| c.spectrum[h]).collect::<Vec<f64>>();
    let pi_name = format!("conventional PI, {:.0} Hz", m.pi_bandwidth_hz);
    let mut groups = vec![
        (
            "inverse model, fixed point".to_string(),
            pick(&m.proposed.fixed),
        ),
        ("inverse model, f64".to_string(), pick(&m.proposed.float)),
    ];
    for p in m.pi_tunings.iter().filter(|p| p.eligible) {
        groups.push((
            format!("conventional PI, {:.0} Hz", p.bandwidth_hz),
            pick(&p.figures),
        ));
    }
    vec![
        (
            "harmonics_phase_current.svg".into(),
            Figure::Lines(Lines {
                title: format!(
                    "harmonics: phase-a current, {} rpm, iq* = {} A (two periods)",
                    m.rpm, m.command_a[1]
                ),
                x_label: "t (ms)".into(),
                y_label: "ia (A)".into(),
                lines: vec![
                    Line::new(
                        "inverse model, fixed point",
                        ms(pf),
                        col(pf, |r| r.ia),
                        Pen::Solid(0),
                    ),
                    Line::new(pi_name.clone(), ms(pi), col(pi, |r| r.ia), Pen::Dashed(2)),
                ],
            }),
        ),
        (
            "harmonics_dq_error.svg".into(),
            Figure::Lines(Lines {
                title: format!(
                    "harmonics: plant current minus command, {} rpm (two periods)",
                    m.rpm
                ),
                x_label: "t (ms)".into(),
                y_label: "A".into(),
                lines: vec![
                    Line::new(
                        "id - id*, inverse model",
                        ms(pf),
                        col(pf, |r| r.id - COMMAND_A[0]),
                        Pen::Solid(0),
                    ),
                    Line::new(
                        "iq - iq*, inverse model",
                        ms(pf),
                        col(pf, |r| r.iq - COMMAND_A[1]),
                        Pen::Solid(1),
                    ),
                    Line::new(
                        format!("id - id*, PI {:.0} Hz", m.pi_bandwidth_hz),
                        ms(pi),
                        col(pi, |r| r.id - COMMAND_A[0]),
                        Pen::Solid(2),
                    ),
                    Line::new(
                        format!("iq - iq*, PI {:.0} Hz", m.pi_bandwidth_hz),
                        ms(pi),
                        col(pi, |r| r.iq - COMMAND_A[1]),
                        Pen::Solid(4),
                    ),
                ],
            }),
        ),
        (
            "harmonics_fft.svg".into(),
            Figure::Bars(Bars {
                title: format!(
                    "harmonics: phase-current harmonics, {} rpm ({} periods)",
                    m.rpm, m.window.periods
                ),
                x_label: "electrical order".into(),
                y_label: "amplitude (A)".into(),
                categories: orders.iter().map(|h| h.to_string()).collect(),
                groups,
            }),
        ),
    ]
}
