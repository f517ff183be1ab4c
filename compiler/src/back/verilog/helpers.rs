//! The contract's helpers as dataflow nodes: the same algorithms, operation for operation
//! and width for width, as the hand-written HLS C++ of `templates/hls/source.cpp` (contract,
//! "trig" and "disklimit"), with their branches as selects (both sides computed, one kept),
//! `log2` as a priority encoder and data-dependent shifts as barrel shifters.
//!
//! Owns: the four helpers' node graphs. Must not: compute anything the lowering passes as
//! a constant argument (shifts, radii) itself.

use super::graph::{Cmp, Emit, Op, N};
use crate::back::lir::{Helper, RSQRT64_ARRAY, RSQRT_ARRAY, TRIG16_ARRAY, TRIG32_ARRAY};
use crate::error::{Diagnostic, Result};

/// Shorthands over an [`Emit`].
struct H<'e, X: Emit + ?Sized> {
    e: &'e mut X,
}

const S: bool = true;
const U: bool = false;

impl<X: Emit + ?Sized> H<'_, X> {
    fn k(&mut self, v: i128, w: u32, s: bool) -> N {
        self.e.lit(v, w, s)
    }
    fn rz(&mut self, a: N, w: u32, s: bool) -> N {
        if self.e.width(a) == (w, s) {
            a
        } else {
            self.e.op(Op::Resize(a), w, s)
        }
    }
    fn add(&mut self, a: N, b: N, w: u32, s: bool) -> N {
        self.e.op(Op::Add(a, b), w, s)
    }
    fn sub(&mut self, a: N, b: N, w: u32, s: bool) -> N {
        self.e.op(Op::Sub(a, b), w, s)
    }
    /// `a * b` with operands of `wa`, `wb` signed bits: the full product.
    fn mul(&mut self, a: N, b: N, wa: u32, wb: u32) -> N {
        self.e.op(Op::Mul { a, b, wa, wb }, wa + wb, S)
    }
    /// `a >> s` in `a`'s width and signedness.
    fn shr(&mut self, a: N, s: u32) -> N {
        let (w, sg) = self.e.width(a);
        if s == 0 {
            a
        } else {
            self.e.op(Op::Shr(a, s), w, sg)
        }
    }
    /// `a cmp b ? t : o` of width and signedness `ws`.
    fn sel(&mut self, cmp: Cmp, a: N, b: N, t: N, o: N, ws: (u32, bool)) -> N {
        self.e.op(Op::Select { cmp, a, b, t, o }, ws.0, ws.1)
    }
    fn rom(&mut self, arr: usize, idx: N) -> N {
        let (w, s) = self.e.elem(arr);
        self.e.op(Op::Rom { arr, idx }, w, s)
    }
    /// `x * 2^k` (k >= 0) or `floor(x / 2^-k)` of a 32-bit `x`, `k` a constant.
    fn scale_const(&mut self, x: N, k: i128) -> N {
        if k >= 0 {
            self.e.op(Op::Shl(x, k as u32), 32, S)
        } else {
            self.e.op(Op::Shr(x, (-k) as u32), 32, S)
        }
    }
    /// The same, `k` a node.
    fn scale_var(&mut self, x: N, k: N) -> N {
        let (kw, _) = self.e.width(k);
        let zero = self.k(0, kw, S);
        let left = self.e.op(Op::ShlV(x, k), 32, S);
        let nk = self.e.op(Op::Neg(k), kw, S);
        let right = self.e.op(Op::ShrV(x, nk), 32, S);
        self.sel(Cmp::Ge, k, zero, left, right, (32, S))
    }
}

/// The nodes of `helper` on argument nodes `a` (their constants in `lits`): its results
/// in the lowering's order (`cos, sin` or `x, y, s`).
pub(super) fn expand<X: Emit + ?Sized>(
    e: &mut X,
    helper: Helper,
    a: &[N],
    lits: &[i128],
) -> Result<Vec<N>> {
    let mut h = H { e };
    match helper {
        Helper::Trig32 => trig32(&mut h, a[0]),
        Helper::Trig16 => trig16(&mut h, a[0]),
        Helper::Disk64 => disk64(&mut h, a, lits),
        Helper::Disk => disk(&mut h, a, lits),
        Helper::SinCos => Err(Diagnostic::internal(
            "Verilog back end: the float lowering has no Verilog form",
        )),
    }
}

