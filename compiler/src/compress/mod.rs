//! Table compression: the stored representation of every table, chosen under the table
//! budget.
//!
//! Owns: the candidate representations of one model quantity (a [`Field`]) — a grid of node
//! values in (current, angle) at the FEA's angle resolution or resampled finer from the
//! series, or a Fourier form (mean and a subset of harmonics per current node); 8- or
//! 16-bit storage with a per-table scale; the FEA's current grid or a coarser uniform one —
//! their quantization, their exact error against the model at the FEA nodes and samples, a
//! sound bound on that error anywhere in the domain, the held-out errors, an estimate of
//! their cost per lookup, and the choice among them. Must not: build IR nodes or know the
//! controllers (the builder asks for a table and gets a [`Choice`]).
//!
//! The model is the reference: at a current node the quantity is the series of
//! [`crate::model::spectral`] in the angle. Between the nodes the candidates are ranked, and
//! the sound bound is taken, against the bilinear interpolation in current; the chosen one
//! is also measured between the nodes against the C1 spline in current (the tensor
//! not-a-knot spline of [`crate::model::spline`], the one behind the derivatives): at the
//! cell midpoints and on a 4 x 4 lattice per cell, at every FEA angle sample
//! ([`TableError::between_max`]). A representation's error is measured against the model,
//! never against itself.

mod cost;
mod fit;

pub use cost::Lookup;

use crate::ir::{Format, Harmonic, TableError, TableRepr};
use crate::model::spectral;
use crate::model::{AngleAxis, Axis};

/// A model quantity to be stored as a table: the series at every node of one or two current
/// axes (row-major, the last axis fastest).
#[derive(Clone, Debug)]
pub struct Field {
    pub name: String,
    pub unit: &'static str,
    pub axes: Vec<Axis>,
    /// The model's angle samples (`len == 1`: no position dependence).
    pub theta: AngleAxis,
    /// Per node, the series coefficients (layout of `model::spectral`), `theta.len` each.
    pub coef: Vec<Vec<f64>>,
    /// What the measurements compute once per field (`Default::default()` for a new one).
    pub cache: FieldCache,
}

/// The values a field's measurements share, computed on first use: the model at the test
/// angles, the basis rows of the test angles, the largest |value| at the samples.
#[derive(Clone, Debug, Default)]
pub struct FieldCache {
    test: std::sync::OnceLock<std::sync::Arc<Vec<f64>>>,
    basis: std::sync::OnceLock<std::sync::Arc<Vec<Vec<f64>>>>,
    max_abs: std::sync::OnceLock<f64>,
}

