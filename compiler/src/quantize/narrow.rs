//! Word lengths of the multiplication operands on a core without a 32x32 -> 64 multiply
//! (Cortex-M0: `MULS` gives the low 32 bits of a product).
//!
//! A product of two 16-bit operands is one `MULS`; of a 32-bit and a 16-bit operand, two
//! `MULS` on 16-bit halves; of two 32-bit operands, a library call of some forty
//! instructions. Each operand narrowed to 16 bits adds a rounding whose effect on every
//! output is known from the error forms (the sensitivities do not depend on formats). The
//! pass starts from every operand narrowed, and widens the operand whose rounding costs the
//! most budget until every output is within its budget, or nothing is left to widen.

use super::forms::Src;
use super::tables::Iv;
use super::{finalize, over_budget};
use crate::error::Result;
use crate::ir::*;

/// One candidate narrowing: operand `k` (0 or 1) of the product `mul`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Cand {
    mul: V,
    k: usize,
}

pub fn narrow(p: &mut Program) -> Result<()> {
    // The analysis of the program as built (32-bit operands everywhere).
    let mut base = p.clone();
    finalize(&mut base)?;
    let mut cands: Vec<Cand> = vec![];
    for (v, n) in base.nodes.iter().enumerate() {
        if let Op::Mul(a, b) = n.op {
            if a == b {
                cands.push(Cand { mul: v, k: 0 });
                continue;
            }
            for (k, o) in [a, b].into_iter().enumerate() {
                if base.fmt(o).width > 16 {
                    cands.push(Cand { mul: v, k });
                }
            }
        }
    }
    let mut on: Vec<bool> = vec![true; cands.len()];
    // Sensitivity of every budgeted output to each candidate's rounding (a 16-bit LSB of the
    // operand times the other operand's range, through the product's own error).
    let outputs = budgeted(&base);
    let an_forms = {
        let facts: Vec<_> = base
            .tables
            .iter()
            .map(|t| super::tables::facts(&base, t))
            .collect();
        let decl: Vec<Iv> = base
            .nodes
            .iter()
            .map(|n| {
                let i = n.info.expect("finalized");
                Iv::new(i.lo, i.hi)
            })
            .collect();
        super::forms::forms(&base, &decl, &facts)
    };
    let cost: Vec<Vec<f64>> = cands
        .iter()
        .map(|c| {
            let Op::Mul(a, b) = base.nodes[c.mul].op else {
                unreachable!()
            };
            let (o, other) = if c.k == 0 { (a, b) } else { (b, a) };
            let io = base.info(o);
            let lsb16 = Format::fitting(16, io.lo - io.err, io.hi + io.err)
                .map(|f| f.lsb())
                .unwrap_or(f64::INFINITY);
            let iother = base.info(other);
            let j = Iv::new(iother.lo, iother.hi).mag() * if a == b { 2.0 } else { 1.0 };
            outputs
                .iter()
                .map(|&(v, _)| an_forms[v].coef(Src::Node(c.mul)).mag() * j * lsb16)
                .collect()
        })
        .collect();
    let base_err: Vec<f64> = outputs
        .iter()
        .map(|&(v, _)| {
            let i = base.info(v);
            i.err - i.err_tables
        })
        .collect();
    // Greedy: widen the candidate that uses the most of an exceeded budget.
    loop {
        let total: Vec<f64> = (0..outputs.len())
            .map(|o| {
                base_err[o]
                    + cands
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| on[*i])
                        .map(|(i, _)| cost[i][o])
                        .sum::<f64>()
            })
            .collect();
        let worst = (0..outputs.len())
            .filter(|&o| total[o] > 0.9 * outputs[o].1)
            .max_by(|&x, &y| (total[x] / outputs[x].1).total_cmp(&(total[y] / outputs[y].1)));
        let Some(o) = worst else { break };
        let pick = (0..cands.len())
            .filter(|&i| on[i] && cost[i][o] > 0.0)
            .max_by(|&x, &y| cost[x][o].total_cmp(&cost[y][o]));
        match pick {
            Some(i) => on[i] = false,
            None => break,
        }
    }
    // The estimate is first order: check the result, and widen the costliest narrowing of
    // an output still over its budget until none is (or none is left).
    let original = p.clone();
    loop {
        let mut trial = original.clone();
        apply(&mut trial, &cands, &on);
        finalize(&mut trial)?;
        let over = over_budget(&trial);
        if over.is_empty() || !on.iter().any(|&x| x) {
            apply(p, &cands, &on);
            return Ok(());
        }
        let worst = over
            .iter()
            .filter_map(|(name, got, lim, _)| {
                outputs_named(&base, &outputs, name).map(|o| (o, got / lim))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|x| x.0);
        let pick = match worst {
            Some(o) => (0..cands.len())
                .filter(|&i| on[i])
                .max_by(|&x, &y| cost[x][o].total_cmp(&cost[y][o])),
            None => (0..cands.len()).find(|&i| on[i]),
        };
        match pick {
            Some(i) => on[i] = false,
            None => {
                apply(p, &cands, &on);
                return Ok(());
            }
        }
    }
}

