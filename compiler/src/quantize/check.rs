//! The structural checks every later pass and back end relies on: topological order,
//! operand types, table and axis consistency.

use crate::error::{Diagnostic, Result};
use crate::ir::*;

pub fn types(p: &Program) -> Result<()> {
    let bad = |v: V, m: String| {
        Err(Diagnostic::internal(format!(
            "node {v} ({}): {m}",
            p.value_name(v)
        )))
    };
    for (v, n) in p.nodes.iter().enumerate() {
        for o in n.op.operands() {
            if o >= v {
                return bad(v, format!("uses node {o}, which is not earlier"));
            }
        }
        let ty = |o: V| p.nodes[o].ty;
        let want = |o: V, t: Ty| -> Result<()> {
            if ty(o) != t {
                return bad(
                    v,
                    format!("expects a {t:?} operand, node {o} is {:?}", ty(o)),
                );
            }
            Ok(())
        };
        let own = match &n.op {
            Op::Input(k) => {
                if *k >= p.inputs.len() {
                    return bad(v, "input port out of range".into());
                }
                p.inputs[*k].ty
            }
            Op::State(k) => {
                if *k >= p.states.len() {
                    return bad(v, "state out of range".into());
                }
                Ty::Fixed
            }
            Op::Const(c) => {
                if !c.is_finite() {
                    return bad(v, "constant is not finite".into());
                }
                Ty::Fixed
            }
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) => {
                want(*a, Ty::Fixed)?;
                want(*b, Ty::Fixed)?;
                Ty::Fixed
            }
            Op::Neg(a) | Op::Rescale(a) => {
                want(*a, Ty::Fixed)?;
                Ty::Fixed
            }
            Op::Clamp { x, lo, hi } => {
                want(*x, Ty::Fixed)?;
                if !(lo <= hi) {
                    return bad(v, "clamp bounds cross".into());
                }
                Ty::Fixed
            }
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => {
                for o in [a, b, then, otherwise] {
                    want(*o, Ty::Fixed)?;
                }
                Ty::Fixed
            }
            Op::Locate { axis, x, .. } => {
                let Some(ax) = p.axes.get(*axis) else {
                    return bad(v, "axis out of range".into());
                };
                if ax.len < 2 {
                    return bad(v, format!("axis {} has fewer than 2 nodes", ax.name));
                }
                match ax.kind {
                    AxisKind::Linear { step, .. } => {
                        if !(step > 0.0) {
                            return bad(v, "axis step not positive".into());
                        }
                        want(*x, Ty::Fixed)?
                    }
                    AxisKind::Angle { .. } => want(*x, Ty::Angle)?,
                }
                Ty::Loc
            }
            Op::Advance { theta, turns } => {
                want(*theta, Ty::Angle)?;
                want(*turns, Ty::Fixed)?;
                Ty::Angle
            }
            Op::Phase { theta, .. } => {
                want(*theta, Ty::Angle)?;
                Ty::Angle
            }
            Op::Turns(x) => {
                want(*x, Ty::Fixed)?;
                Ty::Angle
            }
            Op::Status(cs) => {
                if cs.len() > 31 {
                    return bad(v, "a status word holds at most 31 flags".into());
                }
                for &c in cs {
                    if !matches!(p.nodes[c].op, Op::Clamp { .. }) {
                        return bad(v, format!("status flag {c} is not a clamp"));
                    }
                }
                if n.pin != Some(Format::new(32, 0)) {
                    return bad(
                        v,
                        "a status word is pinned to 32 bits, 0 fraction bits".into(),
                    );
                }
                Ty::Fixed
            }
            Op::Trig(ph) => {
                want(*ph, Ty::Angle)?;
                Ty::Pair
            }
            Op::Weights(locs) => {
                if locs.is_empty() || locs.len() > 3 {
                    return bad(v, "weights over 1 to 3 axes only".into());
                }
                for &l in locs {
                    want(l, Ty::Loc)?;
                }
                Ty::Weights
            }
            Op::Interp {
                table, at, basis, ..
            } => {
                let Some(t) = p.tables.get(*table) else {
                    return bad(v, "table out of range".into());
                };
                want(*at, Ty::Weights)?;
                let locs = p.weight_locs(*at);
                if locs.len() != t.axes.len() {
                    return bad(
                        v,
                        format!(
                            "{} locations for the {} axes of table {}",
                            locs.len(),
                            t.axes.len(),
                            t.name
                        ),
                    );
                }
                for (&l, &a) in locs.iter().zip(&t.axes) {
                    if !matches!(p.nodes[l].op, Op::Locate { axis, .. } if axis == a) {
                        return bad(
                            v,
                            format!("location {l} is not on axis {a} of table {}", t.name),
                        );
                    }
                }
                let dims: usize = t.axes.iter().map(|&a| p.axes[a].len).product();
                let (nodes, need_basis) = match &t.repr {
                    TableRepr::Grid { raw, fmt } => {
                        if !matches!(fmt.width, 8 | 16 | 32) {
                            return bad(v, "table width not 8, 16 or 32".into());
                        }
                        (raw.len(), 0)
                    }
                    TableRepr::Fourier {
                        raw,
                        mean_fmt,
                        harm_fmt,
                        ..
                    } => {
                        if mean_fmt.width != 16 || !matches!(harm_fmt.width, 8 | 16) {
                            return bad(
                                v,
                                "Fourier table widths: mean 16, harmonics 8 or 16".into(),
                            );
                        }
                        if harm_fmt.frac + p.basis_frac < mean_fmt.frac {
                            return bad(v, "Fourier harmonic scale coarser than the mean's by more than the basis".into());
                        }
                        if raw.len() % t.repr.record() != 0 {
                            return bad(v, "Fourier records incomplete".into());
                        }
                        (raw.len() / t.repr.record(), t.repr.basis_len())
                    }
                };
                if nodes != dims {
                    return bad(
                        v,
                        format!("table {} has {nodes} nodes for a {dims}-node grid", t.name),
                    );
                }
                if basis.len() != need_basis {
                    return bad(
                        v,
                        format!(
                            "{} basis values for table {} (needs {need_basis})",
                            basis.len(),
                            t.name
                        ),
                    );
                }
                for &b in basis {
                    want(b, Ty::Fixed)?;
                    if !p.nodes[b].basis {
                        return bad(
                            v,
                            "a basis value must be a cosine, a sine or a rotation of them".into(),
                        );
                    }
                }
                Ty::Fixed
            }
            Op::DiskLimit { x, y, r, .. } => {
                want(*x, Ty::Fixed)?;
                want(*y, Ty::Fixed)?;
                if !(r.is_finite() && *r > 0.0) {
                    return bad(v, "disk radius".into());
                }
                Ty::Pair
            }
            Op::Part(a, k) => {
                let ok = match p.nodes[*a].op {
                    Op::DiskLimit { .. } => *k <= 2,
                    Op::Trig(_) => *k <= 1,
                    _ => false,
                };
                if !ok {
                    return bad(
                        v,
                        "part of something that is not a disk limit or a trig".into(),
                    );
                }
                Ty::Fixed
            }
        };
        if own != n.ty {
            return bad(v, format!("has type {:?}, its op gives {own:?}", n.ty));
        }
    }
    for s in &p.states {
        if p.nodes[s.next].ty != Ty::Fixed {
            return Err(Diagnostic::internal(format!(
                "state {}: next value is not a number",
                s.name
            )));
        }
    }
    for o in &p.outputs {
        if !matches!(p.nodes[o.value].ty, Ty::Fixed | Ty::Angle) {
            return Err(Diagnostic::internal(format!(
                "output {} is not a number",
                o.name
            )));
        }
    }
    Ok(())
}
