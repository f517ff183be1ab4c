//! The behavior motor model in engineering units (f64), as the front ends deliver it, and the
//! tables derived from it at compile time.
//!
//! Owns: the grid types, multilinear interpolation in f64, and the derivation of incremental
//! inductances, their inverse, the back-EMF tables and the apparent-inductance form.
//! Must not: know about fixed point, the IR, or any file format. Front ends build a
//! [`FluxMap`]; [`BehaviorModel::derive`] does the rest.
//!
//! Conventions: currents are peak values in A (amplitude-invariant dq), flux linkages in Vs,
//! torque in Nm, the rotor angle is electrical, in rad, in the frame of the tables.

use crate::error::{Diagnostic, Result};
use std::f64::consts::TAU;
use std::path::PathBuf;

/// A uniform, non-periodic axis: `start + k * step` for `k in 0..len`, `step > 0`.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub name: String,
    pub unit: &'static str,
    pub start: f64,
    pub step: f64,
    pub len: usize,
}

impl Axis {
    pub fn end(&self) -> f64 {
        self.start + self.step * (self.len - 1) as f64
    }
    pub fn node(&self, k: usize) -> f64 {
        self.start + self.step * k as f64
    }
    /// The index of the node nearest to zero (the lower index on a tie): where the behavior
    /// model's current starts after a reset.
    pub fn nearest_to_zero(&self) -> usize {
        let mut best = 0;
        for k in 1..self.len {
            if self.node(k).abs() < self.node(best).abs() {
                best = k;
            }
        }
        best
    }

    /// Fractional index of `x`, clamped to `[0, len-1]`.
    pub fn position(&self, x: f64) -> f64 {
        ((x - self.start) / self.step).clamp(0.0, (self.len - 1) as f64)
    }
}

/// A uniform periodic axis over one electrical revolution: nodes at `offset + k * 2pi/len`.
#[derive(Clone, Debug, PartialEq)]
pub struct AngleAxis {
    /// Electrical angle of node 0, rad, in `[0, 2pi)`.
    pub offset: f64,
    /// Number of distinct positions; 1 means the map has no position dependence.
    pub len: usize,
}

impl AngleAxis {
    pub fn step(&self) -> f64 {
        TAU / self.len as f64
    }
    pub fn node(&self, k: usize) -> f64 {
        (self.offset + self.step() * k as f64).rem_euclid(TAU)
    }
    /// Fractional index in `[0, len)` of the electrical angle `theta` (any real value).
    pub fn position(&self, theta: f64) -> f64 {
        let p = ((theta - self.offset).rem_euclid(TAU)) / self.step();
        if p >= self.len as f64 {
            0.0
        } else {
            p
        }
    }
}

/// Values over (id, iq, theta), row-major: `data[(i_id * n_iq + i_iq) * n_theta + i_theta]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid3 {
    pub name: String,
    pub unit: &'static str,
    pub dims: [usize; 3],
    pub data: Vec<f64>,
}

impl Grid3 {
    pub fn zeros(name: &str, unit: &'static str, dims: [usize; 3]) -> Self {
        Grid3 {
            name: name.to_string(),
            unit,
            dims,
            data: vec![0.0; dims[0] * dims[1] * dims[2]],
        }
    }
    pub fn idx(&self, a: usize, b: usize, c: usize) -> usize {
        (a * self.dims[1] + b) * self.dims[2] + c
    }
    pub fn at(&self, a: usize, b: usize, c: usize) -> f64 {
        self.data[self.idx(a, b, c)]
    }
    pub fn set(&mut self, a: usize, b: usize, c: usize, v: f64) {
        let i = self.idx(a, b, c);
        self.data[i] = v;
    }
    pub fn max_abs(&self) -> f64 {
        self.data.iter().fold(0.0, |m, v| m.max(v.abs()))
    }
    pub fn map(&self, name: &str, unit: &'static str, f: impl Fn(f64) -> f64) -> Grid3 {
        Grid3 {
            name: name.to_string(),
            unit,
            dims: self.dims,
            data: self.data.iter().map(|&v| f(v)).collect(),
        }
    }
    /// Multilinear interpolation at fractional indices (p0, p1 clamped to the grid, p2
    /// periodic). The interpolation order is axis 0, then 1, then 2 (it does not matter in
    /// exact arithmetic).
    pub fn interp_pos(&self, p: [f64; 3]) -> f64 {
        let [n0, n1, n2] = self.dims;
        let split = |x: f64, n: usize| -> (usize, f64) {
            if n == 1 {
                return (0, 0.0);
            }
            let i = (x.floor() as usize).min(n - 2);
            (i, x - i as f64)
        };
        let (i0, w0) = split(p[0].clamp(0.0, (n0 - 1) as f64), n0);
        let (i1, w1) = split(p[1].clamp(0.0, (n1 - 1) as f64), n1);
        let (i2, w2) = if n2 == 1 {
            (0, 0.0)
        } else {
            let i = (p[2].floor() as usize).min(n2 - 1);
            (i, p[2] - i as f64)
        };
        let j0 = (i0 + 1).min(n0 - 1);
        let j1 = (i1 + 1).min(n1 - 1);
        let j2 = (i2 + 1) % n2;
        let l = |a: f64, b: f64, w: f64| a + (b - a) * w;
        let c = |b: usize, c: usize| l(self.at(i0, b, c), self.at(j0, b, c), w0);
        let c00 = c(i1, i2);
        let c10 = c(j1, i2);
        let c01 = c(i1, j2);
        let c11 = c(j1, j2);
        l(l(c00, c10, w1), l(c01, c11, w1), w2)
    }
}

