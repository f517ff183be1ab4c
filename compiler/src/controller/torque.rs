//! The torque estimate and the torque-ripple controller: a PI on the commanded torque less
//! the model's estimate, with the torque-inversion feed-forward, issuing the q-axis current
//! command; its integrator tracks the command actually issued.
//!
//! Owns: the torque loop's nodes and the inversion table (computed from the model at
//! compile time). Must not: limit the current command's rate (the current controller does).

use super::builder::Builder;
use super::lookup::Point;
use super::states::State;
use super::Ctx;
use crate::compress;
use crate::ir::*;
use crate::model::BehaviorModel;

/// `T(x, theta_est)`: the torque of the behavior model at its current.
pub(super) fn estimate(cx: &mut Ctx, at: &Point) -> V {
    let t_tab = cx.table(
        "torque",
        &cx.env.model.torque,
        1.0,
        "Nm",
        "FEA torque (its series in theta fitted to the samples)",
    );
    cx.look(t_tab, at, "torque_est")
}

/// What the torque loop leaves for the integrator's next value, once the current command
/// has been rate-limited.
pub(super) struct TorquePi {
    state: State,
    kp_e: V,
    ff: Option<V>,
}

/// The torque PI: `iq_cmd = clamp(iq_ff(T*, theta_cmd) + Kp e + integ + Ki Ts e)`, `id_cmd =
/// id*`. With the `"mtpa"` reference (`traj`), `T*` is first limited to the envelope at the
/// speed `omega`, and `id*` and the feed-forward come from [`super::mtpa`]. Returns `(id_cmd,
/// iq_cmd)`, what the integrator's update needs and the torque-saturation clamp (the status
/// flag), if any.
pub(super) fn pi(
    cx: &mut Ctx,
    torque_cmd: V,
    t_est: V,
    integ: State,
    theta_cmd: Option<V>,
    (omega, traj): (V, Option<&super::mtpa::Trajectory>),
) -> ((V, V), TorquePi, Option<V>) {
    let (spec, model) = (cx.env.spec, cx.env.model);
    let tc = spec
        .torque_controller
        .expect("spec: the torque-ripple controller has its section");
    let r = &spec.ranges;
    let reference = traj.map(|tr| super::mtpa::stage(cx, tr, torque_cmd, omega, theta_cmd));
    let torque_cmd = reference.as_ref().map_or(torque_cmd, |x| x.torque);
    let b = &mut cx.b;
    let e = b.sub(torque_cmd, t_est);
    b.name(e, "torque_err");
    let ki = b.c(
        tc.ki * spec.ts,
        "A/Nm",
        "Ki_T * Ts = torque_controller.ki_a_per_nm_s * sampling.period_s",
    );
    let kp = b.c(tc.kp, "A/Nm", "Kp_T = torque_controller.kp_a_per_nm");
    let di = b.mul(ki, e, "A");
    let p = b.mul(kp, e, "A");
    let s = b.add(p, di);
    let mut u = b.add(s, integ.1);
    let mut ff = reference.as_ref().and_then(|x| x.iq_ff);
    if let Some(v) = ff {
        u = cx.b.add(u, v);
    } else if tc.inversion {
        let f = inverse(
            model,
            tc.id_ref.clamp(model.id.start, model.id.end()),
            r.torque.lo,
            r.torque.hi,
        );
        let k = cx.lk.table_field(
            f,
            &format!(
                "the q-axis current for which the model's torque T(id* = {} A, iq, theta) equals the torque axis' value (bisection on the torque table's model at compile time)",
                tc.id_ref
            ),
        );
        let v = cx
            .lk
            .look_at(&mut cx.b, k, None, &[torque_cmd], theta_cmd, "iq_ff");
        u = cx.b.add(u, v);
        ff = Some(v);
    }
    let b = &mut cx.b;
    let iq = b.clamp(u, r.iq.lo, r.iq.hi);
    b.name(iq, "iq_cmd");
    let id = match &reference {
        Some(x) => x.id,
        None => b.c_signal(
            tc.id_ref,
            "A",
            "id* = torque_controller.id_ref_a",
            r.id.lo,
            r.id.hi,
        ),
    };
    (
        (id, iq),
        TorquePi {
            state: integ,
            kp_e: p,
            ff,
        },
        reference.and_then(|x| x.flag),
    )
}

