//! The tables the reference reads, evaluated in f64.
//!
//! Owns: the f64 meaning of a table lookup, written independently of the interpreter and the
//! back ends: for the model, the series in theta at the four current nodes around the point,
//! interpolated bilinearly (the model's own evaluation); for the stored tables, their
//! dequantized numbers — multilinear on a grid (linear axes clamped, the angle periodic), or
//! per current node the mean and harmonics, evaluated with f64 sine and cosine and
//! interpolated bilinearly. Must not: read the IR's nodes, or evaluate anything in fixed
//! point.

use pmsmc::ir::{AxisKind, Program, TableRepr};
use pmsmc::model::{BehaviorModel, Quantity};
use std::f64::consts::TAU;

/// One stored table, as numbers.
#[derive(Clone, Debug)]
struct Stored {
    quantity: String,
    slice: Option<f64>,
    axes: Vec<StoredAxis>,
    kind: Kind,
}

#[derive(Clone, Debug)]
enum StoredAxis {
    Linear {
        start: f64,
        step: f64,
        len: usize,
    },
    Angle {
        offset: f64,
        period: u32,
        len: usize,
    },
}

#[derive(Clone, Debug)]
enum Kind {
    Grid(Vec<f64>),
    /// Per node: `[mean, a_1, b_1, ...]`; the harmonic orders, whether each has a sine.
    Fourier {
        orders: Vec<(u32, bool)>,
        origin: f64,
        rec: Vec<Vec<f64>>,
    },
}

/// The tables of a reference.
#[derive(Clone, Debug)]
pub enum Tables {
    /// The behavior model itself (and the sampling period for the scaled quantities).
    Model { model: Box<BehaviorModel>, ts: f64 },
    /// What a program stores.
    Compiled(Vec<StoredTable>),
}

/// A stored table (opaque).
#[derive(Clone, Debug)]
pub struct StoredTable(Stored);

impl Tables {
    pub fn model(model: &BehaviorModel, ts: f64) -> Tables {
        Tables::Model {
            model: Box::new(model.clone()),
            ts,
        }
    }

    /// The tables program `p` stores, dequantized (its table data only).
    pub fn compiled(p: &Program) -> Tables {
        let mut out = vec![];
        for t in &p.tables {
            if t.quantity.is_empty() {
                continue;
            }
            let axes = t
                .axes
                .iter()
                .map(|&a| {
                    let ax = &p.axes[a];
                    match ax.kind {
                        AxisKind::Linear { start, step } => StoredAxis::Linear {
                            start,
                            step,
                            len: ax.len,
                        },
                        AxisKind::Angle { offset, period } => StoredAxis::Angle {
                            offset,
                            period,
                            len: ax.len,
                        },
                    }
                })
                .collect();
            let kind = match &t.repr {
                TableRepr::Grid { fmt, raw } => {
                    Kind::Grid(raw.iter().map(|&r| fmt.to_f64(r)).collect())
                }
                TableRepr::Fourier {
                    harmonics,
                    origin,
                    mean_fmt,
                    harm_fmt,
                    raw,
                } => {
                    let r = t.repr.record();
                    Kind::Fourier {
                        orders: harmonics.iter().map(|h| (h.k, !h.cos_only)).collect(),
                        origin: *origin,
                        rec: raw
                            .chunks(r)
                            .map(|c| {
                                c.iter()
                                    .enumerate()
                                    .map(|(j, &x)| {
                                        if j == 0 {
                                            mean_fmt.to_f64(x)
                                        } else {
                                            harm_fmt.to_f64(x)
                                        }
                                    })
                                    .collect()
                            })
                            .collect(),
                    }
                }
            };
            out.push(StoredTable(Stored {
                quantity: t.quantity.clone(),
                slice: t.slice,
                axes,
                kind,
            }));
        }
        Tables::Compiled(out)
    }

    /// Quantity `q` (a table name of `docs/controllers.md`: `torque`, `ke_d`,
    /// `linc_dd_per_ts`, `ts_gamma_qq`, `ld`, ...) at (id, iq, theta). Panics on a quantity
    /// the tables do not hold (a bug of the caller).
    pub fn eval(&self, q: &str, id: f64, iq: f64, theta: f64) -> f64 {
        self.eval_with(q, id, iq, theta, true)
    }

