//! (c) Every table lookup of the step, evaluated at every FEA grid node, gives back the
//! table's value there within the quantization steps: one LSB of the table's storage, one
//! LSB of the result, and one step of the interpolation weight (2^-WB of a cell) on each
//! axis, which is what a node that is not exactly representable (the angle nodes are at
//! multiples of 2^32/36) costs. A wrong index or weight would miss by a whole cell.

use pmsmc::interp::eval_interp;
use pmsmc::ir::{binary_angle, AxisKind, Op, Ty};
use pmsmc_tests::compiled;

#[test]
fn lookups_at_grid_nodes_return_fea_values() {
    let cmp = compiled();
    let p = &cmp.program;
    let mut checked = 0usize;
    for (v, node) in p.nodes.iter().enumerate() {
        let Op::Interp { table, locs } = &node.op else {
            continue;
        };
        let t = &p.tables[*table];
        let pmsmc::ir::TableRepr::Grid { values, fmt, .. } = &t.repr;
        let axes: Vec<_> = t.axes.iter().map(|&a| &p.axes[a]).collect();
        let dims: Vec<usize> = axes.iter().map(|a| a.len).collect();
        let weight_step = (-(p.weight_bits as f64)).exp2();
        let lsb = fmt.unwrap().lsb()
            + p.fmt(v).lsb()
            + (0..dims.len())
                .map(|k| max_neighbour_diff(values, &dims, k) * weight_step)
                .sum::<f64>();
        for (flat, &want) in values.iter().enumerate() {
            let mut rem = flat;
            let mut idx = vec![0usize; dims.len()];
            for k in (0..dims.len()).rev() {
                idx[k] = rem % dims[k];
                rem /= dims[k];
            }
            let xs: Vec<i64> = locs
                .iter()
                .enumerate()
                .map(|(k, &l)| {
                    let Op::Locate { x, .. } = p.nodes[l].op else {
                        unreachable!()
                    };
                    match &axes[k].kind {
                        AxisKind::Linear { start, step } => {
                            assert_eq!(p.nodes[x].ty, Ty::Fixed);
                            p.fmt(x).quantize(start + step * idx[k] as f64)
                        }
                        AxisKind::Angle { offset } => {
                            let a =
                                offset + std::f64::consts::TAU * idx[k] as f64 / axes[k].len as f64;
                            binary_angle(a) as i64
                        }
                    }
                })
                .collect();
            let got = p.fmt(v).to_f64(eval_interp(p, v, &xs));
            assert!(
                (got - want).abs() <= lsb,
                "table {} at node {idx:?}: lookup {got} vs FEA-derived {want} (tolerance {lsb:.3e})",
                t.name
            );
            checked += 1;
        }
    }
    assert!(checked > 10_000, "checked {checked} node lookups");
}

fn max_neighbour_diff(values: &[f64], dims: &[usize], k: usize) -> f64 {
    let stride: usize = dims[k + 1..].iter().product();
    let n = dims[k];
    let mut m: f64 = 0.0;
    for (i, &a) in values.iter().enumerate() {
        let pos = (i / stride) % n;
        let j = if pos + 1 < n {
            i + stride
        } else {
            i - pos * stride
        };
        m = m.max((values[j] - a).abs());
    }
    m
}

/// The torque table holds the FEA torque column itself: check against the model directly.
#[test]
fn torque_table_is_the_fea_column() {
    let cmp = compiled();
    let t = cmp
        .program
        .tables
        .iter()
        .find(|t| t.name == "torque")
        .unwrap();
    let pmsmc::ir::TableRepr::Grid { values, .. } = &t.repr;
    assert_eq!(values, &cmp.model.torque.data);
}
