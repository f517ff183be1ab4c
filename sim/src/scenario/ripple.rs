//! `ripple`: the torque-ripple controller at 150 Nm, 300, 1000 and 2000 rpm, against the
//! constant current that gives the same mean torque, in the same run.
//!
//! Per speed: the proposed controller (torque-ripple + current controller) runs from reset
//! with `T* = 150 Nm`, in fixed point and in f64, each on its own plant. After
//! [`Options::settle_s`] a window of whole electrical periods opens; in it the plant's torque
//! gives the mean, the peak-to-peak and the 6th, 12th and 24th electrical harmonics (FFT over
//! the exact window). The baseline is the current controller alone at the constant command
//! `(mean id*, mean iq*)` of the fixed-point run's window, on a third plant.

use super::figure::{Bars, Figure, Line, Lines, Pen};
use super::rig::{Command, PlantConfig, Row, Trace};
use super::signal::{mean, order_spectrum, pp, rel_pct, rms, whole_periods, Window};
use super::{f1, f2, Bench, Options, Pair};
use pmsmc::error::Result;
use serde::Serialize;

pub const SPEEDS_RPM: [f64; 3] = [300.0, 1000.0, 2000.0];
pub const TORQUE_NM: f64 = 150.0;
/// The spectra run to this electrical order.
pub const MAX_ORDER: usize = 48;

/// The figures of one run's steady-state window.
#[derive(Clone, Debug, Serialize)]
pub struct TorqueFigures {
    pub mean_nm: f64,
    pub pp_nm: f64,
    /// p-p, % of the mean.
    pub pp_pct: f64,
    /// Electrical harmonics of the torque, amplitude, Nm.
    pub h6_nm: f64,
    pub h12_nm: f64,
    pub h24_nm: f64,
    /// The plant's mean current, A.
    pub id_mean_a: f64,
    pub iq_mean_a: f64,
    /// The plant's mean current magnitude `mean |i|`, A (the minimum-current reference's
    /// figure: the least current for the mean torque).
    pub i_mag_mean_a: f64,
    /// The current command: mean and p-p, A.
    pub iq_ref_mean_a: f64,
    pub iq_ref_pp_a: f64,
    /// Plant current against the command, rms per axis, A, at the lag (0..=3 samples) that
    /// makes it smallest (the command at k is due some samples later).
    pub current_err_rms_a: [f64; 2],
    pub current_err_lag: usize,
    /// p-p of the controller's own torque estimate, Nm.
    pub torque_est_pp_nm: f64,
    /// The spectrum, orders 0..=MAX_ORDER, Nm (not in the JSON).
    #[serde(skip)]
    pub spectrum: Vec<f64>,
}

/// Figures of a window `[from, from + w.samples)` of `t`.
pub fn figures(t: &Trace, from: usize, w: &Window) -> TorqueFigures {
    let rows = t.window(from, w.samples);
    let torque: Vec<f64> = rows.iter().map(|r| r.torque).collect();
    let s = order_spectrum(&torque, w.periods, MAX_ORDER);
    let m = mean(&torque);
    let iq_ref: Vec<f64> = rows.iter().map(|r| r.iq_ref).collect();
    let (err, lag) = tracking(t, from, w.samples);
    TorqueFigures {
        mean_nm: m,
        pp_nm: pp(&torque),
        pp_pct: 100.0 * pp(&torque) / m.abs(),
        h6_nm: s[6],
        h12_nm: s[12],
        h24_nm: s[24],
        id_mean_a: mean(&rows.iter().map(|r| r.id).collect::<Vec<_>>()),
        iq_mean_a: mean(&rows.iter().map(|r| r.iq).collect::<Vec<_>>()),
        i_mag_mean_a: mean(&rows.iter().map(|r| r.id.hypot(r.iq)).collect::<Vec<_>>()),
        iq_ref_mean_a: mean(&iq_ref),
        iq_ref_pp_a: pp(&iq_ref),
        current_err_rms_a: err,
        current_err_lag: lag,
        torque_est_pp_nm: pp(&rows.iter().map(|r| r.torque_est).collect::<Vec<_>>()),
        spectrum: s,
    }
}