fn trig32<X: Emit + ?Sized>(h: &mut H<X>, ph: N) -> Result<Vec<N>> {
    let tab = h.e.array(TRIG32_ARRAY)?;
    // the nearest sector k in 0..64 and the angle left, l
    let ph34 = h.rz(ph, 34, U);
    let half = h.k(0x200_0000, 34, U);
    let kk = h.add(ph34, half, 34, U);
    let kk = h.shr(kk, 26);
    let k = h.rz(kk, 7, U);
    let phs = h.rz(ph, 35, S);
    let ks = h.rz(k, 35, S);
    let ks = h.e.op(Op::Shl(ks, 26), 35, S);
    let l = h.sub(phs, ks, 35, S);
    let l = h.rz(l, 27, S);
    let i = h.e.op(Op::And(k, 63), 7, U);
    let i8 = h.rz(i, 8, U);
    let i2 = h.e.op(Op::Shl(i8, 1), 8, U);
    let one = h.k(1, 8, U);
    let i2p = h.e.op(Op::Or(i2, one), 8, U);
    // x = l pi in Q31 and its powers
    let kpi = h.k(1_686_629_713, 32, S);
    let x = h.mul(l, kpi, 27, 32);
    let x = h.shr(x, 29);
    let x = h.rz(x, 28, S);
    let x2 = h.mul(x, x, 28, 28);
    let x2 = h.shr(x2, 31);
    let x2 = h.rz(x2, 25, S);
    let x4 = h.mul(x2, x2, 25, 25);
    let x4 = h.shr(x4, 31);
    let x4 = h.rz(x4, 16, S);
    let c24 = h.k(178_956_971, 29, S);
    let a4 = h.mul(x4, c24, 16, 29);
    let a4 = h.shr(a4, 32);
    let x2h = h.shr(x2, 1);
    let a = h.sub(x2h, a4, 48, S);
    let a = h.rz(a, 25, S);
    let x3 = h.mul(x, x2, 28, 25);
    let x3 = h.shr(x3, 31);
    let x3 = h.rz(x3, 20, S);
    let c6 = h.k(715_827_883, 31, S);
    let b3 = h.mul(x3, c6, 20, 31);
    let b3 = h.shr(b3, 32);
    let b = h.sub(x, b3, 48, S);
    let b = h.rz(b, 29, S);
    let c0 = h.rom(tab, i2);
    let s0 = h.rom(tab, i2p);
    let ca = h.mul(c0, a, 32, 25);
    let ca = h.shr(ca, 31);
    let sb = h.mul(s0, b, 32, 29);
    let sb = h.shr(sb, 31);
    let sa = h.mul(s0, a, 32, 25);
    let sa = h.shr(sa, 31);
    let cb = h.mul(c0, b, 32, 29);
    let cb = h.shr(cb, 31);
    let c = h.sub(c0, ca, 64, S);
    let c = h.sub(c, sb, 64, S);
    let c = h.rz(c, 32, S);
    let s = h.sub(s0, sa, 64, S);
    let s = h.add(s, cb, 64, S);
    let s = h.rz(s, 32, S);
    Ok(vec![c, s])
}

/// One of the Lerp16 pair: `C16[i] + floor((C16[i+1] - C16[i]) w / 2^15)`.
fn cos16<X: Emit + ?Sized>(h: &mut H<X>, tab: usize, ph: N) -> N {
    let i = h.shr(ph, 24);
    let i = h.rz(i, 9, U);
    let one = h.k(1, 9, U);
    let i1 = h.add(i, one, 9, U);
    let w = h.shr(ph, 9);
    let w = h.rz(w, 15, U);
    let w = h.rz(w, 16, S);
    let a = h.rom(tab, i);
    let b = h.rom(tab, i1);
    let d = h.sub(b, a, 32, S);
    let d = h.rz(d, 11, S);
    let m = h.mul(d, w, 11, 16);
    let m = h.shr(m, 15);
    h.add(a, m, 32, S)
}