/// Where the tables came from, for the comments in emitted code.
#[derive(Clone, Debug, PartialEq)]
pub struct Source {
    pub file: PathBuf,
    /// Data rows read (header excluded).
    pub rows: usize,
    /// FNV-1a 64 of the file's bytes, so emitted code names the exact input.
    pub fnv64: u64,
}

/// The flux-map form as a front end delivers it: psi_d, psi_q and T over (id, iq, theta).
#[derive(Clone, Debug, PartialEq)]
pub struct FluxMap {
    pub source: Source,
    pub id: Axis,
    pub iq: Axis,
    pub theta: AngleAxis,
    pub psi_d: Grid3,
    pub psi_q: Grid3,
    /// FEA torque; `None` when the file has no torque column (then derived from the fluxes).
    pub torque: Option<Grid3>,
}

/// The behavior model with every table the controllers use, all on the flux map's grid.
#[derive(Clone, Debug, PartialEq)]
pub struct BehaviorModel {
    pub source: Source,
    pub pole_pairs: u32,
    pub id: Axis,
    pub iq: Axis,
    pub theta: AngleAxis,
    pub psi_d: Grid3,
    pub psi_q: Grid3,
    /// Torque, Nm (the FEA torque, or 1.5 p (psi_d iq - psi_q id) when the file has none).
    pub torque: Grid3,
    /// Incremental inductances d psi_x / d i_y, H.
    pub l_dd: Grid3,
    pub l_dq: Grid3,
    pub l_qd: Grid3,
    pub l_qq: Grid3,
    /// Inverse of the incremental inductance matrix, 1/H, inverted node by node.
    pub g_dd: Grid3,
    pub g_dq: Grid3,
    pub g_qd: Grid3,
    pub g_qq: Grid3,
    /// Back-EMF per electrical rad/s, Vs: ke = d psi/d theta + J psi.
    pub ke_d: Grid3,
    pub ke_q: Grid3,
    /// Apparent-inductance form (BRIEF eq. 4): psi_d = Ld id + Psi, psi_q = Lq iq.
    pub ld_app: Grid3,
    pub lq_app: Grid3,
    pub psi_m: Grid3,
}

/// Derivative along a non-periodic uniform axis at node k: central inside, one-sided at
/// the ends.
fn diff_axis(f: impl Fn(usize) -> f64, k: usize, n: usize, h: f64) -> f64 {
    if n < 2 {
        return 0.0;
    }
    if k == 0 {
        (f(1) - f(0)) / h
    } else if k == n - 1 {
        (f(n - 1) - f(n - 2)) / h
    } else {
        (f(k + 1) - f(k - 1)) / (2.0 * h)
    }
}

