//! Array front ends: MATLAB .mat (level 5, through the `matfile` crate) and JSON files of
//! named numeric arrays, into rows.
//!
//! Two layouts, found from the shapes of the variables the spec's `[tables.columns]` names:
//! - long form: every mapped variable has the same number of elements (vectors of rows, or
//!   `meshgrid`/`ndgrid` matrices as SyR-e and motulator write them); element k of each is one
//!   row. With a theta variable the elements are visited with theta varying fastest.
//! - gridded: the current (and angle) variables are vectors, and each value variable is an
//!   array whose dimensions are the axes' lengths in some order; `tables.dims` names that
//!   order where the lengths alone do not tell it.
//!
//! In messages, "line" is the 1-based row number of that row list (for the long form, the
//! element number in the file's storage order: column-major for .mat, row-major for JSON).
//! Must not: accept complex, non-numeric or ragged data silently.

use super::grid::{ColRef, RawTable, Sample};
use crate::error::{Diagnostic, Result};
use crate::spec::{AngleFrame, Column, Currents, IngestOptions, TableSource, Values};

/// One numeric array: its name, dimensions and data in storage order.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct NamedArray {
    pub name: String,
    pub dims: Vec<usize>,
    pub data: Vec<f64>,
    /// Storage order: the first index varies fastest (MATLAB) or the last (JSON, C).
    pub column_major: bool,
}

impl NamedArray {
    /// Strides of each dimension in `data`.
    fn strides(&self) -> Vec<usize> {
        let n = self.dims.len();
        let mut s = vec![1usize; n];
        if self.column_major {
            for k in 1..n {
                s[k] = s[k - 1] * self.dims[k - 1];
            }
        } else {
            for k in (0..n.saturating_sub(1)).rev() {
                s[k] = s[k + 1] * self.dims[k + 1];
            }
        }
        s
    }
    /// The dimensions longer than 1.
    fn long_dims(&self) -> Vec<usize> {
        self.dims.iter().copied().filter(|&d| d > 1).collect()
    }
}

pub(super) fn read_mat(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    bytes: &[u8],
) -> Result<RawTable> {
    let arrays = super::mat::arrays(&src.file, bytes)?;
    to_rows(src, opts, pole_pairs, &arrays, "variable")
}

pub(super) fn read_json(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    bytes: &[u8],
) -> Result<RawTable> {
    let arrays = super::json::arrays(&src.file, bytes)?;
    to_rows(src, opts, pole_pairs, &arrays, "member")
}

/// One mapped variable: the spec key, the column (name, unit factor) and the array.
struct Mapped<'a> {
    key: &'static str,
    col: &'a Column,
    arr: &'a NamedArray,
}

/// Every mapped array: the currents (id, iq or I, beta), the angle, the value quantities and
/// the inductance form's Psi.
struct Maps<'a> {
    cur: [Mapped<'a>; 2],
    theta: Option<Mapped<'a>>,
    quantities: Vec<Mapped<'a>>,
    extra: Option<Mapped<'a>>,
}

impl Maps<'_> {
    fn all(&self) -> Vec<&Mapped<'_>> {
        let mut all: Vec<&Mapped> = self.cur.iter().collect();
        all.extend(&self.theta);
        all.extend(self.quantities.iter());
        all.extend(&self.extra);
        all
    }
}

/// The rows of the mapped arrays, long form (one element per row) or gridded (axis vectors
/// and value arrays over them).
fn to_rows<'a>(
    src: &'a TableSource,
    opts: &'a IngestOptions,
    pole_pairs: u32,
    arrays: &'a [NamedArray],
    what: &str,
) -> Result<RawTable> {
    let file = &src.file;
    let maps = mapped(src, opts, arrays, what)?;
    distinct_and_finite(file, &maps, what)?;
    let c = &src.columns;
    let theta_factor = c.theta.as_ref().map_or(1.0, |t| t.to_si)
        * match c.theta_frame {
            AngleFrame::Electrical => 1.0,
            AngleFrame::Mechanical => pole_pairs as f64,
        };
    let angle = |x: f64| x * theta_factor + c.theta_offset;
    let n_long = maps.cur[0].arr.data.len();
    let rows = if maps.all().iter().all(|m| m.arr.data.len() == n_long) {
        long_rows(&maps, angle)
    } else {
        gridded_rows(file, opts, &maps, what, angle)?
    };
    if rows.is_empty() {
        return Err(Diagnostic::input(format!("the mapped {what}s are empty")).file(file));
    }
    let col = |m: &Mapped| ColRef {
        name: m.arr.name.clone(),
        index: 1,
    };
    Ok(RawTable {
        rows,
        id: col(&maps.cur[0]),
        iq: col(&maps.cur[1]),
        theta: maps.theta.as_ref().map(col),
        quantities: maps.quantities.iter().map(col).collect(),
        extra: maps.extra.as_ref().map(col),
    })
}

