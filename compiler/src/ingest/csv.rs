//! The CSV front end: one row per (operating point, rotor position), columns found by header
//! name from the spec's mapping, values converted to SI (A, Vs, Nm, electrical rad).

use super::grid::{ColRef, RawTable, Sample};
use crate::error::{Diagnostic, Result};
use crate::spec::{AngleFrame, Column, Currents, IngestOptions, TableSource, Values};

/// Read the CSV bytes of `src.file` into rows in SI units. The two current columns are those
/// of `opts.currents` ((id, iq), or (I, beta) for a polar table); the value columns those of
/// `opts.values` (psi_d, psi_q, or Ld, Lq and Psi in `extra`).
pub(super) fn read(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    bytes: &[u8],
) -> Result<RawTable> {
    let file = &src.file;
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(bytes);
    let header = rdr.headers().map_err(|e| csv_error(file, &e))?.clone();
    if header.iter().all(str::is_empty) {
        return Err(Diagnostic::input(
            "the table file is empty: expected a header line naming the columns, then one row \
             per operating point and rotor position",
        )
        .file(file)
        .line(1));
    }
    let names: Vec<&str> = header.iter().collect();
    let find = |col: &Column, key: &str| -> Result<ColRef> {
        find_column(
            file,
            &names,
            &col.name,
            &format!("tables.columns.{key}"),
            Some(col.spec_line),
        )
    };
    let c = &src.columns;
    let (id, iq, cur_cols) = match &opts.currents {
        Currents::Dq { id, iq } => (find(id, "id")?, find(iq, "iq")?, [id, iq]),
        Currents::Polar { i, beta, .. } => (find(i, "i")?, find(beta, "beta")?, [i, beta]),
    };
    let theta = match &c.theta {
        Some(t) => Some(find(t, "theta")?),
        None => None,
    };
    let (mut quantities, mut factors, extra, extra_factor) = match &opts.values {
        Values::Flux { psi_d, psi_q } => (
            vec![find(psi_d, "psi_d")?, find(psi_q, "psi_q")?],
            vec![psi_d.to_si, psi_q.to_si],
            None,
            0.0,
        ),
        Values::Inductance { ld, lq, psi_m } => (
            vec![find(ld, "ld")?, find(lq, "lq")?],
            vec![ld.to_si, lq.to_si],
            Some(find(psi_m, "psi_m")?),
            psi_m.to_si,
        ),
    };
    if let Some(t) = &c.torque {
        quantities.push(find(t, "torque")?);
        factors.push(t.to_si);
    }
    let point = match &src.point_column {
        Some(p) => Some(find_column(file, &names, p, "tables.point_column", None)?),
        None => None,
    };
    // Two keys that resolve to one column (possible when the header repeats a name under
    // another key's spelling) are refused here too.
    let mut used: Vec<(&str, &ColRef)> = vec![("current axis 1", &id), ("current axis 2", &iq)];
    if let Some(t) = &theta {
        used.push(("theta", t));
    }
    for (k, q) in quantities.iter().enumerate() {
        used.push((["value 1", "value 2", "torque"][k.min(2)], q));
    }
    for a in 0..used.len() {
        for b in a + 1..used.len() {
            if used[a].1.index == used[b].1.index {
                return Err(Diagnostic::input(format!(
                    "column {} (\"{}\") is mapped twice ({} and {}); each quantity needs its own \
                     column",
                    used[a].1.index, used[a].1.name, used[a].0, used[b].0
                ))
                .file(file)
                .at(1, used[b].1.index)
                .field(used[b].1.name.clone()));
            }
        }
    }
    let (id_factor, iq_factor) = (cur_cols[0].to_si, cur_cols[1].to_si);
    let theta_factor = c.theta.as_ref().map_or(1.0, |t| t.to_si)
        * match c.theta_frame {
            AngleFrame::Electrical => 1.0,
            AngleFrame::Mechanical => pole_pairs as f64,
        };

    let mut rows = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(csv_error(file, &e)),
        }
        let line = record
            .position()
            .map_or(rows.len() + 2, |p| p.line() as usize);
        let value = |col: &ColRef| -> Result<f64> {
            parse_value(file, line, col, record.get(col.index - 1))
        };
        let mut vals = [0.0; 3];
        for (k, q) in quantities.iter().enumerate() {
            vals[k] = value(q)? * factors[k];
        }
        rows.push(Sample {
            line,
            point: point
                .as_ref()
                .map(|p| record.get(p.index - 1).unwrap_or("").to_string()),
            id: value(&id)? * id_factor,
            iq: value(&iq)? * iq_factor,
            theta: match &theta {
                Some(t) => value(t)? * theta_factor + c.theta_offset,
                None => 0.0,
            },
            vals,
            extra: match &extra {
                Some(e) => value(e)? * extra_factor,
                None => 0.0,
            },
        });
    }
    if rows.is_empty() {
        return Err(Diagnostic::input(
            "the table file has a header but no data rows: expected one row per operating point \
             and rotor position",
        )
        .file(file)
        .line(1));
    }
    Ok(RawTable {
        rows,
        id,
        iq,
        theta,
        quantities,
        extra,
    })
}

