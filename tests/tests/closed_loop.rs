//! The closed loop in simulation shows what the method promises (BRIEF §1), on PM270L8 at
//! 1000 rpm and 150 Nm, each measured against its baseline in the same run:
//! - torque-ripple control cuts the plant's torque ripple against a constant current;
//! - the exact flux-map feed-forward tracks the current much better than the L/Psi form
//!   (BRIEF eq. 4), which misses the harmonic back-EMF.
//!
//! `cargo run --release -p pmsmc --example closed_loop -- examples/pm270l8/pmsmc.toml 1000 150`
//! prints the same figures.

use pmsmc::sim::{pp, program_for, rms, simulate};
use pmsmc::spec::FeedForward;
use pmsmc_tests::compiled;

#[test]
fn ripple_control_and_flux_map_feedforward_improve_on_their_baselines() {
    let c = compiled();
    let n = 10_000; // 0.5 s at 50 us
    let ripple = simulate(&c, &c.program, 1000.0, [150.0, 0.0, 0.0], n);
    let mut base = c.spec.clone();
    base.emit.torque_ripple = false;
    let cmd = [0.0, ripple.mean_id_ref, ripple.mean_iq_ref];
    let flux = simulate(&c, &program_for(&c, &base).unwrap(), 1000.0, cmd, n);
    base.current_controller.as_mut().unwrap().feedforward = FeedForward::Inductance;
    let ind = simulate(&c, &program_for(&c, &base).unwrap(), 1000.0, cmd, n);

    let ratio = pp(&ripple.torque) / pp(&flux.torque);
    println!(
        "torque p-p: ripple control {:.2} Nm, constant current {:.2} Nm, ratio {ratio:.3}",
        pp(&ripple.torque),
        pp(&flux.torque)
    );
    assert!(
        ratio < 0.4,
        "torque-ripple control leaves {ratio:.3} of the constant-current ripple"
    );
    // The pulsating current command that does it (BRIEF §4: about 31 A p-p at 200 A).
    assert!(
        pp(&ripple.iq_ref) > 15.0,
        "iq* pulsates {:.1} A p-p",
        pp(&ripple.iq_ref)
    );

    let (e_flux, e_ind) = (
        rms(&flux.iq_err).hypot(rms(&flux.id_err)),
        rms(&ind.iq_err).hypot(rms(&ind.id_err)),
    );
    println!("current error rms: flux-map FF {e_flux:.3} A, inductance FF {e_ind:.3} A");
    assert!(
        e_flux < 0.5,
        "flux-map feed-forward tracks within {e_flux:.3} A rms"
    );
    assert!(
        e_ind > 5.0 * e_flux,
        "the inductance form should be clearly worse: {e_ind:.3} vs {e_flux:.3} A rms"
    );
}

/// Driving the model with the whole applied voltage (the PI's share included) lets the
/// compensation cancel the PI: at 2000 rpm the loop leaves the command, where the default
/// holds it (docs/controllers.md, step 4).
#[test]
fn model_driven_by_the_whole_applied_voltage_loses_the_command() {
    use pmsmc::sim::mean;
    use pmsmc::spec::ModelVoltage;
    let c = compiled();
    let n = 10_000;
    let good = simulate(&c, &c.program, 2000.0, [150.0, 0.0, 0.0], n);
    let mut spec = c.spec.clone();
    spec.current_controller.as_mut().unwrap().model_voltage = ModelVoltage::Applied;
    let applied = program_for(&c, &spec).unwrap();
    let bad = simulate(&c, &applied, 2000.0, [150.0, 0.0, 0.0], n);
    let (tg, tb) = (mean(&good.torque), mean(&bad.torque));
    println!(
        "plant torque at 2000 rpm: model-based {tg:.2} Nm, applied {tb:.2} Nm (command 150 Nm)"
    );
    assert!((tg - 150.0).abs() < 1.5, "default: plant torque {tg:.2} Nm");
    assert!(
        (tb - 150.0).abs() > 50.0,
        "applied: plant torque {tb:.2} Nm stays near the command"
    );
}