/// The array of every mapped column.
fn mapped<'a>(
    src: &'a TableSource,
    opts: &'a IngestOptions,
    arrays: &'a [NamedArray],
    what: &str,
) -> Result<Maps<'a>> {
    let names: Vec<&str> = arrays
        .iter()
        .filter(|a| !a.name.contains('\u{0}'))
        .map(|a| a.name.as_str())
        .collect();
    let get =
        |key: &'static str, col: &'a Column| lookup(&src.file, arrays, &names, key, col, what);
    let (k0, c0, k1, c1) = match &opts.currents {
        Currents::Dq { id, iq } => ("id", id, "iq", iq),
        Currents::Polar { i, beta, .. } => ("i", i, "beta", beta),
    };
    let cur = [get(k0, c0)?, get(k1, c1)?];
    let theta = match &src.columns.theta {
        Some(t) => Some(get("theta", t)?),
        None => None,
    };
    let (mut quantities, extra) = match &opts.values {
        Values::Flux { psi_d, psi_q } => (vec![get("psi_d", psi_d)?, get("psi_q", psi_q)?], None),
        Values::Inductance { ld, lq, psi_m } => (
            vec![get("ld", ld)?, get("lq", lq)?],
            Some(get("psi_m", psi_m)?),
        ),
    };
    if let Some(t) = &src.columns.torque {
        quantities.push(get("torque", t)?);
    }
    Ok(Maps {
        cur,
        theta,
        quantities,
        extra,
    })
}

/// Each array mapped once, every element finite.
fn distinct_and_finite(file: &std::path::Path, maps: &Maps, what: &str) -> Result<()> {
    let all = maps.all();
    for a in 0..all.len() {
        for b in a + 1..all.len() {
            if std::ptr::eq(all[a].arr, all[b].arr) {
                return Err(Diagnostic::input(format!(
                    "{what} `{}` is mapped twice (tables.columns.{} and tables.columns.{}); each \
                     quantity needs its own {what}",
                    all[a].arr.name, all[a].key, all[b].key
                ))
                .file(file)
                .field(format!("tables.columns.{}", all[b].key)));
            }
        }
    }
    for m in &all {
        if let Some(k) = m.arr.data.iter().position(|v| !v.is_finite()) {
            return Err(Diagnostic::input(format!(
                "{what} `{}` element {} is {}; expected finite numbers",
                m.arr.name,
                k + 1,
                m.arr.data[k]
            ))
            .file(file)
            .line(k + 1)
            .field(m.arr.name.clone()));
        }
    }
    Ok(())
}

/// Long form: element k of every array is one row, visited with theta varying fastest (the
/// dimension along which theta changes goes last).
fn long_rows(maps: &Maps, angle: impl Fn(f64) -> f64) -> Vec<Sample> {
    let [cur0, cur1] = &maps.cur;
    let order = visit_order(maps.theta.as_ref().map(|t| t.arr), cur0.arr.data.len());
    let si = |m: &Mapped, k: usize| m.arr.data[k] * m.col.to_si;
    order
        .iter()
        .enumerate()
        .map(|(r, &k)| {
            let mut vals = [0.0; 3];
            for (q, m) in maps.quantities.iter().enumerate() {
                vals[q] = si(m, k);
            }
            Sample {
                line: r + 1,
                point: None,
                id: si(cur0, k),
                iq: si(cur1, k),
                theta: maps.theta.as_ref().map_or(0.0, |t| angle(t.arr.data[k])),
                vals,
                extra: maps.extra.as_ref().map_or(0.0, |e| si(e, k)),
            }
        })
        .collect()
}