impl Field {
    pub fn nodes(&self) -> usize {
        self.coef.len()
    }
    /// The model's value at node `n`, sample `c`.
    pub fn sample(&self, n: usize, c: usize) -> f64 {
        spectral::eval(&self.coef[n], self.phi(c))
    }
    fn phi(&self, c: usize) -> f64 {
        std::f64::consts::TAU * c as f64 / self.theta.len as f64
    }
    /// The largest `g` such that every harmonic of the field (above 1e-9 of the largest
    /// amplitude) is a multiple of `g`: the field repeats every `2pi/g`, and a grid over one
    /// such period holds it. 1 without an angle.
    pub fn period(&self) -> u32 {
        let n = self.theta.len;
        if n < 2 {
            return 1;
        }
        let mut amp = vec![0.0f64; n / 2 + 1];
        for c in &self.coef {
            for k in spectral::orders(n) {
                amp[k] = amp[k].max(spectral::amplitude(c, k));
            }
        }
        let top = amp.iter().skip(1).fold(0.0f64, |m, &a| m.max(a));
        if top == 0.0 {
            return n as u32;
        }
        let mut g = 0usize;
        for (k, &a) in amp.iter().enumerate().skip(1) {
            if a > 1e-9 * top {
                g = gcd(g, k);
            }
        }
        // the grid's positions per period must tile the FEA's samples
        let g = g.max(1);
        if n.is_multiple_of(g) {
            g as u32
        } else {
            1
        }
    }
    /// The model at every current node and [`fit::test_angles`], node-major (cached).
    fn model_at_test_angles(&self) -> std::sync::Arc<Vec<f64>> {
        self.cache
            .test
            .get_or_init(|| {
                let n = self.theta.len;
                let bases: Vec<_> = fit::test_angles(n)
                    .into_iter()
                    .map(|phi| spectral::basis_at(n, phi))
                    .collect();
                let mut v = Vec::with_capacity(self.nodes() * bases.len());
                for c in &self.coef {
                    spectral::eval_many(c, &bases, &mut v);
                }
                std::sync::Arc::new(v)
            })
            .clone()
    }
    /// The basis rows of the test angles (cached).
    fn test_basis(&self) -> std::sync::Arc<Vec<Vec<f64>>> {
        self.cache
            .basis
            .get_or_init(|| {
                let n = self.theta.len;
                std::sync::Arc::new(
                    fit::test_angles(n)
                        .into_iter()
                        .map(|phi| fit::basis_row(n, phi))
                        .collect(),
                )
            })
            .clone()
    }
    /// Largest |value| at the samples (cached).
    pub fn max_abs(&self) -> f64 {
        *self.cache.max_abs.get_or_init(|| {
            let n = self.theta.len;
            let bases: Vec<_> = (0..n).map(|c| spectral::basis_at(n, self.phi(c))).collect();
            let mut m: f64 = 0.0;
            let mut v = Vec::with_capacity(n);
            for coef in &self.coef {
                v.clear();
                spectral::eval_many(coef, &bases, &mut v);
                m = v.iter().fold(m, |m, x| m.max(x.abs()));
            }
            m
        })
    }
    /// The field at arbitrary fractional node positions (one per axis, clamped): the
    /// bilinear interpolation of the node series.
    fn coef_at(&self, pos: &[f64]) -> Vec<f64> {
        let dims: Vec<usize> = self.axes.iter().map(|a| a.len).collect();
        let mut out = vec![0.0; self.theta.len];
        let n = dims.len();
        for corner in 0..1usize << n {
            let mut w = 1.0;
            let mut idx = 0;
            for k in 0..n {
                let p = pos[k].clamp(0.0, (dims[k] - 1) as f64);
                let i = (p.floor() as usize).min(dims[k].saturating_sub(2));
                let f = p - i as f64;
                let (node, wk) = if corner >> k & 1 == 1 {
                    ((i + 1).min(dims[k] - 1), f)
                } else {
                    (i, 1.0 - f)
                };
                w *= wk;
                idx = idx * dims[k] + node;
            }
            if w != 0.0 {
                for (o, c) in out.iter_mut().zip(&self.coef[idx]) {
                    *o += w * c;
                }
            }
        }
        out
    }
    /// The field at fractional node positions `pos` (one per axis, clamped): the tensor
    /// product of the C1 spline in each current axis of the node series. `ops[k]` is
    /// `spline::Derivative::new(len_k, 1.0)` (the caller builds them once).
    fn spline_coef_at(&self, pos: &[f64], ops: &[crate::model::spline::Derivative]) -> Vec<f64> {
        let dims: Vec<usize> = self.axes.iter().map(|a| a.len).collect();
        let w: Vec<Vec<f64>> = ops.iter().zip(pos).map(|(d, &p)| d.weights(p)).collect();
        let mut out = vec![0.0; self.theta.len];
        for (n, c) in self.coef.iter().enumerate() {
            let idx = unflatten(n, &dims);
            let wn: f64 = idx.iter().zip(&w).map(|(&i, wk)| wk[i]).product();
            if wn != 0.0 {
                for (o, v) in out.iter_mut().zip(c) {
                    *o += wn * v;
                }
            }
        }
        out
    }
    /// The field's series at current values `x` (one per axis).
    pub fn coef_at_current(&self, x: &[f64]) -> Vec<f64> {
        let pos: Vec<f64> = self
            .axes
            .iter()
            .zip(x)
            .map(|(a, &v)| (v - a.start) / a.step)
            .collect();
        self.coef_at(&pos)
    }
    /// The field resampled on other current axes (same spans or inside them).
    pub fn resampled(&self, axes: Vec<Axis>) -> Field {
        let dims: Vec<usize> = axes.iter().map(|a| a.len).collect();
        let total: usize = dims.iter().product();
        let mut coef = Vec::with_capacity(total);
        for n in 0..total {
            let idx = unflatten(n, &dims);
            let x: Vec<f64> = axes.iter().zip(&idx).map(|(a, &i)| a.node(i)).collect();
            coef.push(self.coef_at_current(&x));
        }
        Field {
            axes,
            coef,
            cache: Default::default(),
            ..self.clone()
        }
    }
    /// The field with the first current axis fixed at `x` (a compile-time constant
    /// coordinate): one axis fewer.
    pub fn slice_first(&self, x: f64) -> Field {
        let a0 = &self.axes[0];
        let rest: Vec<Axis> = self.axes[1..].to_vec();
        let dims: Vec<usize> = rest.iter().map(|a| a.len).collect();
        let total: usize = dims.iter().product::<usize>().max(1);
        let p0 = ((x - a0.start) / a0.step).clamp(0.0, (a0.len - 1) as f64);
        let mut coef = Vec::with_capacity(total);
        for n in 0..total {
            let idx = unflatten(n, &dims);
            let mut pos = vec![p0];
            pos.extend(idx.iter().map(|&i| i as f64));
            coef.push(self.coef_at(&pos));
        }
        Field {
            name: self.name.clone(),
            unit: self.unit,
            axes: rest,
            theta: self.theta.clone(),
            coef,
            cache: Default::default(),
        }
    }
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

fn unflatten(mut n: usize, dims: &[usize]) -> Vec<usize> {
    let mut idx = vec![0; dims.len()];
    for k in (0..dims.len()).rev() {
        idx[k] = n % dims[k];
        n /= dims[k];
    }
    idx
}

/// What to optimize when several representations meet the table budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prefer {
    /// The fewest bytes (ties: the fewest instructions).
    Size,
    /// The fewest instructions per lookup (ties: the fewest bytes).
    Speed,
}

