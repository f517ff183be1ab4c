//! (c) Every table lookup of the step, run by the interpreter at every FEA current node and
//! rotor-angle sample, gives back the behavior model's value there within the table's own
//! representation error (which `compress` measured and `pmsmc check` prints) and the
//! arithmetic's resolution. The model's values come from the f64 model evaluation, not from
//! the stored tables, so a wrong index, weight, harmonic, scale or slice would miss.

use pmsmc::interp::eval_interp;
use pmsmc::ir::{binary_angle, AxisKind, Op, Ty};
use pmsmc_sim::reference::Tables;
use pmsmc_tests::compiled;

#[test]
fn lookups_at_fea_nodes_return_the_model() {
    for cmp in [
        compiled(),
        pmsmc::compile(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/baldor/pmsmc.toml"),
        )
        .unwrap_or_else(|e| panic!("{e}")),
    ] {
        check_nodes(&cmp, false);
    }
}

/// `target.tables = "raw"` (the benchmark's uncompressed baseline): the FEA's grid in 32
/// bits, so at the FEA nodes and angles every lookup is the model's value to within the
/// rounding alone (no representation error allowed in the tolerance).
#[test]
fn the_raw_grid_at_fea_nodes_is_the_model_to_32_bits() {
    let cmp = pmsmc::compile_with(&pmsmc_tests::spec_path(), |s| {
        s.target.tables = pmsmc::spec::TableForms::Raw;
        s.target.table_bits = 32;
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let p = &cmp.program;
    assert!(p.tables.iter().all(|t| matches!(
        &t.repr,
        pmsmc::ir::TableRepr::Grid { fmt, .. } if fmt.width == 32
    )));
    check_nodes(&cmp, true);
}

/// Every lookup at every FEA node against the model: within the table's measured error
/// (`strict`: within the rounding only).
fn check_nodes(cmp: &pmsmc::Compiled, strict: bool) {
    {
        let p = &cmp.program;
        let m = &cmp.model;
        let model = Tables::model(m, cmp.spec.ts);
        let mut checked = 0usize;
        for (v, node) in p.nodes.iter().enumerate() {
            let Op::Interp { table, at, .. } = &node.op else {
                continue;
            };
            let t = &p.tables[*table];
            // the minimum-current reference's tables are not on the FEA grid: their nodes are
            // checked against the reference's own solve in `mtpa.rs`
            if t.quantity.is_empty()
                || matches!(
                    t.quantity.as_str(),
                    "id_mtpa" | "id_fw" | "torque_max" | "iq_for_torque_id"
                )
            {
                continue;
            }
            let tol = if strict { 0.0 } else { t.error.node_max }
                + 1e-6 * t.error.max_abs
                + 4.0 * p.fmt(v).lsb();
            let locs = p.weight_locs(*at).to_vec();
            if t.quantity == "iq_for_torque" {
                // the torque inversion: at its torque nodes and the angle samples, the current
                // the reference solves for (by its own bisection on the model)
                let ax = &p.axes[t.axes[0]];
                let AxisKind::Linear { start, step } = ax.kind else {
                    unreachable!()
                };
                let id_star = cmp.spec.torque_controller.unwrap().id_ref;
                for j in 0..ax.len {
                    let tq = start + step * j as f64;
                    for c in 0..m.theta.len {
                        let theta = m.theta.node(c);
                        let Op::Locate { x, .. } = p.nodes[locs[0]].op else {
                            unreachable!()
                        };
                        let mut xs = vec![p.fmt(x).quantize(tq)];
                        if locs.len() > 1 {
                            xs.push(binary_angle(theta) as i64);
                        }
                        let got = p.fmt(v).to_f64(eval_interp(p, v, &xs, binary_angle(theta)));
                        let want = model.torque_inverse(id_star, tq, theta);
                        assert!(
                            (got - want).abs() <= tol,
                            "torque inversion at {tq} Nm, theta {theta:.4}: lookup {got} A vs model {want} A (tolerance {tol:.3e})"
                        );
                        checked += 1;
                    }
                }
                continue;
            }
            for a in 0..m.id.len {
                let id = m.id.node(a);
                if t.slice.is_some_and(|s| (s - id).abs() > 1e-9) {
                    continue;
                }
                for b in 0..m.iq.len {
                    let iq = m.iq.node(b);
                    for c in 0..m.theta.len {
                        let theta = m.theta.node(c);
                        let xs: Vec<i64> = locs
                            .iter()
                            .map(|&l| {
                                let Op::Locate { x, axis, .. } = p.nodes[l].op else {
                                    unreachable!()
                                };
                                match p.axes[axis].kind {
                                    AxisKind::Angle { .. } => binary_angle(theta) as i64,
                                    AxisKind::Linear { .. } => {
                                        assert_eq!(p.nodes[x].ty, Ty::Fixed);
                                        let coord = if p.axes[axis].name == "id" { id } else { iq };
                                        p.fmt(x).quantize(coord)
                                    }
                                }
                            })
                            .collect();
                        let got = p.fmt(v).to_f64(eval_interp(p, v, &xs, binary_angle(theta)));
                        let want = model.eval(&t.quantity, id, iq, theta);
                        assert!(
                            (got - want).abs() <= tol,
                            "table {} at id {id}, iq {iq}, theta {theta:.4}: lookup {got} vs model {want} (tolerance {tol:.3e})",
                            t.name
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 1_000, "checked {checked} node lookups");
    }
}