/// The index in `outputs` of the output or next state called `name` (`x'` for a state).
fn outputs_named(p: &Program, outputs: &[(V, f64)], name: &str) -> Option<usize> {
    let node = p
        .outputs
        .iter()
        .find(|o| o.name == name)
        .map(|o| o.value)
        .or_else(|| {
            p.states
                .iter()
                .find(|s| format!("{}'", s.name) == name)
                .map(|s| s.next)
        })?;
    outputs.iter().position(|&(v, _)| v == node)
}

/// The budgeted outputs and next states: (node, budget).
fn budgeted(p: &Program) -> Vec<(V, f64)> {
    let mut v = vec![];
    for o in &p.outputs {
        if let Some(b) = p.budget.of(o.budget) {
            v.push((o.value, b));
        }
    }
    for s in &p.states {
        if let Some(b) = p.budget.of(s.budget) {
            v.push((s.next, b));
        }
    }
    v
}

/// Insert a 16-bit `Rescale` before every narrowed operand (one per narrowed node; a
/// constant gets a 16-bit copy instead).
fn apply(p: &mut Program, cands: &[Cand], on: &[bool]) {
    let mut want: Vec<(V, usize)> = cands
        .iter()
        .zip(on)
        .filter(|(_, &o)| o)
        .map(|(c, _)| (c.mul, c.k))
        .collect();
    want.sort_unstable();
    let old = std::mem::take(&mut p.nodes);
    let mut map: Vec<V> = vec![usize::MAX; old.len()];
    // narrowed copy of an old node, by old index
    let mut narrowed: Vec<Option<V>> = vec![None; old.len()];
    let mut nodes: Vec<Node> = vec![];
    for (v, n) in old.iter().enumerate() {
        let mut n = n.clone();
        for o in n.op.operands_mut() {
            *o = map[*o];
        }
        if let Op::Mul(a, b) = n.op {
            let mut ops = [a, b];
            let old_ops = match old[v].op {
                Op::Mul(x, y) => [x, y],
                _ => unreachable!(),
            };
            for k in 0..2 {
                let square = old_ops[0] == old_ops[1];
                let hit = want.binary_search(&(v, k)).is_ok()
                    || (square && k == 1 && want.binary_search(&(v, 0)).is_ok());
                if !hit {
                    continue;
                }
                let src_old = old_ops[k];
                let nv = match narrowed[src_old] {
                    Some(x) => x,
                    None => {
                        let src = &old[src_old];
                        let node = match src.op {
                            Op::Const(c) => Node {
                                op: Op::Const(c),
                                ty: Ty::Fixed,
                                fmt: None,
                                name: src.name.clone(),
                                unit: src.unit,
                                doc: src.doc.clone().map(|d| format!("{d} (16 bits)")),
                                info: None,
                                range_hint: None,
                                pin: None,
                                width: Some(16),
                                basis: false,
                                chain: false,
                            },
                            _ => Node {
                                op: Op::Rescale(map[src_old]),
                                ty: Ty::Fixed,
                                fmt: None,
                                name: src.name.as_ref().map(|s| format!("{s}_16")),
                                unit: src.unit,
                                doc: None,
                                info: None,
                                range_hint: None,
                                pin: None,
                                width: Some(16),
                                basis: false,
                                chain: false,
                            },
                        };
                        nodes.push(node);
                        let x = nodes.len() - 1;
                        narrowed[src_old] = Some(x);
                        x
                    }
                };
                ops[k] = nv;
            }
            n.op = Op::Mul(ops[0], ops[1]);
        }
        nodes.push(n);
        map[v] = nodes.len() - 1;
    }
    for x in narrowed.iter().flatten() {
        nodes[*x].width = Some(16);
    }
    p.nodes = nodes;
    for port in &mut p.inputs {
        port.node = map[port.node];
    }
    for s in &mut p.states {
        s.node = map[s.node];
        s.next = map[s.next];
    }
    for o in &mut p.outputs {
        o.value = map[o.value];
    }
}