impl BehaviorModel {
    /// Derive every controller table from a flux map. Fails if the map is not physically
    /// consistent (an incremental inductance matrix that is not positive definite).
    pub fn derive(map: &FluxMap, pole_pairs: u32) -> Result<BehaviorModel> {
        let dims = [map.id.len, map.iq.len, map.theta.len];
        if dims[0] < 2 || dims[1] < 2 {
            return Err(Diagnostic::input(format!(
                "the grid needs at least 2 values of id and of iq, has {} x {}",
                dims[0], dims[1]
            ))
            .file(&map.source.file));
        }
        let (hd, hq, ht) = (map.id.step, map.iq.step, map.theta.step());
        let pd = &map.psi_d;
        let pq = &map.psi_q;
        let m = |n: &str, u: &'static str| Grid3::zeros(n, u, dims);
        let (mut l_dd, mut l_dq, mut l_qd, mut l_qq) = (
            m("L_dd", "H"),
            m("L_dq", "H"),
            m("L_qd", "H"),
            m("L_qq", "H"),
        );
        let (mut g_dd, mut g_dq, mut g_qd, mut g_qq) = (
            m("Gamma_dd", "1/H"),
            m("Gamma_dq", "1/H"),
            m("Gamma_qd", "1/H"),
            m("Gamma_qq", "1/H"),
        );
        let (mut ke_d, mut ke_q) = (m("ke_d", "Vs"), m("ke_q", "Vs"));
        let (mut ld_app, mut lq_app, mut psi_m) = (m("Ld", "H"), m("Lq", "H"), m("Psi", "Vs"));
        let mut torque = m("T", "Nm");
        let nt = dims[2];
        for a in 0..dims[0] {
            for b in 0..dims[1] {
                for c in 0..nt {
                    let ldd = diff_axis(|k| pd.at(k, b, c), a, dims[0], hd);
                    let ldq = diff_axis(|k| pd.at(a, k, c), b, dims[1], hq);
                    let lqd = diff_axis(|k| pq.at(k, b, c), a, dims[0], hd);
                    let lqq = diff_axis(|k| pq.at(a, k, c), b, dims[1], hq);
                    let det = ldd * lqq - ldq * lqd;
                    if !(ldd > 0.0 && lqq > 0.0 && det > 0.0) {
                        return Err(Diagnostic::input(format!(
                            "the flux map is not physically consistent at id = {} A, iq = {} A, \
                             theta = {:.2} deg: the incremental inductance matrix \
                             [[{ldd:.3e}, {ldq:.3e}], [{lqd:.3e}, {lqq:.3e}]] H is not positive \
                             definite (psi_d must rise with id and psi_q with iq)",
                            map.id.node(a),
                            map.iq.node(b),
                            map.theta.node(c).to_degrees()
                        ))
                        .file(&map.source.file));
                    }
                    l_dd.set(a, b, c, ldd);
                    l_dq.set(a, b, c, ldq);
                    l_qd.set(a, b, c, lqd);
                    l_qq.set(a, b, c, lqq);
                    g_dd.set(a, b, c, lqq / det);
                    g_dq.set(a, b, c, -ldq / det);
                    g_qd.set(a, b, c, -lqd / det);
                    g_qq.set(a, b, c, ldd / det);
                    let (dpd, dpq) = if nt < 2 {
                        (0.0, 0.0)
                    } else {
                        let (cp, cm) = ((c + 1) % nt, (c + nt - 1) % nt);
                        (
                            (pd.at(a, b, cp) - pd.at(a, b, cm)) / (2.0 * ht),
                            (pq.at(a, b, cp) - pq.at(a, b, cm)) / (2.0 * ht),
                        )
                    };
                    ke_d.set(a, b, c, dpd - pq.at(a, b, c));
                    ke_q.set(a, b, c, dpq + pd.at(a, b, c));
                    let (id, iq) = (map.id.node(a), map.iq.node(b));
                    torque.set(
                        a,
                        b,
                        c,
                        match &map.torque {
                            Some(t) => t.at(a, b, c),
                            None => {
                                1.5 * pole_pairs as f64
                                    * (pd.at(a, b, c) * iq - pq.at(a, b, c) * id)
                            }
                        },
                    );
                    // Apparent form. Psi is psi_d at id = 0 (interpolated along id, clamped),
                    // for the same iq and theta; at id = 0 or iq = 0 the apparent inductance
                    // is its limit, the incremental one.
                    let p0 = map.id.position(0.0);
                    let pm = {
                        let i = (p0.floor() as usize).min(dims[0] - 2);
                        let w = p0 - i as f64;
                        pd.at(i, b, c) + (pd.at(i + 1, b, c) - pd.at(i, b, c)) * w
                    };
                    psi_m.set(a, b, c, pm);
                    let eps_d = 1e-6 * hd;
                    ld_app.set(
                        a,
                        b,
                        c,
                        if id.abs() < eps_d {
                            ldd
                        } else {
                            (pd.at(a, b, c) - pm) / id
                        },
                    );
                    let eps_q = 1e-6 * hq;
                    lq_app.set(
                        a,
                        b,
                        c,
                        if iq.abs() < eps_q {
                            lqq
                        } else {
                            pq.at(a, b, c) / iq
                        },
                    );
                }
            }
        }
        Ok(BehaviorModel {
            source: map.source.clone(),
            pole_pairs,
            id: map.id.clone(),
            iq: map.iq.clone(),
            theta: map.theta.clone(),
            psi_d: map.psi_d.clone(),
            psi_q: map.psi_q.clone(),
            torque,
            l_dd,
            l_dq,
            l_qd,
            l_qq,
            g_dd,
            g_dq,
            g_qd,
            g_qq,
            ke_d,
            ke_q,
            ld_app,
            lq_app,
            psi_m,
        })
    }

    /// Fractional grid position of an operating point (currents clamped to the grid).
    pub fn position(&self, id: f64, iq: f64, theta: f64) -> [f64; 3] {
        [
            self.id.position(id),
            self.iq.position(iq),
            self.theta.position(theta),
        ]
    }

    /// Interpolate one table at (id, iq, theta), currents clamped to the grid.
    pub fn eval(&self, table: &Grid3, id: f64, iq: f64, theta: f64) -> f64 {
        table.interp_pos(self.position(id, iq, theta))
    }
}
