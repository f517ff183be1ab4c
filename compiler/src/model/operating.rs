//! The behavior model's operating points for a commanded torque, solved at compile time: the
//! least current for a mean torque (MTPA), the constant-torque curves and the steady-state
//! voltage along them, the current on such a curve that keeps the voltage within a limit
//! (field weakening), the maximum torque per voltage (MTPV) and the voltage- and
//! current-limited torque envelope.
//!
//! Owns: these solves on the model, in f64. Must not: know the spec, the IR or fixed point
//! (the caller passes the drive's numbers in a [`Drive`]).
//!
//! Definitions (docs/controllers.md, "The current reference"):
//! - the mean torque `Tm(i)`: the mean over one electrical period of the model's torque at
//!   the constant current `i` ([`BehaviorModel::mean_at`]);
//! - the constant-torque curve `C(T)`: the currents with `Tm = T`, parameterized by `id`
//!   (`iq` the smallest on the grid's q-axis span that reaches `T`);
//! - the steady-state voltage at the constant current `i` and the electrical speed `w`:
//!   `v(theta) = R i + v_dt i/|i| + w ke(i, theta)` (`ke = dpsi/dtheta + J psi`, the model's
//!   back-EMF, harmonics included; `v_dt` the largest magnitude of the dead-time
//!   compensation), and `V(i, w)` its largest magnitude over twice the model's angle samples.

use super::BehaviorModel;
use std::f64::consts::TAU;

/// The drive's numbers the limits depend on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drive {
    /// Phase resistance, ohm.
    pub resistance: f64,
    /// The largest magnitude of the dead-time compensation voltage, V (along the current).
    pub dead_time_v: f64,
    /// The steady-state voltage the reference may use, V (the modulator's limit less the
    /// margin).
    pub v_limit: f64,
    /// The largest current magnitude the reference may use, A.
    pub current_max: f64,
    /// The d- and q-axis spans the solves search (within the grid and the declared ranges), A.
    pub id_span: (f64, f64),
    pub iq_span: (f64, f64),
}

/// One current with the model's back-EMF at the voltage angles.
#[derive(Clone, Debug)]
pub struct Point {
    pub id: f64,
    pub iq: f64,
    ke: Vec<[f64; 2]>,
}

impl Point {
    pub fn magnitude(&self) -> f64 {
        self.id.hypot(self.iq)
    }
    /// `V(i, w)`: the largest steady-state voltage magnitude over the period, V.
    pub fn voltage(&self, d: &Drive, omega: f64) -> f64 {
        let n = self.magnitude();
        let (ud, uq) = if n > 0.0 {
            (self.id / n, self.iq / n)
        } else {
            (0.0, 0.0)
        };
        let bd = d.resistance * self.id + d.dead_time_v * ud;
        let bq = d.resistance * self.iq + d.dead_time_v * uq;
        self.ke
            .iter()
            .map(|k| (bd + omega * k[0]).hypot(bq + omega * k[1]))
            .fold(0.0, f64::max)
    }
}