/// The compression settings (from `[budget]` and `[target]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Largest error of a table against the model, as a percentage of the quantity's largest
    /// |value|, at the FEA nodes and samples (`budget.tables_percent`).
    pub tables_percent: f64,
    pub prefer: Prefer,
    /// The target has a 32x32 -> 64 multiply (for the cost estimates).
    pub mul_64: bool,
    /// Forms allowed (for benchmarks and tests): Fourier, grids resampled in the angle,
    /// coarser current grids.
    pub allow_fourier: bool,
    pub allow_resample: bool,
    pub allow_coarse: bool,
    /// The widest storage of a table value tried (8, 16 or 32); every narrower one of
    /// 8, 16, 32 is tried too (harmonic coefficients stop at 16).
    pub max_bits: u32,
    /// Only the field's own grid in current and angle (every FEA position, no period, no
    /// change of basis): the baselines of `target.tables = "grid"` and `"raw"`.
    pub fea_grid: bool,
    /// Only `max_bits`, no narrower storage (`target.tables = "raw"`).
    pub exact_bits: bool,
    /// Every passing candidate is measured and ranked (the joint choice under
    /// `target.table_bytes_max` picks among them); otherwise only what can come first is.
    pub rank_all: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            tables_percent: crate::spec::DEFAULT_TABLES_PERCENT,
            prefer: Prefer::Size,
            mul_64: true,
            allow_fourier: true,
            allow_resample: true,
            allow_coarse: true,
            max_bits: crate::spec::DEFAULT_TABLE_BITS,
            fea_grid: false,
            exact_bits: false,
            rank_all: false,
        }
    }
}

/// The angle axis of a grid: `len` positions over `2pi/period` from `offset` (electrical
/// rad).
#[derive(Clone, Debug, PartialEq)]
pub struct GridAngle {
    pub offset: f64,
    pub period: u32,
    pub len: usize,
}

/// How a candidate was made (to make the chosen one again with every measurement).
#[derive(Clone, Debug)]
enum Recipe {
    Grid(Vec<Axis>, usize, u32, u32),
    Fourier(Vec<Axis>, Vec<usize>, u32),
}

