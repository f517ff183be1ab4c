//! The inverse-model current controller (docs/controllers.md, step 3): the rate limit of
//! the commands, the feed-forward from the flux map (or the L/Psi form), the voltage-limit
//! compensation through the model current, the PI feedback on the command due now, the sum
//! with the dead-time compensation, the voltage limit, conditional integration, and the
//! share of the applied voltage that drives the model.
//!
//! Owns: those nodes and the current controller's state updates. Must not: step the model.

use super::lookup::Point;
use super::states::CurrentStates;
use super::{deadtime, limit, Ctx, Measured};
use crate::ir::*;
use crate::spec::{CurrentController, FeedForward, LimitPriority, ModelVoltage};

/// The commands after the rate limit.
pub(super) struct Refs {
    pub id: V,
    pub iq: V,
    /// Their change this sample, with the current controller.
    pub steps: Option<(V, V)>,
    /// The previous d-axis command (`id*` itself when it is a constant).
    pub r_d: Option<V>,
}

/// The rate limit: the command moves at most `current_step` per sample from the previous
/// command (a state of the current controller). A constant command (id* of the torque
/// controller) is its own previous value: no rate limit, no state, and its tables are sliced
/// at it at compile time.
pub(super) fn rate_limit(
    cx: &mut Ctx,
    (id_cmd, iq_cmd): (V, V),
    st: Option<&CurrentStates>,
) -> Refs {
    let Some(st) = st else {
        return Refs {
            id: id_cmd,
            iq: iq_cmd,
            steps: None,
            r_d: None,
        };
    };
    let r = &cx.env.spec.ranges;
    let step = super::current_step(cx.env.spec, cx.env.model);
    let b = &mut cx.b;
    let limit = |b: &mut super::Builder, cmd: V, prev: V, lo: f64, hi: f64, n: &str| -> (V, V) {
        let sd = b.sub(cmd, prev);
        let dd = b.clamp(sd, -step, step);
        b.name(dd, n);
        // r + d lies between r and the (in-range) command: the clamp never acts, it keeps
        // the range of the state exact
        let nd = b.add(prev, dd);
        (b.clamp(nd, lo, hi), dd)
    };
    let (iq, dq) = limit(b, iq_cmd, st.r_q.1, r.iq.lo, r.iq.hi, "diq");
    let (id, dd, r_d) = match st.r_d {
        Some((_, r_d)) => {
            let (id, dd) = limit(b, id_cmd, r_d, r.id.lo, r.id.hi, "did");
            (id, dd, r_d)
        }
        None => {
            let z = b.c(0.0, "A", "a constant d-axis command does not change");
            (id_cmd, z, id_cmd)
        }
    };
    Refs {
        id,
        iq,
        steps: Some((dd, dq)),
        r_d: Some(r_d),
    }
}

/// The feed-forward voltage and, with `compensation`, the compensation voltage.
struct FeedForwardV {
    d: V,
    q: V,
    comp: Option<(V, V)>,
}

