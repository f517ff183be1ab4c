//! (b) The fixed-point step stays within the error bound that the compiler computes and
//! prints (`pmsmc check`), against the independent f64 reference, on 100,000 random vectors.

use pmsmc::interp::Interpreter;
use pmsmc::quantize::bounds;
use pmsmc::reference::Reference;
use pmsmc_tests::{compiled, random_vector, ref_inputs, ref_output, ref_state, rng, state_field};

#[test]
fn fixed_point_within_computed_bound_of_f64_reference() {
    let cmp = compiled();
    let p = &cmp.program;
    let b = bounds(p);
    let reference = Reference::new(&cmp.spec, &cmp.model);
    let mut it = Interpreter::new(p);
    let mut r = rng(0xb0d);
    let mut worst = vec![0.0f64; b.len()];
    for case in 0..100_000 {
        let (inp, st) = random_vector(p, &mut r);
        let mut s_fix = st.clone();
        let o_fix = it.step(&mut s_fix, &inp);
        let mut s_ref = ref_state(p, &st);
        let o_ref = reference.step(&mut s_ref, &ref_inputs(p, &inp));
        for (k, out) in p.outputs.iter().enumerate() {
            let fixed = p.fmt(out.value).to_f64(o_fix[k]);
            let want = ref_output(&o_ref, &out.name);
            let d = (fixed - want).abs();
            worst[k] = worst[k].max(d);
            assert!(
                d <= b[k].2 * (1.0 + 1e-9) + 1e-12 * want.abs(),
                "case {case}: output {} = {fixed} vs reference {want}: |diff| {d:.3e} > bound {:.3e} {}; inputs {inp:?} state {st:?}",
                out.name, b[k].2, b[k].1
            );
        }
        for (k, sv) in p.states.iter().enumerate() {
            let j = p.outputs.len() + k;
            let fixed = p.state_fmt(k).to_f64(s_fix[k]);
            let want = *state_field(&mut s_ref, &sv.name);
            let d = (fixed - want).abs();
            worst[j] = worst[j].max(d);
            assert!(
                d <= b[j].2 * (1.0 + 1e-9) + 1e-12 * want.abs(),
                "case {case}: next {} = {fixed} vs reference {want}: |diff| {d:.3e} > bound {:.3e} {}; inputs {inp:?} state {st:?}",
                sv.name, b[j].2, b[j].1
            );
        }
    }
    for (k, (name, unit, bound)) in b.iter().enumerate() {
        println!("{name:<16} max |fixed - f64| = {:.3e} {unit}  (bound {:.3e})", worst[k], bound);
    }
}
