//! Interval analysis of the ideal (exact-arithmetic) value of every node.

use super::tables::{Facts, Iv};
use crate::ir::*;

/// Where the inputs and the states are taken from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Domain {
    /// Inputs and states within their declared ranges: where the error bounds hold.
    Declared,
    /// Any raw input, and any raw state its format can hold: where nothing may overflow.
    Safety,
}

/// The value range of every node (`Fixed`: engineering units; `Loc`: cells; others: unused).
pub fn analyse(p: &Program, facts: &[Facts], domain: Domain, state_fmt: &[Format]) -> Vec<Iv> {
    let _ = domain;
    let mut r: Vec<Iv> = Vec::with_capacity(p.nodes.len());
    for (v, n) in p.nodes.iter().enumerate() {
        let iv = match &n.op {
            Op::Input(k) => {
                let port = &p.inputs[*k];
                match (port.ty, domain) {
                    (Ty::Fixed, Domain::Declared) => Iv::new(port.lo, port.hi),
                    (Ty::Fixed, Domain::Safety) => {
                        let f = n.fmt.unwrap_or(Format::new(32, 0));
                        Iv::new(f.min_value(), f.max_value())
                    }
                    _ => Iv::new(0.0, std::f64::consts::TAU),
                }
            }
            Op::State(k) => {
                let s = &p.states[*k];
                match domain {
                    Domain::Declared => Iv::new(s.lo, s.hi),
                    Domain::Safety => {
                        let f = state_fmt[*k];
                        Iv::new(f.min_value(), f.max_value())
                    }
                }
            }
            Op::Const(c) => Iv::point(*c),
            Op::Add(a, b) => r[*a].add(r[*b]),
            Op::Sub(a, b) => r[*a].sub(r[*b]),
            Op::Neg(a) => r[*a].neg(),
            Op::Mul(a, b) => {
                if a == b {
                    let x = r[*a];
                    let m = x.mag();
                    let l = if x.lo <= 0.0 && x.hi >= 0.0 {
                        0.0
                    } else {
                        x.lo.abs().min(x.hi.abs()).powi(2)
                    };
                    Iv::new(l, m * m)
                } else {
                    r[*a].mul(r[*b])
                }
            }
            Op::Rescale(a) => r[*a],
            Op::Clamp { x, lo, hi } => r[*x].clamp(*lo, *hi),
            Op::Select {
                then, otherwise, ..
            } => r[*then].hull(r[*otherwise]),
            Op::Locate { axis, x, .. } => {
                let ax = &p.axes[*axis];
                match ax.kind {
                    AxisKind::Linear { start, step } => {
                        let end = start + step * (ax.len - 1) as f64;
                        let c = r[*x].clamp(start, end);
                        Iv::new((c.lo - start) / step, (c.hi - start) / step)
                    }
                    AxisKind::Angle { .. } => Iv::new(0.0, ax.len as f64),
                }
            }
            Op::Phase { .. } | Op::Advance { .. } | Op::Turns(_) => {
                Iv::new(0.0, std::f64::consts::TAU)
            }
            Op::Status(cs) => Iv::new(0.0, ((1u64 << cs.len()) - 1) as f64),
            Op::Weights(_) => Iv::new(0.0, 1.0),
            // the ideal value is the exact evaluation of the table as stored
            Op::Interp { table, .. } => facts[*table].range,
            Op::Trig(_) => Iv::new(-1.0, 1.0),
            Op::DiskLimit { r: rad, .. } => Iv::new(-rad, *rad),
            Op::Part(a, k) => {
                let Op::DiskLimit { x, y, r: rad, .. } = p.nodes[*a].op else {
                    let _ = k;
                    r.push(Iv::new(-1.0, 1.0));
                    continue;
                };
                match k {
                    0 => r[x].clamp(-rad, rad),
                    1 => r[y].clamp(-rad, rad),
                    _ => Iv::new(0.0, 1.0),
                }
            }
        };
        let _ = v;
        r.push(iv);
    }
    r
}