    /// The q-axis current for which the torque at `(id_star, iq, theta)` is `t_ref`: the stored
    /// inversion table of a program, or (on the model) the inverse solved here, by bisection
    /// over the model's q-axis grid (beyond the torques the grid reaches, the line of the edge
    /// cell's slope, at least a quarter of the mean slope; the smallest such current where
    /// several give it).
    pub fn torque_inverse(&self, id_star: f64, t_ref: f64, theta: f64) -> f64 {
        match self {
            Tables::Model { model, .. } => {
                let (lo, hi) = (model.iq.start, model.iq.end());
                let id = id_star.clamp(model.id.start, model.id.end());
                let t = |iq: f64| model.eval(&model.torque, id, iq, theta);
                // beyond the grid: the line of the edge cell's slope
                let h = model.iq.step;
                // the slope at least a quarter of the mean slope over the grid
                let floor = 0.25 * (t(hi) - t(lo)) / (hi - lo);
                if t(lo) >= t_ref {
                    let s = ((t(lo + h) - t(lo)) / h).max(floor);
                    return if s > 0.0 {
                        lo + (t_ref - t(lo)) / s
                    } else {
                        lo
                    };
                }
                if t(hi) < t_ref {
                    let s = ((t(hi) - t(hi - h)) / h).max(floor);
                    return if s > 0.0 {
                        hi + (t_ref - t(hi)) / s
                    } else {
                        hi
                    };
                }
                // scan for the first crossing, then halve the bracket
                let n = 256;
                let mut a = lo;
                for k in 1..=n {
                    let b = lo + (hi - lo) * k as f64 / n as f64;
                    if t(b) >= t_ref {
                        let (mut x0, mut x1) = (a, b);
                        while x1 - x0 > 1e-9 * (hi - lo) {
                            let m = 0.5 * (x0 + x1);
                            if t(m) >= t_ref {
                                x1 = m
                            } else {
                                x0 = m
                            }
                        }
                        return 0.5 * (x0 + x1);
                    }
                    a = b;
                }
                hi
            }
            Tables::Compiled(list) => {
                let t = list
                    .iter()
                    .find(|t| t.0.quantity == "iq_for_torque")
                    .unwrap_or_else(|| panic!("the program stores no torque inversion"));
                eval_coords(&t.0, &[t_ref], theta)
            }
        }
    }

    /// Whether the tables hold quantity `q` (the model holds every quantity).
    pub fn has(&self, q: &str) -> bool {
        match self {
            Tables::Model { .. } => true,
            Tables::Compiled(list) => list.iter().any(|t| t.0.quantity == q),
        }
    }

    fn stored(&self, q: &str) -> Option<&Stored> {
        match self {
            Tables::Model { .. } => None,
            Tables::Compiled(list) => list.iter().find(|t| t.0.quantity == q).map(|t| &t.0),
        }
    }

    /// The `"mtpa"` reference's envelope at the scaled speed `u`: `min(t_cap, torque_max(u))`
    /// from the stored table (`t_cap` alone without one), or solved on the model.
    pub fn envelope(&self, u: f64, t_cap: f64, solve: &super::mtpa::Solve) -> f64 {
        match self {
            Tables::Model { .. } => solve.envelope(u, t_cap),
            Tables::Compiled(_) => match self.stored("torque_max") {
                Some(t) => eval_coords(t, &[u], 0.0).min(t_cap),
                None => t_cap,
            },
        }
    }

    /// The `"mtpa"` reference's id* at the torque command `t` (before the envelope) and the
    /// scaled speed `u`: `min(id_mtpa(t), id_fw(t, u))` of the stored tables (`id_mtpa` alone
    /// without a field-weakening table), or solved on the model.
    pub fn d_axis(&self, t: f64, u: f64, t_cap: f64, solve: &super::mtpa::Solve) -> f64 {
        match self {
            Tables::Model { .. } => {
                let t_max = solve.envelope(u, t_cap);
                solve
                    .id_mtpa_node(t, t_cap)
                    .min(solve.id_fw_node(t, u, t_max, t_cap))
            }
            Tables::Compiled(_) => {
                let m = eval_coords(
                    self.stored("id_mtpa")
                        .unwrap_or_else(|| panic!("the program stores no id_mtpa table")),
                    &[t],
                    0.0,
                );
                match self.stored("id_fw") {
                    Some(f) => m.min(eval_coords(f, &[t, u], 0.0)),
                    None => m,
                }
            }
        }
    }

    /// The `"mtpa"` reference's q-axis feed-forward: the current for which the torque at
    /// `(id, iq, theta)` is `t` (the stored table over torque and id, or the model's
    /// inversion at `id`).
    pub fn feedforward(&self, id: f64, t: f64, theta: f64) -> f64 {
        match self {
            Tables::Model { .. } => self.torque_inverse(id, t, theta),
            Tables::Compiled(_) => eval_coords(
                self.stored("iq_for_torque_id")
                    .unwrap_or_else(|| panic!("the program stores no feed-forward table")),
                &[t, id],
                theta,
            ),
        }
    }

    /// As [`Tables::eval`], but never from a table sliced at a constant id: the lookups at
    /// a variable current (the behavior model's), which the program makes from the full
    /// table even where that current equals the constant.
    pub fn eval_unsliced(&self, q: &str, id: f64, iq: f64, theta: f64) -> f64 {
        self.eval_with(q, id, iq, theta, false)
    }

