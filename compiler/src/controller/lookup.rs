//! Table lookups as IR: the model quantities the controllers read, stored as the tables
//! `compress` chooses, and the nodes that read them.
//!
//! Owns: turning "quantity Q at current (x, y) and the rotor angle" into nodes — one
//! `Locate` per (axis, value) and one `Weights` per cell, shared by every table looked up at
//! the same point; for tables in Fourier form the sine and cosine of each harmonic's phase,
//! computed once per step from one shared cosine table; and for a coordinate that is a
//! compile-time constant (a fixed id* command), a table sliced at that constant, so no run
//! time is spent on it. Must not: choose formats.

use super::builder::Builder;
use crate::compress::{self, Candidates, Choice, Field};
use std::collections::HashMap;
use std::rc::Rc;

/// The candidate representations of every table made so far, by table name (shared by the
/// passes of a build), and which candidate each table takes.
#[derive(Default)]
pub struct Selection {
    pub cache: HashMap<String, Rc<Candidates>>,
    /// Passing-candidate index per table name (absent: the first, the spec's preference).
    pub plan: HashMap<String, usize>,
    /// The tables made in this pass, in order.
    pub made: Vec<String>,
}
use crate::ir::*;
use crate::model::{self, BehaviorModel, Quantity};

/// A point in current where tables are looked up: the nodes holding id and iq.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub id: V,
    pub iq: V,
    /// The rotor angle to look up at (`None`: the measured one).
    pub theta: Option<V>,
}

/// A quantity registered for lookup (its IR tables are made when it is looked up).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Key(usize);

struct Registered {
    name: String,
    doc: String,
    field: Field,
    /// A tighter table budget than the spec's, as a fraction of the field's largest |value|.
    tolerance: Option<f64>,
}

/// One IR table made for a registered quantity, at a given slicing.
struct Made {
    key: Key,
    /// The constant first coordinate the table is sliced at (raw f64 bits), if any.
    slice: Option<u64>,
    table: TableId,
    /// The table's current axes and, for a grid in the angle, its angle axis (IR ids).
    axes: Vec<AxisId>,
}

pub struct Lookups<'m> {
    model: &'m BehaviorModel,
    /// Where each table's search is reported.
    progress: &'m dyn crate::progress::Progress,
    pub sel: Selection,
    opts: compress::Options,
    theta: Option<V>,
    regs: Vec<Registered>,
    made: Vec<Made>,
    /// IR axes by their definition, so equal axes are one axis.
    axis_cache: Vec<(String, AxisKind, usize, AxisId)>,
    locates: Vec<(AxisId, V, V)>,
    weights: Vec<(Vec<V>, V)>,
    /// Per angle node and harmonic order, its cosine and sine nodes (`usize::MAX`: not made
    /// yet).
    basis: Vec<(V, u32, V, V)>,
    /// The base harmonic (gcd of the model's harmonics) and its cosine and sine.
    base: u32,
    /// The cosine and sine of harmonic `h` of an angle, each from its own `Trig`: the base
    /// harmonic, and any harmonic that is not a multiple of it.
    base_nodes: Vec<(V, u32, (V, V))>,
    /// Chain values and their rounding to the basis format.
    uses: Vec<(V, V)>,
    /// The binary angle of the tables' angle origin.
    origin: u32,
}