/// rms of `i(k) - i*(k - lag)` per axis over the window, at the best lag in 0..=3.
pub fn tracking(t: &Trace, from: usize, len: usize) -> ([f64; 2], usize) {
    let mut best = ([f64::INFINITY; 2], 0);
    for lag in 0..=3usize.min(from) {
        let e = |f: &dyn Fn(&Row) -> f64, g: &dyn Fn(&Row) -> f64| {
            let v: Vec<f64> = (from..(from + len).min(t.rows.len()))
                .map(|k| f(&t.rows[k]) - g(&t.rows[k - lag]))
                .collect();
            rms(&v)
        };
        let d = e(&|r| r.id, &|r| r.id_ref);
        let q = e(&|r| r.iq, &|r| r.iq_ref);
        if d.hypot(q) < best.0[0].hypot(best.0[1]) {
            best = ([d, q], lag);
        }
    }
    best
}

/// Fixed point against f64: `|fixed - f64| / |f64|`, %.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Agreement {
    pub mean_pct: f64,
    pub pp_pct: f64,
    pub h12_pct: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct AtSpeed {
    pub rpm: f64,
    pub torque_ref_nm: f64,
    pub window: Window,
    pub window_start_s: f64,
    pub proposed: Pair<TorqueFigures>,
    /// Constant current `(mean id*, mean iq*)` of the fixed-point run, current controller
    /// alone (fixed point).
    pub constant_current: TorqueFigures,
    pub constant_current_command_a: [f64; 2],
    /// `100 (1 - proposed / constant current)` for the p-p and the 12th harmonic.
    pub removed_pp_pct: Pair<f64>,
    pub removed_h12_pct: Pair<f64>,
    pub fixed_vs_f64: Agreement,
}

/// The runs behind one speed.
#[derive(Clone, Debug)]
pub struct Runs {
    pub rpm: f64,
    pub from: usize,
    pub window: Window,
    pub proposed: Pair<Trace>,
    pub constant_current: Trace,
}

#[derive(Clone, Debug, Serialize)]
pub struct Metrics {
    pub speeds: Vec<AtSpeed>,
}

pub struct Ripple {
    pub metrics: Metrics,
    pub runs: Vec<Runs>,
}

impl Runs {
    /// The runs, named `{tag}_proposed_fixed` and so on.
    pub fn traces(&self, tag: &str) -> Vec<(String, &Trace)> {
        vec![
            (format!("{tag}_proposed_fixed"), &self.proposed.fixed),
            (format!("{tag}_proposed_f64"), &self.proposed.float),
            (format!("{tag}_constant_current"), &self.constant_current),
        ]
    }
}

impl Ripple {
    pub fn traces(&self) -> Vec<(String, &Trace)> {
        self.runs
            .iter()
            .flat_map(|r| r.traces(&format!("ripple_{}rpm", r.rpm)))
            .collect()
    }
}

/// The window of a steady state at `rpm`: its start (sample) and length.
pub fn window(b: &Bench, o: &Options, rpm: f64) -> (usize, Window) {
    let spp = b.samples_per_period(rpm);
    let min_p = o
        .min_periods
        .max((o.min_window_samples as f64 / spp).ceil() as usize);
    let w = whole_periods(spp, min_p);
    ((o.settle_s / b.ts()).round() as usize, w)
}

/// One speed on the plant `cfg`.
pub fn at_speed(b: &Bench, o: &Options, cfg: &PlantConfig, rpm: f64) -> Result<(AtSpeed, Runs)> {
    b.require_torque("ripple")?;
    let (from, w) = window(b, o, rpm);
    let n = from + w.samples;
    let cmd = Command {
        torque: TORQUE_NM,
        ..Command::default()
    };
    let prop = b.pair("proposed", &b.proposed, cfg, rpm, n, &|_| cmd)?;
    let fig = prop.map(|t| figures(t, from, &w));
    let rows = prop.fixed.window(from, w.samples);
    let cc = [
        mean(&rows.iter().map(|r| r.id_ref).collect::<Vec<_>>()),
        mean(&rows.iter().map(|r| r.iq_ref).collect::<Vec<_>>()),
    ];
    let base_cmd = Command {
        torque: 0.0,
        id: cc[0],
        iq: cc[1],
    };
    let base = b.run(
        "constant current",
        cfg,
        rpm,
        &mut super::rig::Fixed::new(&b.current.program)?,
        n,
        &|_| base_cmd,
    )?;
    let bf = figures(&base, from, &w);
    let removed = |a: f64, z: f64| 100.0 * (1.0 - a / z);
    let m = AtSpeed {
        rpm,
        torque_ref_nm: TORQUE_NM,
        window: w,
        window_start_s: from as f64 * b.ts(),
        removed_pp_pct: fig.map(|f| removed(f.pp_nm, bf.pp_nm)),
        removed_h12_pct: fig.map(|f| removed(f.h12_nm, bf.h12_nm)),
        fixed_vs_f64: Agreement {
            mean_pct: rel_pct(fig.fixed.mean_nm, fig.float.mean_nm),
            pp_pct: rel_pct(fig.fixed.pp_nm, fig.float.pp_nm),
            h12_pct: rel_pct(fig.fixed.h12_nm, fig.float.h12_nm),
        },
        proposed: fig,
        constant_current: bf,
        constant_current_command_a: cc,
    };
    Ok((
        m,
        Runs {
            rpm,
            from,
            window: w,
            proposed: prop,
            constant_current: base,
        },
    ))
}