/// The whole current controller. Returns the voltage that drives the model, when the model
/// tracks the measurement while the voltage is limited the limit's scale factor and the
/// tracking gain, and the limit's scale factor (1 where the voltage is not limited).
#[allow(clippy::too_many_arguments)] // the stage's inputs, each a different signal group
pub(super) fn controller(
    cx: &mut Ctx,
    cc: CurrentController,
    st: &CurrentStates,
    refs: &Refs,
    m: &Measured,
    x: (V, V),
    angles: &super::inputs::Angles,
    rc: V,
) -> ((V, V), Option<(V, f64)>, V) {
    let spec = cx.env.spec;
    let r_d = refs
        .r_d
        .expect("the command due now exists with the current controller");
    let c = Point {
        id: refs.id,
        iq: refs.iq,
        theta: angles.v,
    };
    let ff = feedforward(cx, cc, refs, &c, (r_d, st.r_q.1), x, m.omega, rc);
    let b = &mut cx.b;
    b.name(ff.d, "v_ff_d");
    b.name(ff.q, "v_ff_q");
    let due = due_commands(b, st, r_d);
    let e_d = b.sub(due.0, m.id);
    let e_q = b.sub(due.1, m.iq);
    let kp_d = b.c(cc.kp_d, "V/A", "Kp_d = current_controller.kp_d_v_per_a");
    let kp_q = b.c(cc.kp_q, "V/A", "Kp_q = current_controller.kp_q_v_per_a");
    let pd = b.mul(kp_d, e_d, "V");
    let pq = b.mul(kp_q, e_q, "V");
    let fb_d = b.add(pd, st.vi_d.1);
    let fb_q = b.add(pq, st.vi_q.1);
    b.name(fb_d, "v_fb_d");
    b.name(fb_q, "v_fb_q");
    let mut u_d = b.add(ff.d, fb_d);
    let mut u_q = b.add(ff.q, fb_q);
    if let Some((c_d, c_q)) = ff.comp {
        b.name(c_d, "v_comp_d");
        b.name(c_q, "v_comp_q");
        u_d = b.add(u_d, c_d);
        u_q = b.add(u_q, c_q);
    }
    // the cosine and sine of the voltage's angle (dead time, modulator)
    let v_trig = angles
        .v_any
        .filter(|_| spec.dead_time > 0.0 || spec.pwm.is_some())
        .map(|th| {
            let ph = b.phase(th, 1, 0, 0.0);
            b.trig(ph)
        });
    let v_dt = match (spec.dead_time > 0.0, v_trig) {
        (true, Some(cs)) => {
            let dt = deadtime::compensation(b, spec, (refs.id, refs.iq), cs, cx.bus.vdc);
            u_d = b.add(u_d, dt.0);
            u_q = b.add(u_q, dt.1);
            Some(dt)
        }
        _ => None,
    };
    b.name(u_d, "v_sum_d");
    b.name(u_q, "v_sum_q");
    let d_first = cc.voltage_limit == LimitPriority::DAxisFirst;
    let (vd, vq, scale, cmp) = limit::stage(cx, spec.pwm.as_ref(), (u_d, u_q), v_trig, d_first);
    let b = &mut cx.b;
    b.name(scale, "v_scale");
    b.name(vd, "vd");
    b.name(vq, "vq");
    integrators(cx, cc, st, (e_d, e_q), scale);
    state_updates(cx, st, refs);
    outputs(cx, (vd, vq), cmp);
    let v_model = model_voltage(cx, cc.model_voltage, (vd, vq), scale, (fb_d, fb_q), v_dt);
    let track = (cc.model_tracking > 0.0).then_some((scale, cc.model_tracking));
    (v_model, track, scale)
}