fn file_name(p: &std::path::Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

impl<'m> Lookups<'m> {
    pub fn new(
        model: &'m BehaviorModel,
        opts: compress::Options,
        theta: Option<V>,
        sel: Selection,
        progress: &'m dyn crate::progress::Progress,
    ) -> Self {
        Lookups {
            model,
            progress,
            sel,
            opts,
            theta,
            regs: vec![],
            made: vec![],
            axis_cache: vec![],
            locates: vec![],
            weights: vec![],
            basis: vec![],
            base: base_harmonic(model),
            base_nodes: vec![],
            uses: vec![],
            origin: binary_angle(model.theta.offset),
        }
    }

    /// Register quantity `q` times `scale` under `name` (once; later calls return the same
    /// key).
    pub fn table(
        &mut self,
        name: &str,
        q: &Quantity,
        scale: f64,
        unit: &'static str,
        how: &str,
    ) -> Key {
        if let Some(k) = self.regs.iter().position(|r| r.name == name) {
            return Key(k);
        }
        let m = self.model;
        let doc = format!(
            "{how}; from {} ({} rows, fnv64 {:016x}), FEA grid id {}..{} A step {} ({}), iq {}..{} A step {} ({}), theta {} positions from {:.3} deg el",
            file_name(&m.source.file),
            m.source.rows,
            m.source.fnv64,
            m.id.start,
            m.id.end(),
            m.id.step,
            m.id.len,
            m.iq.start,
            m.iq.end(),
            m.iq.step,
            m.iq.len,
            m.theta.len,
            m.theta.offset.to_degrees()
        );
        let q = q.scaled(name, unit, scale);
        let field = Field {
            name: name.to_string(),
            unit,
            axes: vec![m.id.clone(), m.iq.clone()],
            theta: m.theta.clone(),
            coef: q.coef.clone(),
            cache: Default::default(),
        };
        self.regs.push(Registered {
            name: name.to_string(),
            doc,
            field,
            tolerance: None,
        });
        Key(self.regs.len() - 1)
    }

    fn axis(
        &mut self,
        b: &mut Builder,
        name: &str,
        unit: &'static str,
        kind: AxisKind,
        len: usize,
    ) -> AxisId {
        if let Some(a) = self
            .axis_cache
            .iter()
            .find(|(n, k, l, _)| n == name && *k == kind && *l == len)
        {
            return a.3;
        }
        let id = b.axis(name, unit, kind.clone(), len);
        self.axis_cache.push((name.to_string(), kind, len, id));
        id
    }

    fn ir_axis(&mut self, b: &mut Builder, a: &model::Axis) -> AxisId {
        self.axis(
            b,
            &a.name,
            a.unit,
            AxisKind::Linear {
                start: a.start,
                step: a.step,
            },
            a.len,
        )
    }

    fn locate(&mut self, b: &mut Builder, axis: AxisId, x: V) -> V {
        if let Some(l) = self.locates.iter().find(|(a, v, _)| *a == axis && *v == x) {
            return l.2;
        }
        let l = b.locate(axis, x);
        self.locates.push((axis, x, l));
        l
    }

    fn weights(&mut self, b: &mut Builder, locs: Vec<V>) -> V {
        if let Some(w) = self.weights.iter().find(|(l, _)| *l == locs) {
            return w.1;
        }
        let w = b.weights(locs.clone());
        self.weights.push((locs, w));
        w
    }

    /// The IR table for `key` sliced at the constant first coordinate `slice`, made once.
    fn made(&mut self, b: &mut Builder, key: Key, slice: Option<f64>) -> (TableId, Vec<AxisId>) {
        let bits = slice.map(f64::to_bits);
        if let Some(m) = self.made.iter().find(|m| m.key == key && m.slice == bits) {
            return (m.table, m.axes.clone());
        }
        let reg = &self.regs[key.0];
        let field = match slice {
            Some(x) => reg.field.slice_first(x),
            None => reg.field.clone(),
        };
        let (name, mut doc) = match slice {
            Some(x) => (
                format!("{}_at_id_{}", reg.name, fmt_const(x)),
                format!("{}; sliced at the constant id = {x} A", reg.doc),
            ),
            None => (reg.name.clone(), reg.doc.clone()),
        };
        let mut opts = self.opts;
        if let Some(t) = reg.tolerance {
            opts.tables_percent = opts.tables_percent.min(100.0 * t);
        }
        let progress = self.progress;
        let cands = self
            .sel
            .cache
            .entry(name.clone())
            .or_insert_with(|| {
                Rc::new(compress::candidates_reporting(
                    &field,
                    &opts,
                    &mut |done, total| {
                        progress.event(crate::progress::Event::Table {
                            name: &name,
                            done,
                            total,
                        })
                    },
                ))
            })
            .clone();
        let choice: Choice = cands.finish(self.sel.plan.get(&name).copied().unwrap_or(0));
        self.sel.made.push(name.clone());
        doc.push_str(&format!("; stored as {}", choice.desc));
        let unit = reg.field.unit;
        let quantity = reg.name.clone();
        let mut axes: Vec<AxisId> = choice.axes.iter().map(|a| self.ir_axis(b, a)).collect();
        if let Some(t) = &choice.theta {
            let ax = self.axis(
                b,
                "theta",
                "rad",
                AxisKind::Angle {
                    offset: t.offset,
                    period: t.period,
                },
                t.len,
            );
            axes.push(ax);
        }
        let t = b.table(Table {
            name,
            unit,
            doc,
            axes: axes.clone(),
            repr: choice.repr.clone(),
            error: choice.error.clone(),
            choice: choice.desc.clone(),
            quantity,
            slice,
        });
        self.made.push(Made {
            key,
            slice: bits,
            table: t,
            axes: axes.clone(),
        });
        (t, axes)
    }

    /// The cosine (`sin = false`) or sine of harmonic `k` of the angle from the tables'
    /// origin. The base harmonic `g` (the greatest common divisor of the model's harmonics)
    /// comes from a `Trig` of its phase; harmonic `m g` from harmonic `(m-1) g` by one
    /// rotation, `cos(a + b) = cos a cos b - sin a sin b`, `sin(a + b) = sin a cos b +
    /// cos a sin b`, so one sine and cosine per step serve every harmonic.
    fn basis(&mut self, b: &mut Builder, th: V, k: u32, sin: bool) -> V {
        if let Some(x) = self
            .basis
            .iter()
            .find(|x| x.0 == th && x.1 == k)
            .map(|x| (x.1, x.2, x.3))
        {
            let v = if sin { x.2 } else { x.1 };
            if v != usize::MAX {
                return v;
            }
        }
        let g = self.base;
        let node = if k == g || !k.is_multiple_of(g) || k < g {
            // the base, or a harmonic the rotation chain of the base cannot reach (a table's
            // own harmonic that the model's flux and torque do not have, e.g. an alias on a
            // grid whose positions are not a multiple of the symmetry): its own Trig
            let (c, s) = self.trig_pair(b, th, k);
            if sin {
                s
            } else {
                c
            }
        } else {
            let (c1, s1) = self.trig_pair(b, th, g);
            let cp = self.basis(b, th, k - g, false);
            let sp = self.basis(b, th, k - g, true);
            let r = if sin {
                let x = b.mul(sp, c1, "1");
                let y = b.mul(cp, s1, "1");
                b.add(x, y)
            } else {
                let x = b.mul(cp, c1, "1");
                let y = b.mul(sp, s1, "1");
                b.sub(x, y)
            };
            // |cos|, |sin| <= 1: the clamp never acts on the exact value; it keeps the
            // rotation chain's raw intervals from growing in the overflow proof
            let v = b.clamp(r, -1.0, 1.0 - (-30f64).exp2());
            b.p.nodes[v].chain = true;
            let tag = self.angle_tag(b, th);
            b.name(v, &format!("{}{k}{tag}", if sin { "sin" } else { "cos" }));
            v
        };
        match self.basis.iter_mut().find(|x| x.0 == th && x.1 == k) {
            Some(x) => {
                if sin {
                    x.3 = node
                } else {
                    x.2 = node
                }
            }
            None => self.basis.push(if sin {
                (th, k, usize::MAX, node)
            } else {
                (th, k, node, usize::MAX)
            }),
        }
        node
    }

    /// A name suffix for the basis values of an angle other than the measured one.
    fn angle_tag(&self, b: &Builder, th: V) -> String {
        if Some(th) == self.theta {
            String::new()
        } else {
            format!(
                "_{}",
                b.p.nodes[th]
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("a{th}"))
            )
        }
    }

    /// A chain value rounded to the basis format, made once.
    fn basis_value(&mut self, b: &mut Builder, x: V) -> V {
        if let Some(&(_, v)) = self.uses.iter().find(|(c, _)| *c == x) {
            return v;
        }
        let v = b.basis_value(x);
        let n = b.p.nodes[x].name.clone().unwrap_or_default();
        b.name(v, &format!("{n}_b"));
        self.uses.push((x, v));
        v
    }

    /// The cosine and sine of harmonic `g` of angle `theta`, from one `Trig`.
    fn trig_pair(&mut self, b: &mut Builder, theta: V, g: u32) -> (V, V) {
        if let Some(x) = self.base_nodes.iter().find(|x| x.0 == theta && x.1 == g) {
            return x.2;
        }
        // phase of g (theta - origin): g theta - g origin, mod 2^32
        let off = 0u32.wrapping_sub(g.wrapping_mul(self.origin));
        let exact = (-(g as f64) * self.model.theta.offset).rem_euclid(std::f64::consts::TAU);
        let ph = b.phase(theta, g, off, exact);
        let (c, s) = b.trig(ph);
        let tag = self.angle_tag(b, theta);
        b.name(c, &format!("cos{g}{tag}"));
        b.name(s, &format!("sin{g}{tag}"));
        self.base_nodes.push((theta, g, (c, s)));
        (c, s)
    }

    /// Register a field of the caller's own (axes other than the model's currents).
    pub fn table_field(&mut self, field: Field, doc: &str) -> Key {
        self.register_field(field, doc, None)
    }

    /// [`Lookups::table_field`] stored within `tolerance` of the field's largest |value|
    /// where that is tighter than the spec's table budget (a table whose error another
    /// stage amplifies).
    pub fn table_field_within(&mut self, field: Field, doc: &str, tolerance: f64) -> Key {
        self.register_field(field, doc, Some(tolerance))
    }

    fn register_field(&mut self, field: Field, doc: &str, tolerance: Option<f64>) -> Key {
        if let Some(k) = self.regs.iter().position(|r| r.name == field.name) {
            return Key(k);
        }
        self.regs.push(Registered {
            name: field.name.clone(),
            doc: doc.to_string(),
            field,
            tolerance,
        });
        Key(self.regs.len() - 1)
    }

    /// Look up `key` at `pt` and the rotor angle.
    pub fn look(&mut self, b: &mut Builder, key: Key, pt: &Point, name: &str) -> V {
        let slice = match b.p.nodes[pt.id].op {
            Op::Const(c) => Some(c),
            _ => None,
        };
        let coords: Vec<V> = if slice.is_some() {
            vec![pt.iq]
        } else {
            vec![pt.id, pt.iq]
        };
        self.look_at(b, key, slice, &coords, pt.theta, name)
    }

    /// Look up `key` (sliced at its first axis' constant `slice`, if any) at the values
    /// `coords` of its remaining axes and the angle `theta` (`None`: the measured one).
    pub fn look_at(
        &mut self,
        b: &mut Builder,
        key: Key,
        slice: Option<f64>,
        coords: &[V],
        theta: Option<V>,
        name: &str,
    ) -> V {
        let (t, axes) = self.made(b, key, slice);
        let th = theta.or(self.theta);
        let mut locs: Vec<V> = vec![];
        for (k, &a) in axes.iter().enumerate() {
            let x = if k < coords.len() {
                coords[k]
            } else {
                th.expect("an angle axis exists only with a rotor angle")
            };
            locs.push(self.locate(b, a, x));
        }
        let w = self.weights(b, locs);
        let basis = match &b.p.tables[t].repr {
            TableRepr::Grid { .. } => vec![],
            TableRepr::Fourier { harmonics, .. } => {
                let hs = harmonics.clone();
                let mut v = vec![];
                let th = th.expect("Fourier tables exist only for maps with a rotor angle");
                for h in hs {
                    let c = self.basis(b, th, h.k, false);
                    v.push(self.basis_value(b, c));
                    if !h.cos_only {
                        let s = self.basis(b, th, h.k, true);
                        v.push(self.basis_value(b, s));
                    }
                }
                v
            }
        };
        let v = b.interp(t, w, basis);
        b.name(v, name)
    }
}

/// A constant for a table name: `0`, `m12p5` for -12.5.
fn fmt_const(x: f64) -> String {
    let s = format!("{x}");
    s.replace('-', "m").replace('.', "p")
}

/// The greatest common divisor of the model's harmonic orders (1 if it has none).
fn base_harmonic(m: &BehaviorModel) -> u32 {
    fn gcd(a: u32, b: u32) -> u32 {
        if b == 0 {
            a
        } else {
            gcd(b, a % b)
        }
    }
    let g = m
        .fit
        .psi_harmonics
        .iter()
        .chain(&m.fit.torque_harmonics)
        .filter(|&&k| k > 0)
        .fold(0u32, |g, &k| gcd(g, k as u32));
    g.max(1)
}
