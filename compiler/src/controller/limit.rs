//! The voltage limit: the inverter's circle, or with `[pwm]` the modulator's limit (sine:
//! the circle Vdc/2; space vector: the hexagon) and the three compare values; the DC link
//! the limit works with (the constant one, or a measured one).
//!
//! Owns: the limit's arithmetic (division-free: disk limits) and the scale factor the
//! anti-windup and the model tracking read. Must not: know what produced the command.

use super::builder::Builder;
use super::Ctx;
use crate::ir::*;
use crate::model::Axis;
use crate::spec::{Spec, D_FIRST_SHARE};

/// Nodes of the d-axis-first limit's table over `vd`.
const D_FIRST_NODES: usize = 129;
/// The d-axis-first limit's table budget, a fraction of the limit; its values lie twice that
/// below the circle, so that the limited vector stays inside it.
const D_FIRST_TOLERANCE: f64 = 2e-4;

/// The DC link the voltage limit and the modulator work with: the constant
/// `inverter.dc_link_v`, or a measured one. A measured bus `vdc` enters as the pair
/// `r = vmin / vdc` (the disk limit of `(vdc, 0)` to `vmin`: a reciprocal without division)
/// and `k = vdc / vmin`; the limit then acts on the command scaled to a bus of `vmin`,
/// `r u`, with the constant radii of that bus, and scales back by `k`.
pub(super) struct Bus {
    /// `(r, k)` of a measured bus.
    pub norm: Option<(V, V)>,
    /// The bus the radii and the modulator's gain are computed for, V.
    pub vref: f64,
    /// The measured bus, V (for the dead-time compensation).
    pub vdc: Option<V>,
}

impl Bus {
    pub fn new(b: &mut Builder, spec: &Spec, vdc: Option<V>) -> Bus {
        match (vdc, spec.sensors.and_then(|s| s.dc_link)) {
            (Some(v), Some(d)) => {
                let zero = b.c(0.0, "V", "the bus is one-dimensional");
                let (_, _, r) = b.disk_limit(v, zero, d.min_v);
                b.name(r, "vdc_recip");
                let inv = b.c(1.0 / d.min_v, "1/V", "1 / sensors.dc_link_min_v");
                let k = b.mul(v, inv, "1");
                b.name(k, "vdc_ratio");
                Bus {
                    norm: Some((r, k)),
                    vref: d.min_v,
                    vdc: Some(v),
                }
            }
            _ => Bus {
                norm: None,
                vref: spec.vdc,
                vdc: None,
            },
        }
    }
}