fn trig16<X: Emit + ?Sized>(h: &mut H<X>, ph: N) -> Result<Vec<N>> {
    let tab = h.e.array(TRIG16_ARRAY)?;
    let c = cos16(h, tab, ph);
    let q = h.k(0xC000_0000, 32, U);
    let ph2 = h.add(ph, q, 32, U);
    let s = cos16(h, tab, ph2);
    Ok(vec![c, s])
}

/// `floor(2^fo / sqrt(x 2^-fx))`, the contract's wide reciprocal square root of `x` (u64,
/// positive where it is used).
fn rsqrt64<X: Emit + ?Sized>(h: &mut H<X>, x: N, fx: i128, fo: i128) -> Result<N> {
    let seed = h.e.array(RSQRT64_ARRAY)?;
    let e = h.e.op(Op::Log2(x), 8, S);
    let e16 = h.rz(e, 16, S);
    let c = h.k(30 + fx, 16, S);
    let par = h.sub(e16, c, 16, S);
    let par = h.e.op(Op::And(par, 1), 16, S);
    let zero = h.k(0, 16, S);
    let c30 = h.k(30, 16, S);
    let c31 = h.k(31, 16, S);
    let s30 = h.sub(e16, c30, 16, S);
    let s31 = h.sub(e16, c31, 16, S);
    let s = h.sel(Cmp::Eq, par, zero, s30, s31, (16, S));
    let right = h.e.op(Op::ShrV(x, s), 64, U);
    let ns = h.e.op(Op::Neg(s), 16, S);
    let left = h.e.op(Op::ShlV(x, ns), 64, U);
    let m = h.sel(Cmp::Ge, s, zero, right, left, (64, U));
    let m = h.rz(m, 34, S);
    let cq = h.k(30 - fx, 16, S);
    let q = h.add(s, cq, 16, S);
    let one30 = h.k(1 << 30, 34, S);
    let d = h.sub(m, one30, 34, S);
    let k = h.shr(d, 27);
    let k = h.rz(k, 6, U);
    let one = h.k(1, 6, U);
    let k1 = h.add(k, one, 6, U);
    let r = h.e.op(Op::And(d, (1 << 27) - 1), 28, S);
    let sk = h.rom(seed, k);
    let sk1 = h.rom(seed, k1);
    let dd = h.sub(sk1, sk, 33, S);
    let dd = h.rz(dd, 28, S);
    let lerp = h.mul(dd, r, 28, 28);
    let lerp = h.shr(lerp, 27);
    let mut y = h.add(sk, lerp, 64, S);
    let three = h.k(3 << 30, 64, S);
    for _ in 0..2 {
        let y33 = h.rz(y, 33, S);
        let t = h.mul(y33, y33, 33, 33);
        let t = h.shr(t, 30);
        let t = h.rz(t, 33, S);
        let u = h.mul(m, t, 34, 33);
        let u = h.shr(u, 30);
        let u = h.rz(u, 64, S);
        let v = h.sub(three, u, 64, S);
        let v = h.rz(v, 35, S);
        let yn = h.mul(y33, v, 33, 35);
        let yn = h.shr(yn, 31);
        y = h.rz(yn, 64, S);
    }
    let qh = h.e.op(Op::Shr(q, 1), 16, S);
    let c = h.k(fo - 30, 16, S);
    let sh = h.sub(c, qh, 16, S);
    let left = h.e.op(Op::ShlV(y, sh), 64, S);
    let nsh = h.e.op(Op::Neg(sh), 16, S);
    let right = h.e.op(Op::ShrV(y, nsh), 64, S);
    let c62 = h.k(62, 16, S);
    let z64 = h.k(0, 64, S);
    let right = h.sel(Cmp::Gt, nsh, c62, z64, right, (64, S));
    Ok(h.sel(Cmp::Ge, sh, zero, left, right, (64, S)))
}