/// The representation chosen for a field.
#[derive(Clone, Debug)]
pub struct Choice {
    pub repr: TableRepr,
    /// The current axes of the stored table (the field's, or coarser).
    pub axes: Vec<Axis>,
    /// For a grid with the angle as an axis: its positions (the FEA's or resampled finer).
    pub theta: Option<GridAngle>,
    pub error: TableError,
    /// One line: the form, the bits, the harmonics or positions, the current grid.
    pub desc: String,
    pub cost: Lookup,
    /// The other candidates that met the budget, one line each (bytes, cost), for reports.
    pub considered: Vec<String>,
}

impl Choice {
    pub fn bytes(&self) -> usize {
        self.repr.bytes()
    }
}

/// Quantize `v` to `bits` with a format fitted to `[lo, hi]` (round to nearest).
fn fmt_for(bits: u32, lo: f64, hi: f64) -> Format {
    Format::fitting(bits, lo, hi).unwrap_or(Format::new(bits, 0))
}

/// What the ranking needs of a candidate: its stored numbers are dropped once measured
/// ([`Candidates::finish`] makes the chosen one again from its [`Recipe`]), so that the
/// candidates of a large map do not hold every table tried.
#[derive(Clone, Debug)]
struct Made {
    bytes: usize,
    cost: Lookup,
    desc: String,
    node_max: f64,
    /// A grid at the FEA's own angle positions, or a grid without an angle axis: what the
    /// fallback may be.
    fallback_ok: bool,
}

impl Made {
    fn of(c: Choice, f: &Field) -> Made {
        Made {
            bytes: c.bytes(),
            node_max: c.error.node_max,
            fallback_ok: matches!(c.repr, TableRepr::Grid { .. })
                && c.theta
                    .as_ref()
                    .is_none_or(|t| t.len * t.period as usize == f.theta.len),
            cost: c.cost,
            desc: c.desc,
        }
    }
}

/// The representations of one field that meet the table budget, in the order of `o.prefer`
/// (the first is what [`choose`] returns), measured at the current nodes and test angles;
/// the chosen one is measured in full (sound bound, held-out errors) by [`Candidates::finish`].
#[derive(Clone, Debug)]
pub struct Candidates {
    field: Field,
    opts: Options,
    made: Vec<(Made, Recipe)>,
    /// Indices into `made` of the passing candidates, best first; empty when none passes.
    pub passing: Vec<usize>,
    /// The fallback when none passes: the most accurate grid at the FEA's positions.
    fallback: usize,
}

impl Candidates {
    /// (bytes, estimated instructions per lookup) of passing candidate `k`.
    pub fn cost(&self, k: usize) -> (usize, f64) {
        let c = &self.made[self.passing[k]].0;
        (c.bytes, c.cost.instructions)
    }
    pub fn desc(&self, k: usize) -> &str {
        &self.made[self.passing[k]].0.desc
    }
    /// Passing candidate `k` (or the fallback if `k` is out of range), measured in full, with
    /// the other passing candidates listed.
    pub fn finish(&self, k: usize) -> Choice {
        let idx = self.passing.get(k).copied().unwrap_or(self.fallback);
        let (_, r) = &self.made[idx];
        let f = &self.field;
        let o = &self.opts;
        let mut best = match r {
            Recipe::Grid(axes, m, g, bits) => {
                let src = if axes == &f.axes {
                    f.clone()
                } else {
                    f.resampled(axes.clone())
                };
                fit::grid(
                    f,
                    &src,
                    &fit::GridValues::new(f, &src, *m, *g),
                    *bits,
                    o,
                    true,
                )
            }
            Recipe::Fourier(axes, hs, hb) => {
                let src = if axes == &f.axes {
                    f.clone()
                } else {
                    f.resampled(axes.clone())
                };
                fit::fourier(f, &src, hs, *hb, o, true)
            }
        };
        best.considered = self
            .passing
            .iter()
            .take(6)
            .map(|&i| {
                let c = &self.made[i].0;
                format!(
                    "{} bytes, ~{:.0} instr: {}",
                    c.bytes, c.cost.instructions, c.desc
                )
            })
            .collect();
        best
    }
}