/// `v_ff = R i* + (Linc/Ts) di + omega ke` (flux-map) or the L/Psi form, at the command
/// `c`, and the compensation `(L/Ts) clamp(r - x, -2s, 2s)`.
#[allow(clippy::too_many_arguments)]
fn feedforward(
    cx: &mut Ctx,
    cc: CurrentController,
    refs: &Refs,
    c: &Point,
    (r_d, r_q): (V, V),
    (x_d, x_q): (V, V),
    omega: V,
    rc: V,
) -> FeedForwardV {
    let (ke_d, ke_q) = cx.ke_tables();
    let b = &mut cx.b;
    let (did, diq) = refs
        .steps
        .expect("the rate limit exists with the current controller");
    // The compensation's current error, limited to twice the largest change the inverter
    // makes in one sample: more asks for more voltage than the limit lets through.
    let e_max = 2.0 * super::current_step(cx.env.spec, cx.env.model);
    let cd = b.sub(r_d, x_d);
    let cq = b.sub(r_q, x_q);
    let cd = b.clamp(cd, -e_max, e_max);
    let cq = b.clamp(cq, -e_max, e_max);
    b.name(cd, "comp_err_d");
    b.name(cq, "comp_err_q");
    let rid = b.mul(rc, refs.id, "V");
    let riq = b.mul(rc, refs.iq, "V");
    let ts = cx.env.spec.ts;
    let model = cx.env.model;
    match cc.feedforward {
        FeedForward::FluxMap => {
            let k = 1.0 / ts;
            let how = |n: &str| {
                format!("{n} / Ts: incremental inductance (cubic-spline derivative in current of the flux series) divided by sampling.period_s")
            };
            let g_dd = cx.table("linc_dd_per_ts", &model.l_dd, k, "V/A", &how("L_dd"));
            let g_dq = cx.table("linc_dq_per_ts", &model.l_dq, k, "V/A", &how("L_dq"));
            let g_qd = cx.table("linc_qd_per_ts", &model.l_qd, k, "V/A", &how("L_qd"));
            let g_qq = cx.table("linc_qq_per_ts", &model.l_qq, k, "V/A", &how("L_qq"));
            let l_dd = cx.look(g_dd, c, "g_dd");
            let l_dq = cx.look(g_dq, c, "g_dq");
            let l_qd = cx.look(g_qd, c, "g_qd");
            let l_qq = cx.look(g_qq, c, "g_qq");
            let e_d = cx.look(ke_d, c, "ke_d_ref");
            let e_q = cx.look(ke_q, c, "ke_q_ref");
            let b = &mut cx.b;
            let ld = b.dot2(l_dd, did, l_dq, diq, "V");
            let lq = b.dot2(l_qd, did, l_qq, diq, "V");
            let wd = b.mul(omega, e_d, "V");
            let wq = b.mul(omega, e_q, "V");
            let s_d = b.add(rid, ld);
            let s_q = b.add(riq, lq);
            let d = b.add(s_d, wd);
            let q = b.add(s_q, wq);
            let comp = cc.compensation.then(|| {
                (
                    b.dot2(l_dd, cd, l_dq, cq, "V"),
                    b.dot2(l_qd, cd, l_qq, cq, "V"),
                )
            });
            FeedForwardV { d, q, comp }
        }
        FeedForward::Inductance => {
            let ld_t = cx.table(
                "ld",
                &model.ld_app,
                1.0,
                "H",
                "apparent Ld = (psi_d - Psi) / id",
            );
            let lq_t = cx.table("lq", &model.lq_app, 1.0, "H", "apparent Lq = psi_q / iq");
            let psi_t = cx.table(
                "psi_m",
                &model.psi_m,
                1.0,
                "Vs",
                "Psi = psi_d at id = 0 (interpolated along id)",
            );
            let ld = cx.look(ld_t, c, "ld");
            let lq = cx.look(lq_t, c, "lq");
            let psi = cx.look(psi_t, c, "psi_m");
            let b = &mut cx.b;
            let inv_ts = b.c(1.0 / ts, "1/s", "1/Ts = 1 / sampling.period_s");
            let did_dt = b.mul(did, inv_ts, "A/s");
            let diq_dt = b.mul(diq, inv_ts, "A/s");
            let ld_di = b.mul(ld, did_dt, "V");
            let lq_di = b.mul(lq, diq_dt, "V");
            let lq_iq = b.mul(lq, refs.iq, "Vs");
            let w_lq_iq = b.mul(omega, lq_iq, "V");
            let ld_id = b.mul(ld, refs.id, "Vs");
            let psi_d = b.add(ld_id, psi);
            let w_psi_d = b.mul(omega, psi_d, "V");
            let s_d = b.add(rid, ld_di);
            let d = b.sub(s_d, w_lq_iq);
            let s_q = b.add(riq, lq_di);
            let q = b.add(s_q, w_psi_d);
            let comp = cc.compensation.then(|| {
                let cdt = b.mul(cd, inv_ts, "A/s");
                let cqt = b.mul(cq, inv_ts, "A/s");
                (b.mul(ld, cdt, "V"), b.mul(lq, cqt, "V"))
            });
            FeedForwardV { d, q, comp }
        }
    }
}

/// The command the PI compares the measurement with: `r` (no delay) or `i*[k-2]` (a delay of
/// one sample, whose states take `r` next).
fn due_commands(b: &mut super::Builder, st: &CurrentStates, r_d: V) -> (V, V) {
    let r_q = st.r_q.1;
    let Some((dd, (k_dq, dq))) = st.due else {
        return (r_d, r_q);
    };
    let d = match dd {
        Some((k_dd, v)) => {
            b.set_next(k_dd, r_d);
            b.state_budget(k_dd, BudgetKind::Current);
            v
        }
        None => r_d,
    };
    b.set_next(k_dq, r_q);
    b.state_budget(k_dq, BudgetKind::Current);
    (d, dq)
}