pub fn run(b: &Bench, o: &Options, cfg: &PlantConfig) -> Result<Ripple> {
    let mut speeds = vec![];
    let mut runs = vec![];
    for rpm in SPEEDS_RPM {
        let (m, r) = at_speed(b, o, cfg, rpm)?;
        speeds.push(m);
        runs.push(r);
    }
    Ok(Ripple {
        metrics: Metrics { speeds },
        runs,
    })
}

/// Table header and one row per speed (shared with `mismatch`).
pub fn table_head(first: &str) -> String {
    format!(
        "| {first} | mean T (Nm) | mean abs(i) (A) | T p-p fixed / f64 (Nm) | p-p % | constant current p-p (Nm) | p-p removed | 6th / 12th / 24th (Nm) | constant current 6th / 12th / 24th (Nm) | 12th removed | fixed vs f64 (mean, p-p, 12th) |\n|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
}

pub fn table_row(first: &str, s: &AtSpeed) -> String {
    let p = &s.proposed.fixed;
    let q = &s.proposed.float;
    let c = &s.constant_current;
    format!(
        "| {first} | {} | {} | {} / {} | {} % | {} | {} % | {} / {} / {} | {} / {} / {} | {} % | {:.2} / {:.2} / {:.2} % |\n",
        f1(p.mean_nm),
        f1(p.i_mag_mean_a),
        f2(p.pp_nm),
        f2(q.pp_nm),
        f2(p.pp_pct),
        f2(c.pp_nm),
        f1(s.removed_pp_pct.fixed),
        f2(p.h6_nm),
        f2(p.h12_nm),
        f2(p.h24_nm),
        f2(c.h6_nm),
        f2(c.h12_nm),
        f2(c.h24_nm),
        f1(s.removed_h12_pct.fixed),
        s.fixed_vs_f64.mean_pct,
        s.fixed_vs_f64.pp_pct,
        s.fixed_vs_f64.h12_pct,
    )
}

pub fn table(m: &Metrics) -> String {
    let mut t = format!(
        "ripple: {TORQUE_NM} Nm command, steady-state window of whole electrical periods\n\n"
    );
    t += &table_head("rpm");
    for s in &m.speeds {
        t += &table_row(&format!("{}", s.rpm), s);
    }
    t
}

/// Milliseconds of rows.
pub(crate) fn ms(rows: &[Row]) -> Vec<f64> {
    rows.iter().map(|r| r.t * 1e3).collect()
}

/// The charts of one speed's runs; `tag` goes into file names and titles.
pub fn speed_plots(b: &Bench, r: &Runs, tag: &str, what: &str) -> Vec<(String, Figure)> {
    let w = r.window.samples;
    // Waveforms: two electrical periods of the window (spectra: all of it).
    let two = (2 * w / r.window.periods.max(1)).min(w);
    let pf = r.proposed.fixed.window(r.from, two);
    let pq = r.proposed.float.window(r.from, two);
    let cc = r.constant_current.window(r.from, two);
    let col = |rows: &[Row], f: fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let mut out = vec![];
    out.push((
        format!("{tag}_torque.svg"),
        Figure::Lines(Lines {
            title: format!(
                "{what}: plant torque, {} rpm, T* = {TORQUE_NM} Nm (two periods)",
                r.rpm
            ),
            x_label: "t (ms)".into(),
            y_label: "torque (Nm)".into(),
            lines: vec![
                Line::new(
                    "proposed, fixed point",
                    ms(pf),
                    col(pf, |r| r.torque),
                    Pen::Solid(0),
                ),
                Line::new(
                    "proposed, f64",
                    ms(pq),
                    col(pq, |r| r.torque),
                    Pen::Dashed(1),
                ),
                Line::new(
                    "constant current",
                    ms(cc),
                    col(cc, |r| r.torque),
                    Pen::Solid(2),
                ),
            ],
        }),
    ));
    out.push((
        format!("{tag}_iq.svg"),
        Figure::Lines(Lines {
            title: format!("{what}: q-axis current, {} rpm (two periods)", r.rpm),
            x_label: "t (ms)".into(),
            y_label: "iq (A)".into(),
            lines: vec![
                Line::new(
                    "plant iq, proposed",
                    ms(pf),
                    col(pf, |r| r.iq),
                    Pen::Solid(0),
                ),
                Line::new(
                    "iq* (torque loop)",
                    ms(pf),
                    col(pf, |r| r.iq_ref),
                    Pen::Dashed(3),
                ),
                Line::new(
                    "behavior-model iq",
                    ms(pf),
                    col(pf, |r| r.iq_model),
                    Pen::Dashed(4),
                ),
                Line::new(
                    "plant iq, constant current",
                    ms(cc),
                    col(cc, |r| r.iq),
                    Pen::Solid(2),
                ),
            ],
        }),
    ));
    let orders: Vec<usize> = (1..=MAX_ORDER / 6).map(|k| 6 * k).collect();
    let sp = |t: &Trace| {
        let x: Vec<f64> = t.window(r.from, w).iter().map(|r| r.torque).collect();
        let s = order_spectrum(&x, r.window.periods, MAX_ORDER);
        orders.iter().map(|&h| s[h]).collect::<Vec<f64>>()
    };
    out.push((
        format!("{tag}_fft.svg"),
        Figure::Bars(Bars {
            title: format!(
                "{what}: torque harmonics, {} rpm ({} periods)",
                r.rpm, r.window.periods
            ),
            x_label: "electrical order".into(),
            y_label: "amplitude (Nm)".into(),
            categories: orders.iter().map(|h| h.to_string()).collect(),
            groups: vec![
                ("proposed, fixed point".into(), sp(&r.proposed.fixed)),
                ("proposed, f64".into(), sp(&r.proposed.float)),
                ("constant current".into(), sp(&r.constant_current)),
            ],
        }),
    ));
    let vmax = b.c.spec.vmax();
    let mag = |rows: &[Row]| rows.iter().map(|r| r.vd.hypot(r.vq)).collect::<Vec<f64>>();
    out.push((
        format!("{tag}_voltage.svg"),
        Figure::Lines(Lines {
            title: format!("{what}: dq voltage command, {} rpm (two periods)", r.rpm),
            x_label: "t (ms)".into(),
            y_label: "V".into(),
            lines: vec![
                Line::new("vd, proposed", ms(pf), col(pf, |r| r.vd), Pen::Solid(0)),
                Line::new("vq, proposed", ms(pf), col(pf, |r| r.vq), Pen::Solid(1)),
                Line::new("|v|, proposed", ms(pf), mag(pf), Pen::Solid(4)),
                Line::new("|v|, constant current", ms(cc), mag(cc), Pen::Solid(2)),
                Line::new(
                    "limit Vdc/sqrt(3)",
                    vec![pf[0].t * 1e3, pf[pf.len() - 1].t * 1e3],
                    vec![vmax, vmax],
                    Pen::Dashed(3),
                ),
            ],
        }),
    ));
    let all = &r.proposed.fixed.rows;
    out.push((
        format!("{tag}_settling.svg"),
        Figure::Lines(Lines {
            title: format!(
                "{what}: from reset to the window, {} rpm (window from {:.0} ms)",
                r.rpm,
                r.from as f64 * b.ts() * 1e3
            ),
            x_label: "t (ms)".into(),
            y_label: "torque (Nm), iq (A)".into(),
            lines: vec![
                Line::new(
                    "plant torque",
                    ms(all),
                    col(all, |r| r.torque),
                    Pen::Solid(0),
                ),
                Line::new(
                    "torque estimate",
                    ms(all),
                    col(all, |r| r.torque_est),
                    Pen::Dashed(1),
                ),
                Line::new("plant iq", ms(all), col(all, |r| r.iq), Pen::Solid(2)),
            ],
        }),
    ));
    out
}

pub fn plots(b: &Bench, r: &Ripple) -> Vec<(String, Figure)> {
    let mut out = vec![];
    for x in &r.runs {
        out.extend(speed_plots(b, x, &format!("ripple_{}rpm", x.rpm), "ripple"));
    }
    out
}
