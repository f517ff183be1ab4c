//! The text of a FEMAG result file (`.BATCH`, `.BCH`) into its runs, before any transform.
//!
//! Owns: the line scan (machine data, the run's title, the `Results for ...` sections, the
//! per-position tables of each winding and of the torque) and the grouping of tables into
//! operating points. The summary tables ("Function: ..." blocks) are `summary.rs`'s. Must
//! not: transform to dq or decide what a table means physically (that is `mod.rs`).

use super::summary::{self, Summary};
use crate::error::{Diagnostic, Result};
use crate::ingest::grid::g;

/// The kind of run: how the file's sections name the operating points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunKind {
    /// "Fast Psid-Psiq-Identification": a section per id (`Results for Id [A]: <id>`); its
    /// n-th tables are the n-th iq.
    PsidPsiq,
    /// "Fast LD-LQ-Identification": a section per current angle beta (`Results for Angle
    /// I-Up [Degree]: <beta>`); its n-th tables are the n-th current amplitude.
    Ldq,
}

impl RunKind {
    /// The `Results for ...` label of its sections.
    pub fn label(self) -> &'static str {
        match self {
            RunKind::PsidPsiq => "Results for Id [A]",
            RunKind::Ldq => "Results for Angle I-Up [Degree]",
        }
    }
    fn of(label: &str) -> Option<RunKind> {
        if label.starts_with("Results for Id") {
            Some(RunKind::PsidPsiq)
        } else if label.starts_with("Results for Angle I-Up") {
            Some(RunKind::Ldq)
        } else {
            None
        }
    }
}

/// One operating point as the file gives it, per rotor position (mechanical deg).
#[derive(Clone, Debug, PartialEq)]
pub struct FemagPoint {
    /// 1-based line of each position's row in the winding-1 table.
    pub lines: Vec<usize>,
    /// 1-based line of each position's row in the windings 2 and 3 and the torque tables.
    pub other_lines: Vec<[usize; 3]>,
    pub theta_mech_deg: Vec<f64>,
    /// Phase currents a, b, c (A) per position.
    pub currents: Vec<[f64; 3]>,
    /// Phase flux linkages a, b, c (Vs) per position.
    pub flux: Vec<[f64; 3]>,
    /// Torque (Nm) per position.
    pub torque: Vec<f64>,
    /// The value on its section's `Results for` line (id in A of a psid-q run, beta in deg of
    /// an ldq run) and that line; `None` for the run before the first section (no load).
    pub section: Option<(f64, usize)>,
}

/// What a FEMAG result file holds, before the dq transform.
#[derive(Clone, Debug, PartialEq)]
pub struct FemagRun {
    pub pole_pairs: Option<u32>,
    /// The run's title line (`***** Fast LD-LQ-Identification ***`), without the stars.
    pub title: Option<String>,
    /// The kind its sections say, `None` when it has none pmsmc knows.
    pub kind: Option<RunKind>,
    pub points: Vec<FemagPoint>,
    /// Every distinct `Results for ...` label with the line it first appears on.
    pub labels: Vec<(String, usize)>,
    /// The armature length, mm (the summary tables are per mm).
    pub length_mm: Option<f64>,
    /// The psi and torque tables over the operating points ("Function: ..."), if any.
    pub summary: Option<Summary>,
}

/// A section of the file: its `Results for` value and line, the flux tables of windings 1
/// to 3, and the torque tables.
struct Section {
    value: Option<(f64, usize)>,
    label: String,
    flux: [Vec<NumTable>; 3],
    torque: Vec<NumTable>,
}

/// A table of numeric rows (first token an integer index).
pub(super) struct NumTable {
    pub lines: Vec<usize>,
    pub rows: Vec<Vec<f64>>,
}

fn numbers(line: &str) -> Option<Vec<f64>> {
    let toks: Vec<&str> = line.split_whitespace().collect();
    if toks.is_empty() || toks[0].parse::<u64>().is_err() {
        return None;
    }
    toks.iter().map(|t| t.parse::<f64>().ok()).collect()
}

pub(super) fn err(file: &std::path::Path, line: usize, msg: String) -> Diagnostic {
    Diagnostic::input(msg).file(file).line(line)
}