/// The voltage limit and, with `[pwm]`, the three compare values. Without `[pwm]` and
/// with sine PWM the circle (Vdc/sqrt(3), Vdc/2); with space-vector PWM the hexagon: first
/// the circle 2/3 Vdc around it (it bounds the phase voltages), then the span of the phase
/// voltages limited to Vdc by the division-free disk limit of the span, and the min-max
/// zero sequence. Compare value = full (1/2 + v_x / Vdc), rounded to the nearest count,
/// clamped to 0 ..= full. Returns (vd, vq, the limit's scale factor, the compare values).
pub(super) fn stage(
    cx: &mut Ctx,
    pwm: Option<&crate::spec::Pwm>,
    (u_d, u_q): (V, V),
    trig: Option<(V, V)>,
    d_first: bool,
) -> (V, V, V, Option<[V; 3]>) {
    use crate::spec::Modulation;
    let (vref, norm) = (cx.bus.vref, cx.bus.norm);
    let int = Format::new(32, 0);
    // the command on the bus of vref, and back
    let (u_d, u_q) = match norm {
        Some((r, _)) => (cx.b.mul(r, u_d, "V"), cx.b.mul(r, u_q, "V")),
        None => (u_d, u_q),
    };
    // (|k w| <= vmax by the ranges of k and w: no clamp needed)
    let back = |b: &mut Builder, w: V| -> V {
        match norm {
            Some((_, k)) => b.mul(k, w, "V"),
            None => w,
        }
    };
    let circle = |cx: &mut Ctx, u: (V, V), r: f64| -> (V, V, V) {
        let w = cx.b.disk_limit(u.0, u.1, r);
        if d_first {
            let (vd, vq) = d_axis_first(cx, u, w, r);
            (vd, vq, w.2)
        } else {
            w
        }
    };
    let (pw, (c, s)) = match (pwm, trig) {
        (Some(pw), Some(cs)) => (pw, cs),
        _ => {
            let (w_d, w_q, scale) = circle(cx, (u_d, u_q), vref / 3f64.sqrt());
            let vd = back(&mut cx.b, w_d);
            let vq = back(&mut cx.b, w_q);
            return (vd, vq, scale, None);
        }
    };
    // the d-axis-first limit acts on the circle inscribed in the hexagon: the hexagon's
    // limits below then do not act
    let (u_d, u_q, s_first) = match (d_first, pw.modulation) {
        (true, Modulation::Svm) => {
            let (x, y, s) = circle(cx, (u_d, u_q), vref / 3f64.sqrt());
            (x, y, Some(s))
        }
        _ => (u_d, u_q, None),
    };
    let b = &mut cx.b;
    let full = pw.full();
    // inverse Park and Clarke of a dq voltage: the three phase voltages
    let phases = |b: &mut Builder, x: V, y: V| -> [V; 3] {
        let a1 = b.mul(x, c, "V");
        let a2 = b.mul(y, s, "V");
        let al = b.sub(a1, a2);
        let b1 = b.mul(x, s, "V");
        let b2 = b.mul(y, c, "V");
        let be = b.add(b1, b2);
        let half = b.c(0.5, "1", "1/2 (inverse Clarke)");
        let r32 = b.c(0.75f64.sqrt(), "1", "sqrt(3)/2 (inverse Clarke)");
        let h = b.mul(half, al, "V");
        let r = b.mul(r32, be, "V");
        let vb0 = b.neg(h);
        let vb = b.add(vb0, r);
        let vc = b.sub(vb0, r);
        [al, vb, vc]
    };
    let (vd, vq, scale, v_abc) = match pw.modulation {
        Modulation::Svm => {
            // first the circle around the hexagon (2/3 Vdc): it bounds the phase voltages,
            // so the span limit's scale multiplies bounded values
            let (w_d, w_q, s1) = b.disk_limit(u_d, u_q, 2.0 * vref / 3.0);
            let v = phases(b, w_d, w_q);
            let max_ab = b.select(v[0], v[1], v[0], v[1]);
            let mx = b.select(max_ab, v[2], max_ab, v[2]);
            let min_ab = b.select(v[0], v[1], v[1], v[0]);
            let mn = b.select(min_ab, v[2], v[2], min_ab);
            let span = b.sub(mx, mn);
            b.name(span, "v_span");
            let zero = b.c(0.0, "V", "the span limit is one-dimensional");
            let (_, _, s2) = b.disk_limit(span, zero, vref);
            // the zero sequence -(max + min)/2 takes every phase into the middle of the link
            let mid = b.add(mx, mn);
            let m_half = b.c(-0.5, "1", "-1/2 (min-max zero sequence)");
            let v0 = b.mul(m_half, mid, "V");
            b.name(v0, "v_zero_seq");
            let v_abc = v.map(|x| {
                let y = b.add(x, v0);
                b.mul(s2, y, "V")
            });
            // s2 <= 1 and |w| <= 2/3 vref: within the hexagon's corner by the ranges
            let vd = b.mul(s2, w_d, "V");
            let vq = b.mul(s2, w_q, "V");
            // the whole limit's scale: 1 exactly when neither limit acted
            let scale = s_first.unwrap_or_else(|| b.mul(s1, s2, "1"));
            (back(b, vd), back(b, vq), scale, v_abc)
        }
        Modulation::Sine => {
            let (w_d, w_q, scale) = circle(cx, (u_d, u_q), vref / 2.0);
            let b = &mut cx.b;
            let v_abc = phases(b, w_d, w_q);
            (back(b, w_d), back(b, w_q), scale, v_abc)
        }
    };
    let b = &mut cx.b;
    let k = b.c(
        full / vref,
        "count/V",
        if norm.is_some() {
            "the compare value of 100 % duty (pwm.timer_top, + 1 edge-aligned) / sensors.dc_link_min_v (the voltages are scaled to that bus)"
        } else {
            "the compare value of 100 % duty (pwm.timer_top, + 1 edge-aligned) / inverter.dc_link_v"
        },
    );
    let c0 = b.c(
        full / 2.0 + 0.5,
        "count",
        "half the compare value of 100 % duty, plus 1/2 to round to the nearest count",
    );
    let cmp = v_abc.map(|v| {
        let x = b.mul(k, v, "count");
        let y = b.add(c0, x);
        let r = b.rescale(y);
        b.pin(r, int);
        let cl = b.clamp(r, 0.0, full);
        b.pin(cl, int);
        cl
    });
    for (k, v) in cmp.iter().enumerate() {
        b.name(*v, &format!("cmp_{}", ["a", "b", "c"][k]));
    }
    (vd, vq, scale, Some(cmp))
}