/// Every candidate representation of `f` under `o` (see [`Candidates`]).
pub fn candidates(f: &Field, o: &Options) -> Candidates {
    candidates_reporting(f, o, &mut |_, _| {})
}

/// [`candidates`], calling `on_grid(done, total)` before each current grid it measures (the
/// FEA's, then the coarser ones).
pub fn candidates_reporting(
    f: &Field,
    o: &Options,
    on_grid: &mut dyn FnMut(usize, usize),
) -> Candidates {
    let max_abs = f.max_abs();
    let limit = o.tables_percent / 100.0 * max_abs;
    let widths: Vec<u32> = [8, 16, 32]
        .into_iter()
        .filter(|&b| b <= o.max_bits.max(8) && (!o.exact_bits || b == o.max_bits))
        .collect();
    let mut grids: Vec<Vec<Axis>> = vec![f.axes.clone()];
    if o.fea_grid {
        let mut made: Vec<(Made, Recipe)> = vec![];
        let n = f.theta.len;
        let gv = fit::GridValues::new(f, f, n, 1);
        // a word-length optimizer looks at the stored values only: the narrowest width
        // whose rounding (half an LSB) meets the budget; the errors between the FEA angles
        // (the linear interpolation of the harmonics) are reported, not optimized
        let rounding = |c: &Choice| match &c.repr {
            TableRepr::Grid { fmt, .. } => fmt.lsb() / 2.0,
            _ => f64::INFINITY,
        };
        let mut k = None;
        for &bits in &widths {
            let c = fit::grid(f, f, &gv, bits, o, false);
            if k.is_none() && rounding(&c) <= limit {
                k = Some(made.len());
            }
            made.push((Made::of(c, f), Recipe::Grid(f.axes.clone(), n, 1, bits)));
        }
        let k = k.unwrap_or(made.len() - 1);
        return Candidates {
            field: f.clone(),
            opts: *o,
            made,
            passing: vec![k],
            fallback: k,
        };
    }
    if o.allow_coarse {
        grids.extend(fit::coarser_grids(&f.axes));
    }
    let mut made: Vec<(Made, Recipe)> = vec![];
    let n = f.theta.len;
    // Grids in (current, angle) over one period of the angle: the FEA's positions, and finer
    // ones from the series.
    let g = f.period();
    let per = n.div_ceil(g as usize).max(1);
    let mut positions = vec![per];
    if o.allow_resample && n > 1 {
        positions.extend([2 * per, 3 * per, 4 * per]);
    }
    // Unless every passing candidate is wanted (`o.rank_all`), a candidate ranked no better
    // than a passing one made before it can never come first (ties go to the earlier one):
    // it is not measured, nor is a current grid all of whose candidates are that.
    let mut best: Option<(f64, f64)> = None;
    let beaten = |best: &Option<(f64, f64)>, k: (f64, f64)| {
        !o.rank_all
            && best.is_some_and(|b| {
                matches!(
                    b.partial_cmp(&k),
                    Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
                )
            })
    };
    let keep = |made: &mut Vec<(Made, Recipe)>, best: &mut Option<(f64, f64)>, c: Made, r| {
        if c.node_max <= limit && c.node_max.is_finite() {
            *best = Some(rank_key(o, c.bytes, c.cost.instructions));
        }
        made.push((c, r));
    };
    for (done, axes) in grids.iter().enumerate() {
        on_grid(done, grids.len());
        let nodes: usize = axes.iter().map(|a| a.len).product::<usize>().max(1);
        if o.prefer == Prefer::Size && !o.rank_all {
            // the fewest bytes any candidate on these axes could have: a Fourier table of
            // the mean alone (16 bits a node), or the narrowest grid at the FEA's positions
            let mut least = nodes * per * widths[0] as usize / 8;
            if o.allow_fourier && n > 1 {
                least = least.min(2 * nodes);
            }
            if best.is_some_and(|b| b.0 < least as f64) {
                continue;
            }
        }
        let src = if axes == &f.axes {
            f.clone()
        } else {
            f.resampled(axes.clone())
        };
        if axes != &f.axes && fit::resample_exceeds(f, &src, limit) {
            continue;
        }
        for &m in &positions {
            let mut gv = None;
            for &bits in &widths {
                let (bytes, cost) = fit::grid_shape(f, &src, m, bits, o);
                if beaten(&best, rank_key(o, bytes, cost.instructions)) {
                    continue;
                }
                let gv = gv.get_or_insert_with(|| fit::GridValues::new(f, &src, m, g));
                let c = Made::of(fit::grid(f, &src, gv, bits, o, false), f);
                debug_assert_eq!((c.bytes, &c.cost), (bytes, &cost));
                keep(
                    &mut made,
                    &mut best,
                    c,
                    Recipe::Grid(axes.clone(), m, g, bits),
                );
            }
        }
        if o.allow_fourier && n > 1 {
            for hs in fit::harmonic_sets(&src, limit) {
                for &hb in &widths {
                    if hb == 32 {
                        continue;
                    }
                    let (bytes, cost) = fit::fourier_shape(f, &src, &hs, hb, o);
                    if beaten(&best, rank_key(o, bytes, cost.instructions)) {
                        continue;
                    }
                    let c = Made::of(fit::fourier(f, &src, &hs, hb, o, false), f);
                    debug_assert_eq!((c.bytes, &c.cost), (bytes, &cost));
                    keep(
                        &mut made,
                        &mut best,
                        c,
                        Recipe::Fourier(axes.clone(), hs.clone(), hb),
                    );
                }
            }
        }
    }
    rank(f, o, made, limit)
}