fn disk64<X: Emit + ?Sized>(h: &mut H<X>, a: &[N], l: &[i128]) -> Result<Vec<N>> {
    let (x, y) = (a[0], a[1]);
    let (sx, sy, ox, oy) = (l[2], l[3], l[4], l[5]);
    let (r2, fsq, fw, r_raw, rs, sh) = (l[6], l[7], l[8], l[9], l[10], l[11]);
    let xf = h.scale_const(x, -sx);
    let yf = h.scale_const(y, -sy);
    let xx = h.mul(xf, xf, 32, 32);
    let yy = h.mul(yf, yf, 32, 32);
    let sq = h.add(xx, yy, 64, U);
    let r2k = h.k(r2, 64, U);
    let w = rsqrt64(h, sq, fsq, fw)?;
    // the largest 1/|v| when |v| > r: at sq = r2 + 1 (with a margin for the Newton steps)
    let wmax = (fw as f64).exp2() * ((fsq as f64).exp2() / (r2 as f64 + 1.0)).sqrt() * 1.001 + 2.0;
    let wbits = super::graph::const_bits(wmax.ceil() as i128).min(64);
    let rbits = super::graph::const_bits(r_raw);
    let rk = h.k(r_raw, rbits, S);
    let prod = h.mul(rk, w, rbits, wbits);
    let prod = h.shr(prod, rs as u32);
    let sc = h.rz(prod, 64, S);
    let one30 = h.k(1 << 30, 64, S);
    let sc = h.sel(Cmp::Gt, sc, one30, one30, sc, (64, S));
    let sc32 = h.rz(sc, 32, S);
    let px = h.mul(xf, sc32, 32, 32);
    let px = h.shr(px, sh as u32);
    let px = h.rz(px, 32, S);
    let py = h.mul(yf, sc32, 32, 32);
    let py = h.shr(py, sh as u32);
    let py = h.rz(py, 32, S);
    let kx = h.scale_const(x, ox);
    let ky = h.scale_const(y, oy);
    let one30 = h.k(1 << 30, 32, S);
    let ox = h.sel(Cmp::Le, sq, r2k, kx, px, (32, S));
    let oy = h.sel(Cmp::Le, sq, r2k, ky, py, (32, S));
    let os = h.sel(Cmp::Le, sq, r2k, one30, sc32, (32, S));
    Ok(vec![ox, oy, os])
}

