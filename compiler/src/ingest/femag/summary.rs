//! The psi and torque tables over the operating points that FEMAG prints after a run
//! ("Function: PSID-Psiq-Identification", "Function: Ld-Lq-Identification RMS-values"):
//! flux linkages and torque per mm of armature length, one row per operating point.
//!
//! Owns: reading those tables into SI per operating point (peak currents and flux linkages,
//! the whole machine's torque). Must not: decide what they are used for (`mod.rs` checks the
//! per-position tables against them, or builds a map from them when the file has no
//! per-position tables).

use super::parse::err;
use crate::error::Result;

/// One operating point of a summary table: currents in A and values per mm, as printed.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    pub line: usize,
    /// id, iq as printed (peak for a psid-q table, RMS for an ldq one), A.
    pub id: f64,
    pub iq: f64,
    /// The current amplitude and angle beta (deg, FEMAG's convention) as printed.
    pub i: f64,
    pub beta_deg: f64,
    /// psi_d, psi_q in Vs/mm and the torque in Nm/mm, as printed.
    pub psi_d: f64,
    pub psi_q: f64,
    pub torque: f64,
}

/// A summary table: which one, its line, whether its values are RMS, and its rows.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// The `Function:` line's text.
    pub function: String,
    pub line: usize,
    /// Currents and flux linkages are RMS values (the ldq table); peak otherwise.
    pub rms: bool,
    pub rows: Vec<SummaryRow>,
}

impl Summary {
    /// A row in SI for a machine of armature length `len_mm`: (id, iq) peak A, (psi_d,
    /// psi_q) peak Vs, torque Nm.
    pub fn si(&self, r: &SummaryRow, len_mm: f64) -> ([f64; 2], [f64; 3]) {
        let k = if self.rms {
            std::f64::consts::SQRT_2
        } else {
            1.0
        };
        (
            [r.id * k, r.iq * k],
            [
                r.psi_d * k * len_mm,
                r.psi_q * k * len_mm,
                r.torque * len_mm,
            ],
        )
    }
}

/// Plain numbers of a line (no index column), or `None`.
fn floats(line: &str) -> Option<Vec<f64>> {
    let v: Option<Vec<f64>> = line
        .split_whitespace()
        .map(|t| t.parse::<f64>().ok())
        .collect();
    v.filter(|v| !v.is_empty())
}

/// The summary table starting at the `Function:` line index `i`, and the index after it;
/// `None` for a `Function:` block that is not a psi and torque table pmsmc knows.
pub(super) fn read(
    file: &std::path::Path,
    lines: &[&str],
    i: usize,
) -> Result<Option<(Summary, usize)>> {
    let function = lines[i].trim().to_string();
    let ldq = function.contains("Ld-Lq-Identification") && function.contains("RMS");
    let psidq = function.contains("PSID-Psiq-Identification") && !function.contains("Ld-Lq");
    if !ldq && !psidq {
        return Ok(None);
    }
    // The header: the first line within a few that names Psi_d, Psi_q and a torque.
    let Some(h) = (i + 1..(i + 8).min(lines.len())).find(|&j| {
        let t = lines[j];
        t.contains("Psi_d") && t.contains("Psi_q") && t.contains("Torque")
    }) else {
        return Ok(None);
    };
    // ldq: Wdg.-Curr, Angle Beta, Ld, Lq, Psi_magn, Psi_d, Psi_q, Torque (8 numbers);
    // psid-q: Id, Iq, Angle Beta, Psi_d, Psi_q, Torque FE, Torque Sim (7 numbers).
    let want = if ldq { 8 } else { 7 };
    let mut rows = Vec::new();
    let mut j = h + 1;
    while j < lines.len() {
        let t = lines[j].trim();
        if t.is_empty() || t.starts_with('[') && rows.is_empty() {
            j += 1;
            continue;
        }
        let Some(v) = floats(t) else {
            if rows.is_empty() && j == h + 1 {
                j += 1; // the unit line
                continue;
            }
            break;
        };
        if v.len() != want {
            return Err(err(
                file,
                j + 1,
                format!(
                    "this row of the table under \"{function}\" (line {}) has {} numbers, its \
                     header needs {want}",
                    i + 1,
                    v.len()
                ),
            ));
        }
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            return Err(err(file, j + 1, format!("value {x} is not finite")));
        }
        let row = if ldq {
            let (cur, beta) = (v[0], v[1]);
            let b = beta.to_radians();
            SummaryRow {
                line: j + 1,
                id: cur * b.sin(),
                iq: cur * b.cos(),
                i: cur,
                beta_deg: beta,
                psi_d: v[5],
                psi_q: v[6],
                torque: v[7],
            }
        } else {
            SummaryRow {
                line: j + 1,
                id: v[0],
                iq: v[1],
                i: v[0].hypot(v[1]),
                beta_deg: v[2],
                psi_d: v[3],
                psi_q: v[4],
                torque: v[5],
            }
        };
        rows.push(row);
        j += 1;
    }
    if rows.is_empty() {
        return Ok(None);
    }
    Ok(Some((
        Summary {
            function,
            line: i + 1,
            rms: ldq,
            rows,
        },
        j,
    )))
}