/// Gridded: the current (and angle) arrays are vectors, and every value array has their
/// lengths as its dimensions, in the order `tables.dims` gives or the lengths tell.
fn gridded_rows(
    file: &std::path::Path,
    opts: &IngestOptions,
    maps: &Maps,
    what: &str,
    angle: impl Fn(f64) -> f64,
) -> Result<Vec<Sample>> {
    let [cur0, cur1] = &maps.cur;
    let mut axes: Vec<(&str, &Mapped)> = vec![("id", cur0), ("iq", cur1)];
    if let Some(t) = &maps.theta {
        axes.push(("theta", t));
    }
    for (_, m) in &axes {
        if m.arr.long_dims().len() > 1 {
            return Err(Diagnostic::input(format!(
                "{what} `{}` has dimensions {:?} while the value {what}s have other sizes: \
                 give either every mapped {what} with the same number of elements (one per \
                 row), or the axes as vectors and the values as arrays over them",
                m.arr.name, m.arr.dims
            ))
            .file(file)
            .field(m.arr.name.clone()));
        }
    }
    let lens: Vec<usize> = axes.iter().map(|(_, m)| m.arr.data.len()).collect();
    let value_maps: Vec<&Mapped> = maps.quantities.iter().chain(maps.extra.iter()).collect();
    let mut perms: Vec<Vec<usize>> = Vec::new();
    for m in &value_maps {
        perms.push(value_dims(file, opts, &axes, &lens, m, what)?);
    }
    // The element of `m` at axis indices `idx`: its long dimensions in the order `perm`.
    let at = |m: &Mapped, perm: &[usize], idx: [usize; 3]| {
        let strides: Vec<usize> = m
            .arr
            .dims
            .iter()
            .zip(m.arr.strides())
            .filter(|(d, _)| **d > 1)
            .map(|(_, s)| s)
            .collect();
        let k: usize = perm.iter().zip(&strides).map(|(&k, s)| idx[k] * s).sum();
        m.arr.data[k] * m.col.to_si
    };
    let n2 = if maps.theta.is_some() { lens[2] } else { 1 };
    let mut rows = Vec::with_capacity(lens[0] * lens[1] * n2);
    for a in 0..lens[0] {
        for b in 0..lens[1] {
            for t in 0..n2 {
                let idx = [a, b, t];
                let mut vals = [0.0; 3];
                for (q, m) in maps.quantities.iter().enumerate() {
                    vals[q] = at(m, &perms[q], idx);
                }
                rows.push(Sample {
                    line: rows.len() + 1,
                    point: None,
                    id: cur0.arr.data[a] * cur0.col.to_si,
                    iq: cur1.arr.data[b] * cur1.col.to_si,
                    theta: maps.theta.as_ref().map_or(0.0, |th| angle(th.arr.data[t])),
                    vals,
                    extra: maps
                        .extra
                        .as_ref()
                        .map_or(0.0, |e| at(e, &perms[perms.len() - 1], idx)),
                });
            }
        }
    }
    Ok(rows)
}

