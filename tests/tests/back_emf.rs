//! The back-EMF keeps the harmonics the ripple controller exists for: at every
//! current node of the PM270L8 data where the 12th electrical harmonic of ke matters (at
//! least a tenth of its largest amplitude), its amplitude in the behavior model is within 1 %
//! of the spectral value of the raw FEA samples, and in the compiled (stored, compressed)
//! table within 1 % of the largest such amplitude.
//!
//! The reference is computed here from the raw samples the front end read (`Compiled::map`)
//! with a naive DFT written in this file: `ke_d = dpsi_d/dtheta - psi_q`,
//! `ke_q = dpsi_q/dtheta + psi_d`, harmonic k of a derivative being `i k` times harmonic k.
//! It shares no code with the model's series, its fit or the compiler's tables.

use pmsmc_sim::reference::Tables;
use std::f64::consts::TAU;

/// Harmonic `k` of samples uniform over one revolution, as a complex amplitude
/// `(2/n) sum x_m e^(-i k 2 pi m / n)`.
fn dft_k(x: &[f64], k: usize) -> (f64, f64) {
    let n = x.len() as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (m, v) in x.iter().enumerate() {
        let p = TAU * (k * m) as f64 / n;
        re += v * p.cos();
        im -= v * p.sin();
    }
    (2.0 * re / n, 2.0 * im / n)
}

#[test]
fn twelfth_harmonic_of_the_back_emf_within_one_percent_of_the_data() {
    let c = pmsmc_tests::compiled();
    let map = &c.map;
    let tables = Tables::compiled(&c.program);
    let (n_id, n_iq, n) = (map.id.len, map.iq.len, map.theta.len);
    let k = 12;
    // the data's 12th harmonic of ke_d and ke_q at every node
    let mut data = vec![];
    for a in 0..n_id {
        for b in 0..n_iq {
            let d: Vec<f64> = (0..n).map(|m| map.psi_d.at(a, b, m)).collect();
            let q: Vec<f64> = (0..n).map(|m| map.psi_q.at(a, b, m)).collect();
            let (dr, di) = dft_k(&d, k);
            let (qr, qi) = dft_k(&q, k);
            let kf = k as f64;
            // i k D - Q and i k Q + D
            let ke_d = (-kf * di - qr, kf * dr - qi);
            let ke_q = (-kf * qi + dr, kf * qr + di);
            data.push((a, b, ke_d.0.hypot(ke_d.1), ke_q.0.hypot(ke_q.1)));
        }
    }
    let top = data.iter().fold(0.0f64, |m, x| m.max(x.2).max(x.3));
    assert!(
        top > 1e-3,
        "the data has a 12th harmonic in ke: {top:.3e} Vs"
    );
    // the compiled table sampled finely over one revolution (a Fourier table is exact in
    // the angle; a grid one would show its interpolation here)
    let fine = 4 * n;
    let mut checked = 0;
    let mut worst: [(f64, String); 2] = [(0.0, String::new()), (0.0, String::new())];
    for &(a, b, dd, dq) in &data {
        let (id, iq) = (map.id.node(a), map.iq.node(b));
        for (name, want) in [("ke_d", dd), ("ke_q", dq)] {
            if want < 0.1 * top {
                continue;
            }
            let model = if name == "ke_d" {
                &c.model.ke_d
            } else {
                &c.model.ke_q
            };
            let m = pmsmc::model::spectral::amplitude(model.node(a, b), k);
            let x: Vec<f64> = (0..fine)
                .map(|j| {
                    tables.eval(
                        name,
                        id,
                        iq,
                        map.theta.offset + TAU * j as f64 / fine as f64,
                    )
                })
                .collect();
            let (sr, si) = dft_k(&x, k);
            let stored = sr.hypot(si);
            for (what, got) in [("model", m), ("stored table", stored)] {
                // the model within 1 % of the node's own amplitude; the stored table (8-bit
                // harmonics under budget.tables_percent) within 1 % of the largest amplitude
                let rel = (got - want).abs() / if what == "model" { want } else { top };
                let w = &mut worst[(what != "model") as usize];
                if rel > w.0 {
                    *w = (
                        rel,
                        format!("{name} at id {id} A, iq {iq} A: {got:.5e} vs data {want:.5e} Vs"),
                    );
                }
                assert!(
                    rel <= 0.01,
                    "{what} {name} at id {id} A, iq {iq} A: 12th harmonic {got:.5e} Vs, the data's {want:.5e} Vs ({:.2} % of the scale off)",
                    100.0 * rel
                );
            }
            checked += 1;
        }
    }
    println!(
        "12th harmonic of ke at {checked} node quantities (>= 10 % of the largest, {top:.3e} Vs): model worst {:.4} % of its own amplitude ({}); stored table worst {:.3} % of the largest ({})",
        100.0 * worst[0].0,
        worst[0].1,
        100.0 * worst[1].0,
        worst[1].1
    );
    assert!(checked >= 10, "only {checked} nodes checked");
}
