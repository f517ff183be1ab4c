//! (c) Every table lookup of the step, evaluated at every FEA grid node, gives back the
//! table's value there within one quantization step of the table's storage format.

use pmsmc::interp::eval_interp;
use pmsmc::ir::{binary_angle, AxisKind, Op, Ty};
use pmsmc_tests::compiled;

#[test]
fn lookups_at_grid_nodes_return_fea_values() {
    let cmp = compiled();
    let p = &cmp.program;
    let mut checked = 0usize;
    for (v, node) in p.nodes.iter().enumerate() {
        let Op::Interp { table, locs } = &node.op else { continue };
        let t = &p.tables[*table];
        let pmsmc::ir::TableRepr::Grid { values, fmt, .. } = &t.repr;
        let lsb = fmt.unwrap().lsb();
        let axes: Vec<_> = t.axes.iter().map(|&a| &p.axes[a]).collect();
        let dims: Vec<usize> = axes.iter().map(|a| a.len).collect();
        let total: usize = dims.iter().product();
        for flat in 0..total {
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
                    let Op::Locate { x, .. } = p.nodes[l].op else { unreachable!() };
                    match &axes[k].kind {
                        AxisKind::Linear { start, step } => {
                            assert_eq!(p.nodes[x].ty, Ty::Fixed);
                            p.fmt(x).quantize(start + step * idx[k] as f64)
                        }
                        AxisKind::Angle { offset } => {
                            let a = offset + std::f64::consts::TAU * idx[k] as f64 / axes[k].len as f64;
                            binary_angle(a) as i64
                        }
                    }
                })
                .collect();
            let got = p.fmt(v).to_f64(eval_interp(p, v, &xs));
            let want = values[flat];
            assert!(
                (got - want).abs() <= lsb,
                "table {} at node {idx:?}: lookup {got} vs FEA-derived {want} (LSB {lsb:.3e})",
                t.name
            );
            checked += 1;
        }
    }
    assert!(checked > 10_000, "checked {checked} node lookups");
}

/// The torque table holds the FEA torque column itself: check against the model directly.
#[test]
fn torque_table_is_the_fea_column() {
    let cmp = compiled();
    let t = cmp.program.tables.iter().find(|t| t.name == "torque").unwrap();
    let pmsmc::ir::TableRepr::Grid { values, .. } = &t.repr;
    assert_eq!(values, &cmp.model.torque.data);
}