/// Tracking anti-windup: the integrator holds what the command actually issued implies,
/// `clamp(iq* - Kp e - ff)`, so it never winds up behind the clamp or the rate limit. With
/// `hold`, the voltage limit's scale factor (the d-axis-first limit), it also does not grow
/// in magnitude while the voltage is limited (scale < 1): more q-axis current is what the
/// limit cannot give.
pub(super) fn integrator_next(
    cx: &mut Ctx,
    t: TorquePi,
    iq_ref: V,
    range: (f64, f64),
    hold: Option<V>,
) {
    let b = &mut cx.b;
    let mut tr = b.sub(iq_ref, t.kp_e);
    if let Some(f) = t.ff {
        tr = b.sub(tr, f);
    }
    let mut next = b.clamp(tr, range.0, range.1);
    if let Some(scale) = hold {
        let zero = b.c(0.0, "A", "the sign of the torque integrator");
        let abs = |b: &mut Builder, x: V| {
            let n = b.neg(x);
            b.select(x, zero, x, n)
        };
        let a_next = abs(b, next);
        let a_now = abs(b, t.state.1);
        let held = b.select(a_next, a_now, t.state.1, next);
        let one = b.c(1.0, "1", "the scale factor of an unlimited voltage");
        next = b.select(one, scale, held, next);
    }
    b.name(next, "torque_integ_next");
    b.set_next(t.state.0, next);
    b.state_budget(t.state.0, BudgetKind::Current);
}

/// The q-axis current that makes the model's torque `T(id*, iq, theta)` equal `T` at every
/// node of a torque axis over `[t_lo, t_hi]` and every angle sample of the model: the
/// torque-inversion feed-forward of the torque-ripple controller. Solved by bisection on the
/// model's own torque (bilinear in current between its nodes, its series in theta), for
/// `iq` on the model's grid. A torque beyond what the grid reaches continues on the line of
/// the torque's slope over the edge cell (a clamp there would put a kink into the table that
/// its interpolation turns into an error of several amperes next to the edge: at zero torque
/// on a grid that starts at zero current), its slope at least a quarter of the mean slope.
/// Within the torques the grid reaches, where `T` is not monotonic in `iq`, the smallest `iq`
/// that reaches it.
pub fn inverse(model: &BehaviorModel, id_star: f64, t_lo: f64, t_hi: f64) -> compress::Field {
    let n_t = 4 * (model.iq.len - 1) + 1;
    let axis = crate::model::Axis {
        name: "torque".to_string(),
        unit: "Nm",
        start: t_lo,
        step: (t_hi - t_lo) / (n_t - 1) as f64,
        len: n_t,
    };
    // the torque along iq at id* and each angle sample, its series evaluated once per angle
    let along: Vec<_> = (0..model.theta.len)
        .map(|c| model.eval_along_iq(&model.torque, id_star, model.theta.node(c)))
        .collect();
    let coef = (0..n_t)
        .map(|j| {
            let target = axis.node(j);
            let samples: Vec<f64> = along.iter().map(|t| iq_for(model, t, target)).collect();
            crate::model::spectral::dft(&samples)
        })
        .collect();
    compress::Field {
        name: "iq_for_torque".to_string(),
        unit: "A",
        axes: vec![axis],
        theta: model.theta.clone(),
        coef,
        cache: Default::default(),
    }
}

/// The smallest `iq` with `t(iq) = target`, `t` the torque along iq at id* and one angle
/// (see [`inverse`]).
pub(super) fn iq_for(model: &BehaviorModel, t: impl Fn(f64) -> f64, target: f64) -> f64 {
    let (lo, hi) = (model.iq.start, model.iq.end());
    let h = model.iq.step;
    let slope = |x0: f64| (t(x0 + h) - t(x0)) / h;
    // the line beyond the grid, its slope at least a quarter of the mean slope over the grid
    // (a flat edge cell would send the line far out)
    let floor = 0.25 * (t(hi) - t(lo)) / (hi - lo);
    if t(lo) >= target {
        let s = slope(lo).max(floor);
        return if s > 0.0 {
            lo + (target - t(lo)) / s
        } else {
            lo
        };
    }
    if t(hi) < target {
        let s = slope(hi - h).max(floor);
        return if s > 0.0 {
            hi + (target - t(hi)) / s
        } else {
            hi
        };
    }
    // the first bracket of a scan, then bisection inside it
    let n = 64;
    let mut a = lo;
    for k in 1..=n {
        let bq = lo + (hi - lo) * k as f64 / n as f64;
        if t(bq) >= target {
            let (mut x0, mut x1) = (a, bq);
            for _ in 0..60 {
                let m = 0.5 * (x0 + x1);
                if t(m) >= target {
                    x1 = m;
                } else {
                    x0 = m;
                }
            }
            return 0.5 * (x0 + x1);
        }
        a = bq;
    }
    hi
}