fn find_column(
    file: &std::path::Path,
    names: &[&str],
    name: &str,
    key: &str,
    spec_line: Option<usize>,
) -> Result<ColRef> {
    let hits: Vec<usize> = (0..names.len()).filter(|&i| names[i] == name).collect();
    let mapped = spec_line.map_or(String::new(), |l| {
        format!(" (mapped at line {l} of the spec)")
    });
    match hits.as_slice() {
        [i] => Ok(ColRef {
            name: name.to_string(),
            index: i + 1,
        }),
        [] => Err(Diagnostic::input(format!(
            "column \"{name}\"{mapped} is not in the header; the header has: {}",
            names.join(", ")
        ))
        .file(file)
        .line(1)
        .field(key)),
        [first, second, ..] => Err(Diagnostic::input(format!(
            "column \"{name}\"{mapped} appears more than once in the header (columns {} and {}); \
             the mapping is ambiguous",
            first + 1,
            second + 1
        ))
        .file(file)
        .at(1, second + 1)
        .field(key)),
    }
}

fn parse_value(
    file: &std::path::Path,
    line: usize,
    col: &ColRef,
    text: Option<&str>,
) -> Result<f64> {
    let err = |msg: String| {
        Err(Diagnostic::input(msg)
            .file(file)
            .at(line, col.index)
            .field(col.name.clone()))
    };
    let Some(text) = text else {
        return err("missing value".to_string());
    };
    if text.is_empty() {
        return err("empty value; expected a finite number".to_string());
    }
    match text.parse::<f64>() {
        Ok(v) if v.is_nan() => err(format!("value \"{text}\" is NaN; expected a finite number")),
        Ok(v) if v.is_infinite() => err(format!(
            "value \"{text}\" is infinite; expected a finite number"
        )),
        Ok(v) => Ok(v),
        Err(_) => err(format!(
            "cannot read \"{text}\" as a number; expected a finite decimal number"
        )),
    }
}

fn csv_error(file: &std::path::Path, e: &csv::Error) -> Diagnostic {
    let d = match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => Diagnostic::input(format!(
            "this row has {len} fields but the header has {expected_len}"
        )),
        csv::ErrorKind::Utf8 { err, .. } => {
            Diagnostic::input(format!("field {} is not valid UTF-8 text", err.field() + 1))
        }
        csv::ErrorKind::Io(io) => Diagnostic::input(format!("cannot read the table file: {io}")),
        _ => Diagnostic::input(format!("cannot read the table file as CSV: {e}")),
    };
    let d = d.file(file);
    match e.position() {
        Some(p) => d.line(p.line() as usize),
        None => d,
    }
}
