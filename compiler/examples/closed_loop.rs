//! Debug aid: run the compiled controller (interpreter) against the float plant and print
//! statistics of the last electrical periods. `cargo run -p pmsmc --example closed_loop -- <spec> <rpm> <torque>`
use pmsmc::interp::Interpreter;
use pmsmc::ir::binary_angle;
use pmsmc::reference::plant::Plant;

#[allow(clippy::type_complexity)]
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let c = pmsmc::compile(a[1].as_ref()).unwrap_or_else(|e| panic!("{e}"));
    let rpm: f64 = a[2].parse().unwrap();
    let t_ref: f64 = a[3].parse().unwrap();
    let p = &c.program;
    let spec = &c.spec;
    let mut plant = Plant::new(&c.model, spec.resistance, spec.ts);
    let mut it = Interpreter::new(p);
    let mut s = it.reset_state();
    let omega = rpm / 60.0 * std::f64::consts::TAU * spec.pole_pairs as f64;
    let fin = |n: &str| p.fmt(p.inputs.iter().find(|x| x.name == n).unwrap().node);
    let oi = |n: &str| p.outputs.iter().position(|o| o.name == n).unwrap();
    let of = |k: usize, raw: &[i64]| p.fmt(p.outputs[k].value).to_f64(raw[k]);
    let n = 20000;
    let mut rows = vec![];
    for k in 0..n {
        let theta = omega * spec.ts * k as f64;
        let st = plant.state();
        let inp: Vec<i64> = p
            .inputs
            .iter()
            .map(|port| match port.name.as_str() {
                "id" => fin("id").quantize(st.id),
                "iq" => fin("iq").quantize(st.iq),
                "theta" => binary_angle(theta) as i64,
                "omega" => fin("omega").quantize(omega),
                "torque_ref" => fin("torque_ref").quantize(if k < 100 { 0.0 } else { t_ref }),
                _ => 0,
            })
            .collect();
        let o = it.step(&mut s, &inp);
        let (vd, vq) = (of(oi("vd"), &o), of(oi("vq"), &o));
        let ps = plant.step(vd, vq, theta, omega);
        rows.push((
            of(oi("torque_est"), &o),
            of(oi("iq_ref"), &o),
            ps.torque,
            ps.iq,
            ps.id,
            vd,
            vq,
            of(oi("iq_model"), &o),
        ));
    }
    if std::env::var("REF").is_ok() {
        reference_run(&c, rpm, t_ref);
    }
    for (k, r) in rows.iter().enumerate().step_by(500).take(30) {
        println!("k {k:6} T_est {:8.3} iq_ref {:8.3} T {:8.3} plant iq {:8.3} id {:8.3} vd {:8.3} vq {:8.3} iq_model {:8.3}", r.0, r.1, r.2, r.3, r.4, r.5, r.6, r.7);
    }
    let tail = &rows[n - 5000..];
    let stat = |f: &dyn Fn(&(f64, f64, f64, f64, f64, f64, f64, f64)) -> f64| {
        let v: Vec<f64> = tail.iter().map(f).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let mn = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let mx = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        format!(
            "mean {mean:9.3}  min {mn:9.3}  max {mx:9.3}  p-p {:8.3}",
            mx - mn
        )
    };
    println!("torque_est   {}", stat(&|r| r.0));
    println!("iq_ref       {}", stat(&|r| r.1));
    println!("plant torque {}", stat(&|r| r.2));
    println!("plant iq     {}", stat(&|r| r.3));
    println!("plant id     {}", stat(&|r| r.4));
    println!("iq_model     {}", stat(&|r| r.7));
    println!("vd           {}", stat(&|r| r.5));
    println!("vq           {}", stat(&|r| r.6));
}

#[allow(dead_code, clippy::type_complexity)]
fn reference_run(c: &pmsmc::Compiled, rpm: f64, t_ref: f64) {
    use pmsmc::reference::closed_loop::{run_reference, Command, Scenario};
    let rows = run_reference(
        &c.spec,
        &c.model,
        20000,
        &Scenario::torque(
            rpm,
            Command::Step {
                t_step: 0.005,
                before: 0.0,
                after: t_ref,
            },
        ),
    );
    for r in rows.iter().step_by(1000) {
        println!("ref k {:6} T_est {:8.3} iq_ref {:8.3} plant iq {:8.3} id {:8.3} T {:8.3} vd {:8.3} vq {:8.3} iq_model {:8.3}",
            r.k, r.outputs.torque_est, r.outputs.iq_ref, r.plant.iq, r.plant.id, r.plant.torque, r.vd, r.vq, r.outputs.iq_model);
    }
}