/// The order of the value array `m`'s dimensions, as indices into `axes`: from
/// `tables.dims`, or matched by the axes' lengths.
fn value_dims(
    file: &std::path::Path,
    opts: &IngestOptions,
    axes: &[(&str, &Mapped)],
    lens: &[usize],
    m: &Mapped,
    what: &str,
) -> Result<Vec<usize>> {
    let ld = m.arr.long_dims();
    let Some(names) = &opts.dims else {
        return match_dims(&ld, lens).map_err(|why| {
            Diagnostic::input(format!(
                "{what} `{}` has dimensions {:?} and the axes have lengths {} ({}): {why}",
                m.arr.name,
                m.arr.dims,
                axes.iter()
                    .zip(lens)
                    .map(|((n, _), l)| format!("{n} {l}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                axes.iter()
                    .map(|(_, m)| format!("`{}`", m.arr.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
            .file(file)
            .field(m.arr.name.clone())
        });
    };
    let p: Vec<usize> = names
        .iter()
        .map(|n| axes.iter().position(|(a, _)| a == n).unwrap_or(0))
        .collect();
    let want: Vec<usize> = p.iter().map(|&k| lens[k]).filter(|&l| l > 1).collect();
    if want != ld {
        return Err(Diagnostic::input(format!(
            "{what} `{}` has dimensions {:?}, but tables.dims = {:?} with the \
             axes' lengths expects {:?}",
            m.arr.name,
            m.arr.dims,
            names,
            p.iter().map(|&k| lens[k]).collect::<Vec<_>>()
        ))
        .file(file)
        .field(m.arr.name.clone()));
    }
    Ok(p.into_iter().filter(|&k| lens[k] > 1).collect())
}

fn lookup<'a>(
    file: &std::path::Path,
    arrays: &'a [NamedArray],
    names: &[&str],
    key: &'static str,
    col: &'a Column,
    what: &str,
) -> Result<Mapped<'a>> {
    if let Some(a) = arrays.iter().find(|a| a.name == col.name) {
        return Ok(Mapped { key, col, arr: a });
    }
    let why = if let Some(a) = arrays
        .iter()
        .find(|a| a.name.split('\u{0}').next() == Some(col.name.as_str()))
    {
        format!(
            "{what} `{}` is {}; a flux map needs real numbers",
            col.name,
            a.name.split('\u{0}').nth(1).unwrap_or("not numeric")
        )
    } else {
        format!(
            "no {what} named `{}` (mapped at line {} of the spec); the file has: {}",
            col.name,
            col.spec_line,
            names.join(", ")
        )
    };
    Err(Diagnostic::input(why)
        .file(file)
        .field(format!("tables.columns.{key}")))
}

/// Element visiting order of the long form: storage order, or with the dimension along which
/// `theta` varies moved innermost.
fn visit_order(theta: Option<&NamedArray>, n: usize) -> Vec<usize> {
    let Some(th) = theta else {
        return (0..n).collect();
    };
    let strides = th.strides();
    let nd = th.dims.len();
    let varies = (0..nd).find(|&d| {
        th.dims[d] > 1 && th.data.len() > strides[d] && th.data[strides[d]] != th.data[0]
    });
    let Some(d) = varies else {
        return (0..n).collect();
    };
    // Iterate every other dimension in storage order (slowest first), `d` innermost.
    let mut others: Vec<usize> = (0..nd).filter(|&k| k != d).collect();
    others.sort_by_key(|&k| std::cmp::Reverse(strides[k]));
    let mut order = Vec::with_capacity(n);
    let mut idx = vec![0usize; nd];
    loop {
        for t in 0..th.dims[d] {
            idx[d] = t;
            order.push(idx.iter().zip(&strides).map(|(i, s)| i * s).sum());
        }
        idx[d] = 0;
        // Increment the other dimensions, the fastest-varying (last in `others`) first.
        let mut carry = true;
        for &k in others.iter().rev() {
            if !carry {
                break;
            }
            idx[k] += 1;
            if idx[k] < th.dims[k] {
                carry = false;
            } else {
                idx[k] = 0;
            }
        }
        if carry {
            break;
        }
    }
    order
}

/// Which axis each long dimension of a value array is, from the lengths alone.
fn match_dims(ld: &[usize], lens: &[usize]) -> std::result::Result<Vec<usize>, String> {
    let axes: Vec<usize> = (0..lens.len()).filter(|&k| lens[k] > 1).collect();
    if ld.len() != axes.len() {
        return Err(format!(
            "expected an array over the {} axes longer than 1",
            axes.len()
        ));
    }
    let mut perm = Vec::new();
    for &d in ld {
        let cands: Vec<usize> = axes
            .iter()
            .copied()
            .filter(|&k| lens[k] == d && !perm.contains(&k))
            .collect();
        match cands.as_slice() {
            [k] => perm.push(*k),
            [] => return Err(format!("no axis has length {d}")),
            _ => {
                return Err(
                    "two axes have the same length, so the dimension order is ambiguous: set \
                     tables.dims (e.g. [\"iq\", \"id\"] for MATLAB's meshgrid layout)"
                        .to_string(),
                )
            }
        }
    }
    Ok(perm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dims_are_matched_by_length() {
        assert_eq!(match_dims(&[4, 3], &[3, 4]), Ok(vec![1, 0]));
        assert!(match_dims(&[3, 3], &[3, 3]).is_err());
        assert!(match_dims(&[5], &[3, 4]).is_err());
    }

    #[test]
    fn theta_goes_innermost() {
        // 2 x 3 column-major, theta varies along dim 1 (stride 2).
        let th = NamedArray {
            name: "t".into(),
            dims: vec![2, 3],
            data: vec![0.0, 0.0, 1.0, 1.0, 2.0, 2.0],
            column_major: true,
        };
        assert_eq!(visit_order(Some(&th), 6), vec![0, 2, 4, 1, 3, 5]);
    }

    #[cfg(feature = "json")]
    #[test]
    fn json_shapes() {
        let f = std::path::Path::new("x.json");
        let a =
            super::super::json::arrays(f, br#"{"a": [[1, 2, 3], [4, 5, 6]], "b": 3, "c": "text"}"#)
                .unwrap();
        assert_eq!(a[0].dims, vec![2, 3]);
        assert_eq!(a[1].dims, vec![1]);
        assert!(a[2].name.contains('\u{0}'));
        assert!(super::super::json::arrays(f, b"[1, 2]").is_err());
        let deep = format!("{{\"a\": {}1{}}}", "[".repeat(100_000), "]".repeat(100_000));
        assert!(super::super::json::arrays(f, deep.as_bytes()).is_err());
    }
}