impl Point {
    /// The highest speed at which this current's voltage stays within the limit: per
    /// voltage angle the positive root `w` of `|b + w ke|^2 = v_limit^2` (`b = R i + v_dt
    /// i/|i|`), the least over the angles (0 where `|b|` alone exceeds the limit). `V(i, w)`
    /// is convex in `w` and below the limit at `w = 0`, so the current is within the limit
    /// exactly for `0 <= w <= speed_limit`.
    pub fn speed_limit(&self, d: &Drive) -> f64 {
        let n = self.magnitude();
        let (ud, uq) = if n > 0.0 {
            (self.id / n, self.iq / n)
        } else {
            (0.0, 0.0)
        };
        let b = [
            d.resistance * self.id + d.dead_time_v * ud,
            d.resistance * self.iq + d.dead_time_v * uq,
        ];
        let c = b[0] * b[0] + b[1] * b[1] - d.v_limit * d.v_limit;
        if c >= 0.0 {
            return 0.0;
        }
        self.ke
            .iter()
            .map(|k| {
                let a = k[0] * k[0] + k[1] * k[1];
                if a == 0.0 {
                    return f64::INFINITY;
                }
                let h = b[0] * k[0] + b[1] * k[1];
                (-h + (h * h - a * c).sqrt()) / a
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// A constant-torque curve sampled at ascending `id` (only where the grid reaches the torque).
#[derive(Clone, Debug)]
pub struct Curve {
    pub torque: f64,
    pub points: Vec<Point>,
}

/// The current the field weakening chooses on a curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weakened {
    pub id: f64,
    pub iq: f64,
    /// Some current on the curve keeps the voltage within the limit (else `id` is where the
    /// voltage is least: the curve's MTPV point).
    pub feasible: bool,
}

/// The solves on one model for one drive.
pub struct Solver<'m> {
    m: &'m BehaviorModel,
    d: Drive,
    /// `[cos k phi, sin k phi]` at the voltage angles of the back-EMF's nonzero
    /// coefficients: `(index, value per angle)`.
    basis: Vec<(usize, Vec<f64>)>,
    /// The number of voltage angles.
    angles: usize,
    /// The `id` values the curves are sampled at.
    ids: Vec<f64>,
}

/// Golden-section minimum of `f` on `[a, b]`.
fn golden(mut a: f64, mut b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - r * (b - a);
    let mut x2 = a + r * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..26 {
        if f1 <= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = f(x2);
        }
    }
    0.5 * (a + b)
}

/// A root of `g` in `[a, b]` where `g(a) <= 0 < g(b)` (Illinois, then bisection).
fn root(mut a: f64, mut b: f64, g: impl Fn(f64) -> f64) -> f64 {
    let (mut ga, mut gb) = (g(a), g(b));
    let mut side = 0;
    for _ in 0..100 {
        if (b - a).abs() <= 1e-10 * (1.0 + a.abs().max(b.abs())) {
            break;
        }
        let mut x = (a * gb - b * ga) / (gb - ga);
        if !(x > a && x < b) {
            x = 0.5 * (a + b);
        }
        let gx = g(x);
        if gx <= 0.0 {
            a = x;
            ga = gx;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        } else {
            b = x;
            gb = gx;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        }
    }
    0.5 * (a + b)
}

impl<'m> Solver<'m> {
    pub fn new(m: &'m BehaviorModel, d: Drive) -> Solver<'m> {
        let n = m.theta.len;
        let angles = 2 * n.max(1);
        // the coefficients some node of ke_d or ke_q has (the fit keeps few harmonics)
        let used = |c: usize| m.ke_d.coef.iter().chain(&m.ke_q.coef).any(|x| x[c] != 0.0);
        let basis = (0..n)
            .filter(|&c| used(c))
            .map(|c| {
                let vals = (0..angles)
                    .map(|j| {
                        let phi = TAU * j as f64 / angles as f64;
                        match c {
                            0 => 1.0,
                            _ if n.is_multiple_of(2) && c == n - 1 => ((n / 2) as f64 * phi).cos(),
                            _ if c % 2 == 1 => (c.div_ceil(2) as f64 * phi).cos(),
                            _ => ((c / 2) as f64 * phi).sin(),
                        }
                    })
                    .collect();
                (c, vals)
            })
            .collect();
        let (lo, hi) = d.id_span;
        let h = m.id.step / 8.0;
        let k = ((hi - lo) / h).ceil().max(1.0) as usize;
        let ids = (0..=k)
            .map(|j| lo + (hi - lo) * j as f64 / k as f64)
            .collect();
        Solver {
            m,
            d,
            basis,
            angles,
            ids,
        }
    }

    pub fn drive(&self) -> &Drive {
        &self.d
    }

    /// `Tm(id, iq)`, Nm.
    pub fn mean_torque(&self, id: f64, iq: f64) -> f64 {
        self.m.mean_at(&self.m.torque, id, iq)
    }

    /// The smallest `iq` of the q-axis span with `Tm(id, iq) = t`, if `Tm` reaches `t` there.
    pub fn iq_on_curve(&self, t: f64, id: f64) -> Option<f64> {
        let (lo, hi) = self.d.iq_span;
        let g = |iq: f64| self.mean_torque(id, iq) - t;
        if g(lo) >= 0.0 {
            return Some(lo);
        }
        // the first bracket of a scan at the grid step, then the root in it
        let n = ((hi - lo) / self.m.iq.step).ceil().max(1.0) as usize;
        let mut a = lo;
        for j in 1..=n {
            let b = lo + (hi - lo) * j as f64 / n as f64;
            if g(b) > 0.0 {
                return Some(root(a, b, g));
            }
            if g(b) == 0.0 {
                return Some(b);
            }
            a = b;
        }
        None
    }

    /// The current `(id, iq)` with the model's back-EMF at the voltage angles.
    pub fn point(&self, id: f64, iq: f64) -> Point {
        let kd = self.m.series_at(&self.m.ke_d, id, iq);
        let kq = self.m.series_at(&self.m.ke_q, id, iq);
        let mut ke = vec![[0.0; 2]; self.angles];
        for (c, vals) in &self.basis {
            let (a, b) = (kd[*c], kq[*c]);
            for (k, v) in ke.iter_mut().zip(vals) {
                k[0] += a * v;
                k[1] += b * v;
            }
        }
        Point { id, iq, ke }
    }

    fn on_curve(&self, t: f64, id: f64) -> Option<Point> {
        self.iq_on_curve(t, id).map(|iq| self.point(id, iq))
    }

    /// `C(t)` at the sampling `id`s (an eighth of the grid step).
    pub fn curve(&self, t: f64) -> Curve {
        Curve {
            torque: t,
            points: self
                .ids
                .iter()
                .filter_map(|&id| self.on_curve(t, id))
                .collect(),
        }
    }

    /// The least current with the mean torque `t` (MTPA): the smallest `|i|` on `C(t)`, from
    /// a scan of the sampled curve and a golden-section search around its least sample.
    /// `None` where the grid does not reach `t`.
    pub fn mtpa(&self, t: f64) -> Option<(f64, f64)> {
        let mag = |id: f64| match self.iq_on_curve(t, id) {
            Some(iq) => id.hypot(iq),
            None => f64::INFINITY,
        };
        let (k, best) = self
            .ids
            .iter()
            .map(|&id| mag(id))
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        if !best.is_finite() {
            return None;
        }
        let a = self.ids[k.saturating_sub(1)];
        let b = self.ids[(k + 1).min(self.ids.len() - 1)];
        let id = golden(a, b, mag);
        let id = if mag(id) <= best { id } else { self.ids[k] };
        self.iq_on_curve(t, id).map(|iq| (id, iq))
    }

    /// The voltage along `C(t)` at `id`, V (infinite where the curve does not reach).
    fn curve_voltage(&self, t: f64, id: f64, omega: f64) -> f64 {
        self.on_curve(t, id)
            .map_or(f64::INFINITY, |p| p.voltage(&self.d, omega))
    }

    /// Field weakening on `c` at `omega`: the largest `id` on the curve whose voltage is
    /// within the limit (the top of the curve where the whole curve is), refined by a root
    /// search on the curve itself; where no current is, the current of least voltage (the
    /// curve's MTPV point), refined by a golden-section search.
    pub fn weaken(&self, c: &Curve, omega: f64) -> Option<Weakened> {
        let lim = self.d.v_limit;
        let v: Vec<f64> = c.points.iter().map(|p| p.voltage(&self.d, omega)).collect();
        let top = c.points.len().checked_sub(1)?;
        if v[top] <= lim {
            let p = &c.points[top];
            return Some(Weakened {
                id: p.id,
                iq: p.iq,
                feasible: true,
            });
        }
        let g = |id: f64| self.curve_voltage(c.torque, id, omega) - lim;
        if let Some(k) = (0..top).rev().find(|&k| v[k] <= lim) {
            let id = root(c.points[k].id, c.points[k + 1].id, g);
            let iq = self.iq_on_curve(c.torque, id)?;
            return Some(Weakened {
                id,
                iq,
                feasible: true,
            });
        }
        let (k, _) = v
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .expect("a curve with points");
        let a = c.points[k.saturating_sub(1)].id;
        let b = c.points[(k + 1).min(top)].id;
        let id = golden(a, b, |id| self.curve_voltage(c.torque, id, omega));
        let id = if self.curve_voltage(c.torque, id, omega) <= v[k] {
            id
        } else {
            c.points[k].id
        };
        let iq = self.iq_on_curve(c.torque, id)?;
        Some(Weakened {
            id,
            iq,
            feasible: false,
        })
    }

    /// The highest speed at which some current of `C(t)` within the current limit keeps the
    /// voltage within the voltage limit: the largest [`Point::speed_limit`] over the stretch
    /// of the curve around its least current where `|i| <= current_max`, from a scan of the
    /// stretch and a golden-section search around its best sample (its current is the
    /// curve's maximum-torque-per-voltage point, or where the stretch ends at the current
    /// limit). `None` where the grid does not reach `t` or no current of the curve is within
    /// the current limit.
    pub fn speed_limit(&self, t: f64) -> Option<f64> {
        let (id0, iq0) = self.mtpa(t)?;
        let imax = self.d.current_max;
        if id0.hypot(iq0) > imax {
            return None;
        }
        let mag = |id: f64| {
            self.iq_on_curve(t, id)
                .map_or(f64::INFINITY, |iq| id.hypot(iq))
        };
        let (lo_end, hi_end) = self.d.id_span;
        let lo = if mag(lo_end) <= imax {
            lo_end
        } else {
            root(lo_end, id0, |id| imax - mag(id))
        };
        let hi = if mag(hi_end) <= imax {
            hi_end
        } else {
            root(id0, hi_end, |id| mag(id) - imax)
        };
        let at = |id: f64| self.on_curve(t, id).map_or(0.0, |p| p.speed_limit(&self.d));
        let n = ((hi - lo) / (self.m.id.step / 8.0)).ceil().max(2.0) as usize;
        let xs: Vec<f64> = (0..=n)
            .map(|j| lo + (hi - lo) * j as f64 / n as f64)
            .collect();
        let ws: Vec<f64> = xs.iter().map(|&x| at(x)).collect();
        let (k, &best) = ws.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
        let x = golden(xs[k.saturating_sub(1)], xs[(k + 1).min(n)], |id| -at(id));
        Some(at(x).max(best))
    }

    /// The speed up to which the least current for `t` keeps the voltage within the limit
    /// (base speed; `None` where the grid does not reach `t`).
    pub fn base_speed(&self, t: f64) -> Option<f64> {
        let (id, iq) = self.mtpa(t)?;
        Some(self.point(id, iq).speed_limit(&self.d))
    }

    /// The largest mean torque reachable at the current limit (the MTPA torque of
    /// `current_max`), up to `t_hi`.
    pub fn torque_at_current_limit(&self, t_hi: f64) -> f64 {
        let over = |t: f64| match self.mtpa(t) {
            Some((id, iq)) => id.hypot(iq) - self.d.current_max,
            None => f64::INFINITY,
        };
        if over(t_hi) <= 0.0 {
            return t_hi;
        }
        root(0.0, t_hi, over)
    }

    /// The torque envelope at each speed of `omegas`: the largest mean torque up to `t_cap`
    /// (at most the torque at the current limit) that some current reaches within both
    /// limits (0 where even zero torque is out of reach): the root in `t` of
    /// `speed_limit(t) = omega` in the bracket a scan of `n + 1` torques gives (the scan is
    /// shared by the speeds).
    pub fn torque_envelope(&self, omegas: &[f64], t_cap: f64, n: usize) -> Vec<f64> {
        let w = |t: f64| self.speed_limit(t).unwrap_or(0.0);
        let ts: Vec<f64> = (0..=n).map(|j| t_cap * j as f64 / n as f64).collect();
        let ws: Vec<f64> = ts.iter().map(|&t| w(t)).collect();
        omegas
            .iter()
            .map(|&omega| {
                if ws[n] >= omega {
                    return t_cap;
                }
                match (0..n).rev().find(|&j| ws[j] >= omega) {
                    Some(j) => root(ts[j], ts[j + 1], |x| omega - w(x)),
                    None => 0.0,
                }
            })
            .collect()
    }
}