fn disk<X: Emit + ?Sized>(h: &mut H<X>, a: &[N], l: &[i128]) -> Result<Vec<N>> {
    let seed = h.e.array(RSQRT_ARRAY)?;
    let (x, y) = (a[0], a[1]);
    let (sx, sy, ox, oy, r_raw, ks, kr) = (l[2], l[3], l[4], l[5], l[6], l[7], l[8]);
    let xf = h.scale_const(x, -sx);
    let yf = h.scale_const(y, -sy);
    let abs = |h: &mut H<X>, v: N| {
        let z = h.k(0, 32, S);
        let n = h.e.op(Op::Neg(v), 32, S);
        let a = h.sel(Cmp::Lt, v, z, n, v, (32, S));
        h.rz(a, 32, U)
    };
    let ax = abs(h, xf);
    let ay = abs(h, yf);
    let m = h.e.op(Op::Or(ax, ay), 32, U);
    let lg = h.e.op(Op::Log2(m), 8, S);
    let lg = h.rz(lg, 16, S);
    let c14 = h.k(14, 16, S);
    let lg = h.sub(lg, c14, 16, S);
    let lim = h.k(0x8000, 32, U);
    let z16 = h.k(0, 16, S);
    let e = h.sel(Cmp::Lt, m, lim, z16, lg, (16, S));
    let xs = h.e.op(Op::ShrV(xf, e), 32, S);
    let ys = h.e.op(Op::ShrV(yf, e), 32, S);
    let xx = h.mul(xs, xs, 17, 17);
    let xx = h.rz(xx, 32, U);
    let yy = h.mul(ys, ys, 17, 17);
    let yy = h.rz(yy, 32, U);
    let sq = h.add(xx, yy, 32, U);
    // rsqrt16(sq, h)
    let e2 = h.e.op(Op::Log2(sq), 8, S);
    let e2 = h.rz(e2, 16, S);
    let par = h.e.op(Op::And(e2, 1), 16, S);
    let c15 = h.k(15, 16, S);
    let s14 = h.sub(e2, c14, 16, S);
    let s15 = h.sub(e2, c15, 16, S);
    let s = h.sel(Cmp::Eq, par, z16, s14, s15, (16, S));
    let right = h.e.op(Op::ShrV(sq, s), 32, U);
    let ns = h.e.op(Op::Neg(s), 16, S);
    let left = h.e.op(Op::ShlV(sq, ns), 32, U);
    let m = h.sel(Cmp::Ge, s, z16, right, left, (32, U));
    let m = h.rz(m, 32, S);
    let c16k = h.k(16384, 32, S);
    let d = h.sub(m, c16k, 32, S);
    let i = h.shr(d, 9);
    let i = h.rz(i, 8, U);
    let one = h.k(1, 8, U);
    let i1 = h.add(i, one, 8, U);
    let r = h.e.op(Op::And(d, 511), 32, S);
    let s0 = h.rom(seed, i);
    let s1 = h.rom(seed, i1);
    let s0 = h.rz(s0, 32, S);
    let s1 = h.rz(s1, 32, S);
    let ds = h.sub(s1, s0, 32, S);
    let lerp = h.mul(ds, r, 17, 11);
    let lerp = h.shr(lerp, 9);
    let y0 = h.add(s0, lerp, 32, S);
    let t = h.mul(y0, y0, 18, 18);
    let t = h.shr(t, 15);
    let t = h.rz(t, 32, S);
    let u = h.mul(m, t, 18, 18);
    let u = h.shr(u, 14);
    let u = h.rz(u, 32, S);
    let c98 = h.k(98304, 32, S);
    let v = h.sub(c98, u, 32, S);
    let pr = h.mul(y0, v, 18, 19);
    let pr = h.rz(pr, 32, U);
    let pr = h.shr(pr, 16);
    let rq = h.rz(pr, 32, S);
    let c7 = h.k(7, 16, S);
    let sh2 = h.e.op(Op::Shr(s, 1), 16, S);
    let hh = h.add(c7, sh2, 16, S);
    // the scale factor
    let rbits = super::graph::const_bits(r_raw);
    let rk = h.k(r_raw, rbits, S);
    let z = h.mul(rk, rq, rbits, 17);
    let z = h.rz(z, 32, S);
    let cks = h.k(ks, 16, S);
    let shs = h.add(cks, hh, 16, S);
    let shs = h.add(shs, e, 16, S);
    let full = h.k(32768, 32, S);
    let zero = h.k(0, 32, S);
    let zs = h.e.op(Op::ShrV(z, shs), 32, S);
    let capped = h.sel(Cmp::Gt, zs, full, full, zs, (32, S));
    let c31 = h.k(31, 16, S);
    let c13 = h.k(13, 16, S);
    let sc = h.sel(Cmp::Ge, shs, c31, zero, capped, (32, S));
    let sc = h.sel(Cmp::Le, shs, c13, full, sc, (32, S));
    let zsq = h.k(0, 32, U);
    let sc = h.sel(Cmp::Ne, sq, zsq, sc, full, (32, S));
    // the limited components
    let zz = h.shr(z, 15);
    let zz = h.rz(zz, 18, S);
    let ckr = h.k(-kr, 16, S);
    let kk = h.sub(ckr, hh, 16, S);
    let px = h.mul(xs, zz, 17, 18);
    let px = h.rz(px, 32, S);
    let px = h.scale_var(px, kk);
    let py = h.mul(ys, zz, 17, 18);
    let py = h.rz(py, 32, S);
    let py = h.scale_var(py, kk);
    let kx = h.scale_const(x, ox);
    let ky = h.scale_const(y, oy);
    let ox = h.sel(Cmp::Eq, sc, full, kx, px, (32, S));
    let oy = h.sel(Cmp::Eq, sc, full, ky, py, (32, S));
    Ok(vec![ox, oy, sc])
}