/// The d-axis-first limit of the command `u` to the circle of radius `r`, where the radial
/// limit `w = (w_d, w_q, scale)` acts (`scale < 1`): `vd = clamp(u_d, -a r, a r)` with `a` =
/// [`D_FIRST_SHARE`], and `vq = clamp(u_q, -q, q)` with `q` from a table of `sqrt(r^2 -
/// vd^2)` over `vd`, its values lowered by twice the table's budget so that `|v| <= r` holds
/// with the table's error (a chord of the concave root lies below it). Elsewhere the command
/// is within the circle and passes unchanged (`w` is then `u`).
fn d_axis_first(cx: &mut Ctx, (u_d, u_q): (V, V), (w_d, w_q, scale): (V, V, V), r: f64) -> (V, V) {
    let span = D_FIRST_SHARE * r;
    let axis = Axis {
        name: "vd".to_string(),
        unit: "V",
        start: -span,
        step: 2.0 * span / (D_FIRST_NODES - 1) as f64,
        len: D_FIRST_NODES,
    };
    let lower = 2.0 * D_FIRST_TOLERANCE * r;
    let q: Vec<f64> = (0..D_FIRST_NODES)
        .map(|k| {
            let x = axis.node(k);
            (r * r - x * x).sqrt() - lower
        })
        .collect();
    let field = super::mtpa::plain_field("vq_room", "V", vec![axis], &q);
    let key = cx.lk.table_field_within(
        field,
        &format!(
            "the q-axis voltage the d-axis-first limit leaves: sqrt(r^2 - vd^2) - {lower:.3} V over |vd| <= {span:.2} V, r = {r:.2} V the modulator's circle ({} of it for vd: current_controller.voltage_limit = \"d-axis-first\"), lowered by twice the table's budget so that the limited voltage stays inside the circle",
            D_FIRST_SHARE
        ),
        D_FIRST_TOLERANCE,
    );
    let vd_c = cx.b.clamp(u_d, -span, span);
    cx.b.name(vd_c, "vd_first");
    let room = cx
        .lk
        .look_at(&mut cx.b, key, None, &[vd_c], None, "vq_room");
    let b = &mut cx.b;
    let hi = b.select(u_q, room, room, u_q);
    let lo = b.neg(room);
    let vq_c = b.select(lo, hi, lo, hi);
    let one = b.c(1.0, "1", "the scale factor of an unlimited voltage");
    let vd = b.select(one, scale, vd_c, w_d);
    let vq = b.select(one, scale, vq_c, w_q);
    (vd, vq)
}