/// Parse the text of a FEMAG result file. Never panics; every problem names its line.
pub fn parse(file: &std::path::Path, text: &str) -> Result<FemagRun> {
    let lines: Vec<&str> = text.lines().collect();
    let mut scan = Scan {
        file,
        pole_pairs: None,
        title: None,
        length_mm: None,
        sections: vec![Section::new(None, String::new())],
        labels: Vec::new(),
        kind: None,
        current: 0,
        key: None,
        summary: None,
    };
    let mut i = 0;
    while i < lines.len() {
        let (ln, t) = (i + 1, lines[i].trim());
        if let Some(next) = scan.line(&lines, i, ln, t)? {
            i = next;
            continue;
        }
        i += 1;
    }
    let mut points = Vec::new();
    for section in scan.sections {
        section_points(file, section, &mut points)?;
    }
    Ok(FemagRun {
        pole_pairs: scan.pole_pairs,
        title: scan.title,
        kind: scan.kind,
        points,
        labels: scan.labels,
        length_mm: scan.length_mm,
        summary: scan.summary,
    })
}

impl Section {
    fn new(value: Option<(f64, usize)>, label: String) -> Section {
        Section {
            value,
            label,
            flux: [Vec::new(), Vec::new(), Vec::new()],
            torque: Vec::new(),
        }
    }
}

/// The state of reading a file line by line.
struct Scan<'a> {
    file: &'a std::path::Path,
    pole_pairs: Option<u32>,
    title: Option<String>,
    length_mm: Option<f64>,
    /// A file lists the flux tables of every section first and the torque tables later, each
    /// under its own `Results for ...` line: sections are matched by that line's text.
    sections: Vec<Section>,
    labels: Vec<(String, usize)>,
    kind: Option<RunKind>,
    current: usize,
    /// The winding key of the flux block being read, and its line.
    key: Option<(usize, usize)>,
    summary: Option<Summary>,
}

/// The number at the end of `t` (after its last whitespace or colon).
fn last_number(t: &str) -> Option<f64> {
    t.rsplit(|c: char| c.is_whitespace() || c == ':')
        .find(|s| !s.is_empty())
        .and_then(|x| x.parse::<f64>().ok())
}