/// What the candidates are ranked by under `o.prefer` (lower is better).
fn rank_key(o: &Options, bytes: usize, instructions: f64) -> (f64, f64) {
    match o.prefer {
        Prefer::Size => (bytes as f64, instructions),
        Prefer::Speed => (instructions, bytes as f64),
    }
}

/// The candidates `made` of `f`, the passing ones ranked by `o.prefer`.
fn rank(f: &Field, o: &Options, made: Vec<(Made, Recipe)>, limit: f64) -> Candidates {
    let ok = |c: &Made| c.node_max <= limit && c.node_max.is_finite();
    let key = |c: &Made| rank_key(o, c.bytes, c.cost.instructions);
    let mut passing: Vec<usize> = (0..made.len()).filter(|&i| ok(&made[i].0)).collect();
    passing.sort_by(|&a, &b| {
        key(&made[a].0)
            .partial_cmp(&key(&made[b].0))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let fallback = (0..made.len())
        .filter(|&i| made[i].0.fallback_ok)
        .min_by(|&a, &b| made[a].0.node_max.total_cmp(&made[b].0.node_max))
        .expect("a grid candidate exists");
    Candidates {
        field: f.clone(),
        opts: *o,
        made,
        passing,
        fallback,
    }
}

/// Choose the stored representation of `f` under `o`. Always returns something: when no
/// candidate meets the tolerance, the most accurate grid at the FEA's positions (the widest
/// allowed), whose error the report shows.
pub fn choose(f: &Field, o: &Options) -> Choice {
    candidates(f, o).finish(0)
}

/// The exact model representation as a grid at the FEA's own resolution and `bits` (for
/// baselines and tests).
pub fn plain_grid(f: &Field, bits: u32) -> Choice {
    let o = Options {
        max_bits: bits,
        ..Options::default()
    };
    fit::grid(
        f,
        f,
        &fit::GridValues::new(f, f, f.theta.len, 1),
        bits,
        &o,
        true,
    )
}

/// A grid over one period of the field's angle dependence ([`Field::period`]) with `m`
/// positions per period and `bits` (for tests).
pub fn periodic_grid(f: &Field, m: usize, bits: u32) -> Choice {
    let o = Options {
        max_bits: bits,
        ..Options::default()
    };
    fit::grid(
        f,
        f,
        &fit::GridValues::new(f, f, m, f.period()),
        bits,
        &o,
        true,
    )
}

/// A Fourier representation with exactly the harmonics `orders` (0 included or not, it is
/// always stored) and `bits` per harmonic coefficient (for tests).
pub fn fourier_with(f: &Field, orders: &[usize], bits: u32) -> Choice {
    fit::fourier(f, f, orders, bits, &Options::default(), true)
}

/// The harmonic descriptors of a Fourier table of `n` samples.
pub fn harmonics_of(orders: &[usize], n: usize) -> Vec<Harmonic> {
    orders
        .iter()
        .filter(|&&k| k > 0)
        .map(|&k| Harmonic {
            k: k as u32,
            cos_only: 2 * k == n,
        })
        .collect()
}

pub(crate) use fit::storage_note;

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(name: &str, len: usize) -> Axis {
        Axis {
            name: name.into(),
            unit: "A",
            start: -10.0,
            step: 2.0,
            len,
        }
    }

    /// A field without angle dependence whose node values are `g` of the node positions.
    fn field(axes: Vec<Axis>, g: impl Fn(&[f64]) -> f64) -> Field {
        let dims: Vec<usize> = axes.iter().map(|a| a.len).collect();
        let total: usize = dims.iter().product();
        let coef = (0..total)
            .map(|n| {
                let p: Vec<f64> = unflatten(n, &dims).iter().map(|&i| i as f64).collect();
                vec![g(&p)]
            })
            .collect();
        Field {
            name: "f".into(),
            unit: "V",
            axes,
            theta: AngleAxis {
                offset: 0.0,
                len: 1,
            },
            coef,
            cache: Default::default(),
        }
    }

    /// On a cubic times a quadratic (which the not-a-knot spline reproduces exactly), the
    /// error between the nodes of a 32-bit grid is that of the bilinear interpolation of
    /// the exact function, computed here directly on the same lattice.
    #[test]
    fn the_error_between_nodes_is_the_bilinear_interpolation_against_the_spline() {
        let g = |p: &[f64]| {
            let (x, y) = (p[0], p[1]);
            (1.0 + 0.5 * x - 0.3 * x * x + 0.05 * x * x * x) * (2.0 + 0.2 * y * y)
        };
        let (na, nb) = (6, 5);
        let f = field(vec![axis("id", na), axis("iq", nb)], g);
        let c = plain_grid(&f, 32);
        let (mut all, mut mid) = (0.0f64, 0.0f64);
        for qa in 0..=4 * (na - 1) {
            for qb in 0..=4 * (nb - 1) {
                let (x, y) = (qa as f64 / 4.0, qb as f64 / 4.0);
                let (i, j) = (
                    (x.floor() as usize).min(na - 2),
                    (y.floor() as usize).min(nb - 2),
                );
                let (u, v) = (x - i as f64, y - j as f64);
                let at = |a: usize, b: usize| g(&[a as f64, b as f64]);
                let bl = (1.0 - u) * (1.0 - v) * at(i, j)
                    + u * (1.0 - v) * at(i + 1, j)
                    + (1.0 - u) * v * at(i, j + 1)
                    + u * v * at(i + 1, j + 1);
                let d = (bl - g(&[x, y])).abs();
                all = all.max(d);
                if qa % 4 == 2 && qb % 4 == 2 {
                    mid = mid.max(d);
                }
            }
        }
        let e = &c.error;
        let (bm, mm) = (e.between_max.unwrap(), e.midpoint_max.unwrap());
        assert!(all > 1e-3 && (bm - all).abs() < 1e-6 * all, "{bm} vs {all}");
        assert!((mm - mid).abs() < 1e-6 * mid && mm <= bm, "{mm} vs {mid}");
        // At the nodes the grid is the data (32 bits).
        assert!(e.node_max < 1e-6 * all);
    }

    /// A field linear in current has no error between the nodes beyond the storage's.
    #[test]
    fn a_linear_field_has_no_error_between_nodes() {
        let f = field(vec![axis("iq", 7)], |p| 3.0 - 0.25 * p[0]);
        let e = plain_grid(&f, 32).error;
        assert!(e.between_max.unwrap() < 1e-6, "{:?}", e.between_max);
        // Without a current axis of two nodes there is nothing between nodes.
        let g = field(vec![axis("iq", 1)], |_| 1.0);
        assert_eq!(plain_grid(&g, 32).error.between_max, None);
    }
}