    fn eval_with(&self, q: &str, id: f64, iq: f64, theta: f64, sliced: bool) -> f64 {
        match self {
            Tables::Model { model, ts } => {
                let (qt, k) = model_quantity(model, q, *ts);
                model.eval(qt, id, iq, theta) * k
            }
            Tables::Compiled(list) => {
                let t = list
                    .iter()
                    .find(|t| sliced && t.0.quantity == q && t.0.slice.is_some_and(|s| s == id))
                    .or_else(|| {
                        list.iter()
                            .find(|t| t.0.quantity == q && t.0.slice.is_none())
                    })
                    .unwrap_or_else(|| panic!("the program stores no table {q} for id = {id}"));
                eval_stored(&t.0, id, iq, theta)
            }
        }
    }
}

fn model_quantity<'m>(m: &'m BehaviorModel, q: &str, ts: f64) -> (&'m Quantity, f64) {
    match q {
        "torque" => (&m.torque, 1.0),
        "ke_d" => (&m.ke_d, 1.0),
        "ke_q" => (&m.ke_q, 1.0),
        "linc_dd_per_ts" => (&m.l_dd, 1.0 / ts),
        "linc_dq_per_ts" => (&m.l_dq, 1.0 / ts),
        "linc_qd_per_ts" => (&m.l_qd, 1.0 / ts),
        "linc_qq_per_ts" => (&m.l_qq, 1.0 / ts),
        "ts_gamma_dd" => (&m.g_dd, ts),
        "ts_gamma_dq" => (&m.g_dq, ts),
        "ts_gamma_qd" => (&m.g_qd, ts),
        "ts_gamma_qq" => (&m.g_qq, ts),
        "ld" => (&m.ld_app, 1.0),
        "lq" => (&m.lq_app, 1.0),
        "psi_m" => (&m.psi_m, 1.0),
        _ => panic!("the model has no quantity {q}"),
    }
}

/// (lower node, upper node, weight of the upper) on an axis.
fn cell(a: &StoredAxis, x: f64) -> (usize, usize, f64) {
    match *a {
        StoredAxis::Linear { start, step, len } => {
            if len < 2 {
                return (0, 0, 0.0);
            }
            let p = ((x - start) / step).clamp(0.0, (len - 1) as f64);
            let i = (p.floor() as usize).min(len - 2);
            (i, i + 1, p - i as f64)
        }
        StoredAxis::Angle {
            offset,
            period,
            len,
        } => {
            let p = ((x - offset) * period as f64).rem_euclid(TAU) / TAU * len as f64;
            let i = (p.floor() as usize).min(len - 1);
            (i, (i + 1) % len, p - i as f64)
        }
    }
}

fn eval_stored(t: &Stored, id: f64, iq: f64, theta: f64) -> f64 {
    let lin: Vec<f64> = if t.slice.is_none() {
        vec![id, iq]
    } else {
        vec![iq]
    };
    eval_coords(t, &lin, theta)
}

/// A stored table at the values `lin` of its linear axes and the angle `theta`.
fn eval_coords(t: &Stored, lin: &[f64], theta: f64) -> f64 {
    let mut coords = lin.to_vec();
    coords.push(theta);
    let n = t.axes.len();
    let cells: Vec<(usize, usize, f64)> = t
        .axes
        .iter()
        .zip(&coords)
        .map(|(a, &x)| cell(a, x))
        .collect();
    let dims: Vec<usize> = t
        .axes
        .iter()
        .map(|a| match a {
            StoredAxis::Linear { len, .. } | StoredAxis::Angle { len, .. } => *len,
        })
        .collect();
    let mut sum = 0.0;
    for c in 0..1usize << n {
        let mut w = 1.0;
        let mut idx = 0;
        for k in 0..n {
            let (i, j, f) = cells[k];
            let (node, wk) = if c >> k & 1 == 1 {
                (j, f)
            } else {
                (i, 1.0 - f)
            };
            w *= wk;
            idx = idx * dims[k] + node;
        }
        if w == 0.0 {
            continue;
        }
        let v = match &t.kind {
            Kind::Grid(vals) => vals[idx],
            Kind::Fourier {
                orders,
                origin,
                rec,
            } => {
                let r = &rec[idx];
                let phi = theta - origin;
                let mut s = r[0];
                let mut j = 1;
                for &(k, has_sin) in orders {
                    let (sn, cs) = (k as f64 * phi).sin_cos();
                    s += r[j] * cs;
                    j += 1;
                    if has_sin {
                        s += r[j] * sn;
                        j += 1;
                    }
                }
                s
            }
        };
        sum += w * v;
    }
    sum
}