impl Scan<'_> {
    /// One line at index `i`: `Some(index)` when a table was read up to that index.
    fn line(&mut self, lines: &[&str], i: usize, ln: usize, t: &str) -> Result<Option<usize>> {
        if self.pole_pairs.is_none() && t.starts_with("Number of Pole pairs") {
            self.pole_pairs_line(t, ln)?;
        } else if self.title.is_none() && t.starts_with("*****") && t.len() > 10 {
            let name = t.trim_matches(|c: char| c == '*' || c.is_whitespace());
            if !name.is_empty() {
                self.title = Some(name.to_string());
            }
        } else if self.length_mm.is_none()
            && (t.starts_with("Armature Length [mm]") || t.starts_with("Effect. armature length"))
        {
            self.length_mm = last_number(t).filter(|&v| v.is_finite() && v > 0.0);
        } else if t.starts_with("Results for") {
            self.section_line(t, ln);
        } else if t.starts_with("Flux-Area") && t.contains("Key:") {
            self.winding_line(t, ln)?;
        } else if t.starts_with("F-Path") {
            return self.table(lines, i);
        } else if t.starts_with("Function:") && self.summary.is_none() {
            if let Some((s, next)) = summary::read(self.file, lines, i)? {
                self.summary = Some(s);
                return Ok(Some(next));
            }
        }
        Ok(None)
    }

    /// `Number of Pole pairs ... p`.
    fn pole_pairs_line(&mut self, t: &str, ln: usize) -> Result<()> {
        if let Some(v) = last_number(t) {
            if v.fract() != 0.0 || !(1.0..=1000.0).contains(&v) {
                return Err(err(
                    self.file,
                    ln,
                    format!("pole pairs {} is not an integer from 1 to 1000", g(v)),
                ));
            }
            self.pole_pairs = Some(v as u32);
        }
        Ok(())
    }

    /// `Results for <what>: <value>`: a section of the run when `<what>` is a run kind's
    /// label (a new one the first time its text is seen); every label is remembered.
    fn section_line(&mut self, t: &str, ln: usize) {
        let (what, value) = match t.rsplit_once(':') {
            Some((w, v)) => (w.trim(), v.trim()),
            None => (t, ""),
        };
        let what: String = what.split_whitespace().collect::<Vec<_>>().join(" ");
        if !self.labels.iter().any(|(l, _)| *l == what) {
            self.labels.push((what.clone(), ln));
        }
        let Some(kind) = RunKind::of(&what) else {
            return;
        };
        // A run has one kind; the first decides (a later label of the other kind starts no
        // section).
        if *self.kind.get_or_insert(kind) != kind {
            return;
        }
        let text = format!("{what}: {value}");
        self.current = match self.sections.iter().position(|s| s.label == text) {
            Some(k) => k,
            None => {
                let v = value.parse::<f64>().ok().filter(|v| v.is_finite());
                self.sections.push(Section::new(v.map(|v| (v, ln)), text));
                self.sections.len() - 1
            }
        };
    }

    /// `Flux-Area k : Winding Key: n`: windings 1 to 3.
    fn winding_line(&mut self, t: &str, ln: usize) -> Result<()> {
        let k = t
            .rsplit("Key:")
            .next()
            .and_then(|x| x.split_whitespace().next())
            .and_then(|x| x.parse::<usize>().ok());
        match k {
            Some(k @ 1..=3) => {
                self.key = Some((k, ln));
                Ok(())
            }
            Some(k) => Err(err(
                self.file,
                ln,
                format!("winding key {k}: pmsmc reads three-phase files with windings 1, 2 and 3"),
            )),
            None => Err(err(
                self.file,
                ln,
                "cannot read the winding key of this flux block".into(),
            )),
        }
    }

    /// An `F-Path` header at line index `i`: a flux or torque table is read into the current
    /// section; `Some(index after it)`, or `None` for another table.
    fn table(&mut self, lines: &[&str], i: usize) -> Result<Option<usize>> {
        let file = self.file;
        let ln = i + 1;
        let header: Vec<&str> = lines[i].split_whitespace().collect();
        let flux = header.contains(&"Flux_k");
        let torque = header.last() == Some(&"Torque") && header.contains(&"Angle");
        if !flux && !torque {
            return Ok(None);
        }
        let (tab, next) = num_table(file, lines, i)?;
        if tab.rows.is_empty() {
            return Err(err(file, ln, "a table header with no rows below it".into()));
        }
        let need = if flux { 6 } else { 7 };
        if let Some(r) = tab.rows.iter().position(|r| r.len() < need) {
            return Err(err(
                file,
                tab.lines[r],
                format!(
                    "this row has {} fields, the table's header needs {need}",
                    tab.rows[r].len()
                ),
            ));
        }
        let Some(sec) = self.sections.get_mut(self.current) else {
            return Err(Diagnostic::internal("femag: no section").file(file));
        };
        if flux {
            let Some((k, _)) = self.key.take() else {
                return Err(err(
                    file,
                    ln,
                    "a flux table without a `Flux-Area k : Winding Key:` line before it".into(),
                ));
            };
            sec.flux[k - 1].push(tab);
        } else {
            sec.torque.push(tab);
        }
        Ok(Some(next))
    }
}

/// The numeric rows below the header at line index `i` (its unit line skipped), and the index
/// of the first line after them.
fn num_table(file: &std::path::Path, lines: &[&str], i: usize) -> Result<(NumTable, usize)> {
    let mut j = i + 1;
    if j < lines.len() && numbers(lines[j]).is_none() {
        j += 1;
    }
    let mut tab = NumTable {
        lines: Vec::new(),
        rows: Vec::new(),
    };
    while j < lines.len() {
        match numbers(lines[j]) {
            Some(v) => {
                tab.lines.push(j + 1);
                tab.rows.push(v);
            }
            None => {
                // A row that starts with an index but does not parse is an error.
                let first = lines[j].split_whitespace().next().unwrap_or("");
                if first.parse::<u64>().is_ok() {
                    return Err(err(
                        file,
                        j + 1,
                        format!(
                            "cannot read this table row as numbers: \"{}\"",
                            lines[j].trim()
                        ),
                    ));
                }
                break;
            }
        }
        j += 1;
    }
    Ok((tab, j))
}