/// Anti-windup by conditional integration: integrate only while the voltage is not limited
/// (scale = 1).
fn integrators(
    cx: &mut Ctx,
    cc: CurrentController,
    st: &CurrentStates,
    (e_d, e_q): (V, V),
    scale: V,
) {
    let (ts, vmax) = (cx.env.spec.ts, cx.env.spec.vmax());
    let b = &mut cx.b;
    let one = b.c(1.0, "1", "the scale factor of an unlimited voltage");
    let ki_d = b.c(
        cc.ki_d * ts,
        "V/A",
        "Ki_d * Ts = current_controller.ki_d_v_per_a_s * sampling.period_s",
    );
    let ki_q = b.c(
        cc.ki_q * ts,
        "V/A",
        "Ki_q * Ts = current_controller.ki_q_v_per_a_s * sampling.period_s",
    );
    let inc_d = b.mul(ki_d, e_d, "V");
    let inc_q = b.mul(ki_q, e_q, "V");
    let zero = b.c(0.0, "V", "no integration while the voltage is limited");
    let gd = b.select(one, scale, zero, inc_d);
    let gq = b.select(one, scale, zero, inc_q);
    let sd = b.add(st.vi_d.1, gd);
    let sq = b.add(st.vi_q.1, gq);
    let nd = b.clamp(sd, -vmax, vmax);
    let nq = b.clamp(sq, -vmax, vmax);
    b.name(nd, "vd_integ_next");
    b.name(nq, "vq_integ_next");
    b.set_next(st.vi_d.0, nd);
    b.set_next(st.vi_q.0, nq);
}

/// The previous commands take this sample's; the budgets of the current controller's
/// states.
fn state_updates(cx: &mut Ctx, st: &CurrentStates, refs: &Refs) {
    let b = &mut cx.b;
    if let Some((k_rd, _)) = st.r_d {
        b.set_next(k_rd, refs.id);
        b.state_budget(k_rd, BudgetKind::Current);
    }
    b.set_next(st.r_q.0, refs.iq);
    b.state_budget(st.vi_d.0, BudgetKind::Voltage);
    b.state_budget(st.vi_q.0, BudgetKind::Voltage);
    b.state_budget(st.r_q.0, BudgetKind::Current);
}

fn outputs(cx: &mut Ctx, (vd, vq): (V, V), cmp: Option<[V; 3]>) {
    let pwm = cx.env.spec.pwm.is_some();
    let b = &mut cx.b;
    let by = if pwm {
        "limited by the modulator ([pwm])"
    } else {
        "limited to the inverter's circle"
    };
    b.output(
        "vd",
        &format!("d-axis voltage command, {by}"),
        vd,
        BudgetKind::Voltage,
    );
    b.output(
        "vq",
        &format!("q-axis voltage command, {by}"),
        vq,
        BudgetKind::Voltage,
    );
    for (k, c) in cmp.into_iter().flatten().enumerate() {
        let ph = ["a", "b", "c"][k];
        b.output(
            &format!("cmp_{ph}"),
            &format!("PWM compare value of phase {ph}, timer counts (0 ..= the compare value of 100 % duty; see [pwm])"),
            c,
            BudgetKind::None,
        );
    }
}

/// The model is driven by the model-based share of the applied voltage: the applied voltage
/// less the PI's (limited) share. Driving it with the PI's share as well would move i_MB by
/// Ts Gamma v_fb, and the compensation would take that voltage back one sample later: the PI
/// would degenerate into a derivative action (docs/controllers.md). The dead time takes its
/// share back before the voltage reaches the machine.
fn model_voltage(
    cx: &mut Ctx,
    mv: ModelVoltage,
    (vd, vq): (V, V),
    scale: V,
    (fb_d, fb_q): (V, V),
    v_dt: Option<(V, V)>,
) -> (V, V) {
    let b = &mut cx.b;
    match mv {
        ModelVoltage::ModelBased => {
            let sfd = b.mul(scale, fb_d, "V");
            let sfq = b.mul(scale, fb_q, "V");
            let mut md = b.sub(vd, sfd);
            let mut mq = b.sub(vq, sfq);
            if let Some((dt_d, dt_q)) = v_dt {
                md = b.sub(md, dt_d);
                mq = b.sub(mq, dt_q);
            }
            b.name(md, "v_model_d");
            b.name(mq, "v_model_q");
            (md, mq)
        }
        ModelVoltage::Applied => match v_dt {
            Some((dt_d, dt_q)) => (b.sub(vd, dt_d), b.sub(vq, dt_q)),
            None => (vd, vq),
        },
    }
}
