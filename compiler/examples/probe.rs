//! Debugging aid: the tables chosen, the bounds and the formats of a spec.
fn main() {
    let path = std::env::args().nth(1).expect("spec path");
    let spec = pmsmc::spec::load(path.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    let (map, _) = pmsmc::ingest::load_flux_map(&spec.tables, spec.pole_pairs)
        .unwrap_or_else(|e| panic!("{e}"));
    let model = pmsmc::model::BehaviorModel::derive_with(&map, spec.pole_pairs, &spec.model)
        .unwrap_or_else(|e| panic!("{e}"));
    let mut prog = pmsmc::controller::build(&spec, &model).unwrap_or_else(|e| panic!("{e}"));
    if let Err(e) = pmsmc::quantize::quantize_unchecked(&mut prog) {
        println!("{e}");
    }
    struct C {
        model: pmsmc::model::BehaviorModel,
    }
    let c = C { model };
    let p = &prog;
    println!(
        "fit: psi {:?} torque {:?} residual {:?}",
        c.model.fit.psi_harmonics, c.model.fit.torque_harmonics, c.model.fit.residual
    );
    for t in &p.tables {
        println!(
            "{:<24} {:>6} B  node {:.3e} ({:.3}%) bound {:.3e}  ho_th {:?} ho_cur {:?}  {}",
            t.name,
            t.bytes(),
            t.error.node_max,
            100.0 * t.error.node_max / t.error.max_abs.max(1e-300),
            t.error.bound,
            t.error.held_out_theta,
            t.error.held_out_current,
            t.choice
        );
    }
    println!("total {} bytes", p.table_bytes());
    for b in pmsmc::quantize::bounds(p) {
        println!(
            "{:<16} total {:.3e} tables {:.3e} arith {:.3e} jump {:.3e} {}",
            b.name, b.total, b.tables, b.arithmetic, b.jump, b.unit
        );
    }
    if std::env::args().nth(2).is_some() {
        for (v, n) in p.nodes.iter().enumerate() {
            let i = n.info.unwrap();
            println!(
                "{v:4} {:<10} {:<18} {:<10} [{:.4e}, {:.4e}] err {:.3e}",
                n.op.mnemonic(),
                p.value_name(v),
                n.fmt.map(|f| f.q()).unwrap_or_default(),
                i.lo,
                i.hi,
                i.err
            );
        }
    }
}