/// The operating points of one section: the n-th table of each winding and the n-th torque
/// table are point n.
fn section_points(
    file: &std::path::Path,
    sec: Section,
    points: &mut Vec<FemagPoint>,
) -> Result<()> {
    let n = sec.torque.len();
    if sec.flux.iter().all(Vec::is_empty) && n == 0 {
        return Ok(());
    }
    let start = sec.value.map_or(1, |v| v.1);
    for (k, f) in sec.flux.iter().enumerate() {
        if f.len() != n {
            return Err(err(
                file,
                start,
                format!(
                    "this section has {} flux tables of winding {} but {n} torque tables; \
                     each operating point needs a flux table per phase and a torque table",
                    f.len(),
                    k + 1
                ),
            ));
        }
    }
    for p in 0..n {
        let mut pt = point(
            file,
            [&sec.flux[0][p], &sec.flux[1][p], &sec.flux[2][p]],
            &sec.torque[p],
        )?;
        pt.section = sec.value;
        points.push(pt);
    }
    Ok(())
}

/// One operating point from its winding tables and torque table, which must share their
/// positions.
fn point(file: &std::path::Path, w: [&NumTable; 3], tt: &NumTable) -> Result<FemagPoint> {
    let [ta, tb, tc] = w;
    let m = ta.rows.len();
    for (tab, what) in [(tb, "winding 2"), (tc, "winding 3"), (tt, "the torque")] {
        if tab.rows.len() != m {
            return Err(err(
                file,
                tab.lines[0],
                format!(
                    "{what} table has {} positions, winding 1's (line {}) has {m}",
                    tab.rows.len(),
                    ta.lines[0]
                ),
            ));
        }
    }
    let mut pt = FemagPoint {
        lines: ta.lines.clone(),
        other_lines: Vec::with_capacity(m),
        theta_mech_deg: Vec::with_capacity(m),
        currents: Vec::with_capacity(m),
        flux: Vec::with_capacity(m),
        torque: Vec::with_capacity(m),
        section: None,
    };
    for r in 0..m {
        let (a, b, c, t) = (&ta.rows[r], &tb.rows[r], &tc.rows[r], &tt.rows[r]);
        let displ = a[1];
        for (other, line) in [
            (b[1], tb.lines[r]),
            (c[1], tc.lines[r]),
            (t[1], tt.lines[r]),
        ] {
            if (other - displ).abs() > 1e-6 * displ.abs().max(1.0) {
                return Err(err(
                    file,
                    line,
                    format!(
                        "position {} deg differs from winding 1's {} deg (line {}): \
                         the tables of one operating point must share their positions",
                        g(other),
                        g(displ),
                        ta.lines[r]
                    ),
                ));
            }
        }
        let vals = [a[1], a[2], a[5], b[2], b[5], c[2], c[5], t[t.len() - 1]];
        if let Some(k) = vals.iter().position(|v| !v.is_finite()) {
            return Err(err(
                file,
                ta.lines[r],
                format!("value {} is not finite", vals[k]),
            ));
        }
        pt.theta_mech_deg.push(displ);
        pt.other_lines.push([tb.lines[r], tc.lines[r], tt.lines[r]]);
        pt.currents.push([a[5], b[5], c[5]]);
        pt.flux.push([a[2], b[2], c[2]]);
        pt.torque.push(t[t.len() - 1]);
    }
    Ok(pt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        let f = std::path::Path::new("x.BATCH");
        for text in [
            "F-Path Displ. Flux_k\n1 2\n",
            "Flux-Area k : Winding Key: 9\n",
            "Results for Id\nF-Path Angle Torque\n1 0 0 0 0 0 x\n",
        ] {
            assert!(parse(f, text).is_err(), "{text:?}");
        }
    }

    #[test]
    fn sections_of_both_kinds_are_named() {
        let f = std::path::Path::new("x.BATCH");
        let run = parse(
            f,
            "***** Fast LD-LQ-Identification ***\n Results for Angle I-Up [Degree]:  -10.000\n",
        )
        .unwrap();
        assert_eq!(run.title.as_deref(), Some("Fast LD-LQ-Identification"));
        assert_eq!(run.kind, Some(RunKind::Ldq));
        assert_eq!(run.labels[0].0, "Results for Angle I-Up [Degree]");
    }
}
