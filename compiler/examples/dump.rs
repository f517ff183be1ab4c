//! Debug aid: print every node of a spec's program with its format, range and error bound,
//! even when quantization fails. `cargo run -p pmsmc --example dump -- <spec>`
fn main() {
    let path = std::env::args().nth(1).expect("usage: dump <spec>");
    let spec = pmsmc::spec::load(path.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    let (map, _) = pmsmc::ingest::load_flux_map(&spec.tables, spec.pole_pairs)
        .unwrap_or_else(|e| panic!("{e}"));
    let model = pmsmc::model::BehaviorModel::derive(&map, spec.pole_pairs)
        .unwrap_or_else(|e| panic!("{e}"));
    let mut p = pmsmc::build::build(&spec, &model);
    let r = pmsmc::quantize::quantize(&mut p);
    print!("{}", pmsmc::report::dump_nodes(&p));
    if let Err(e) = r {
        println!("{e}");
    }
}
