//! `[tables]` and `[tables.columns]`: the table file, its format and grid tolerances, how the
//! currents and the values are given (and mapped to the file's columns, with their units),
//! and the consistency checks' settings the front ends take.

use super::load::{list, Cx};
use super::raw::*;
use super::*;
use crate::error::Result;
use std::f64::consts::PI;

/// Units accepted per quantity, with the factor to SI.
const CURRENT_UNITS: &[(&str, f64)] = &[("A", 1.0), ("mA", 1e-3), ("kA", 1e3)];
const FLUX_UNITS: &[(&str, f64)] = &[("Vs", 1.0), ("mVs", 1e-3), ("Wb", 1.0), ("mWb", 1e-3)];
const TORQUE_UNITS: &[(&str, f64)] = &[("Nm", 1.0), ("kNm", 1e3)];
const ANGLE_UNITS: &[(&str, f64)] = &[("deg", PI / 180.0), ("rad", 1.0)];
const INDUCTANCE_UNITS: &[(&str, f64)] = &[("H", 1.0), ("mH", 1e-3), ("uH", 1e-6)];

/// The column keys of `[tables.columns]`, in the order a name mapped twice is reported.
const COLUMN_KEYS: [&str; 11] = [
    "id", "iq", "i", "beta", "theta", "psi_d", "psi_q", "ld", "lq", "psi_m", "torque",
];

impl Cx<'_> {
    /// `[tables]`: the source of the flux map and the front ends' options (the grid check is
    /// `[ranges]`'s and set by the caller).
    pub(super) fn tables(&self, t: &RawTables) -> Result<(TableSource, IngestOptions)> {
        let format = self.choice(
            t.format.as_ref(),
            "tables.format",
            &[
                ("csv", TableFormat::Csv),
                ("femag", TableFormat::Femag),
                ("mat", TableFormat::Mat),
                ("json", TableFormat::Json),
            ],
            TableFormat::Csv,
        )?;
        let file = self.table_file(&t.file)?;
        let point_column = match &t.point_column {
            Some(p) if p.is_empty() => {
                return Err(self.err(
                    "tables.point_column",
                    "expected a non-empty column name (or remove the key)",
                ))
            }
            p => p.clone(),
        };
        let snap_current = self.opt_num(
            t.snap_tolerance_a,
            DEFAULT_SNAP_A,
            "tables.snap_tolerance_a",
            |x| x > 0.0,
            "a current tolerance > 0 A",
        )?;
        let snap_deg = self.opt_num(
            t.snap_tolerance_deg,
            DEFAULT_SNAP_DEG,
            "tables.snap_tolerance_deg",
            |x| x > 0.0 && x < 90.0,
            "an angle tolerance > 0 and < 90 deg",
        )?;
        let duplicates = self.choice(
            t.duplicates.as_ref(),
            "tables.duplicates",
            &[
                ("first", DuplicateRule::First),
                ("last", DuplicateRule::Last),
                ("mean", DuplicateRule::Mean),
                ("agreeing", DuplicateRule::Agreeing),
                ("error", DuplicateRule::Error),
            ],
            if format == TableFormat::Femag {
                DuplicateRule::Agreeing
            } else {
                DuplicateRule::Error
            },
        )?;
        let periodicity_tolerance = self.opt_num(
            t.periodicity_tolerance,
            DEFAULT_PERIODICITY_TOLERANCE,
            "tables.periodicity_tolerance",
            |x| (0.0..=1.0).contains(&x),
            "a fraction of the table's max |value| from 0 to 1",
        )?;
        let (columns, currents, values) = self.columns(t, format)?;
        let polar = self.polar(t, format, &currents)?;
        let mut options =
            self.ingest_options(t, format, currents, values, columns.theta.is_some())?;
        options.polar = polar;
        options.positions = self.choice(
            t.positions.as_ref(),
            "tables.positions",
            &[
                ("drop-partial", Positions::DropPartial),
                ("strict", Positions::Strict),
            ],
            Positions::DropPartial,
        )?;
        let source = TableSource {
            file,
            format,
            point_column,
            columns,
            snap_current,
            snap_angle: snap_deg.to_radians(),
            duplicates,
            periodicity_tolerance,
        };
        Ok((source, options))
    }

    /// `tables.file`, resolved against the spec's folder; it must be a file.
    fn table_file(&self, name: &str) -> Result<PathBuf> {
        if name.trim().is_empty() {
            return Err(self.err("tables.file", "expected the path of the table file"));
        }
        let base = match self.path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let file = base.join(name);
        if !file.exists() {
            return Err(self.err(
                "tables.file",
                format!(
                    "table file not found: {} (a relative path is relative to the spec's folder)",
                    file.display()
                ),
            ));
        }
        if !file.is_file() {
            return Err(self.err("tables.file", format!("{} is not a file", file.display())));
        }
        Ok(file)
    }

    /// The checks' settings of `[tables]`: torque tolerance, flux range, repair, dims.
    fn ingest_options(
        &self,
        t: &RawTables,
        format: TableFormat,
        currents: Currents,
        values: Values,
        with_theta: bool,
    ) -> Result<IngestOptions> {
        let torque_tolerance_pct = self.opt_num(
            t.torque_tolerance_pct,
            DEFAULT_TORQUE_TOLERANCE_PCT,
            "tables.torque_tolerance_pct",
            |x| x > 0.0,
            "a tolerance > 0 % (the mean torque against 1.5 p (psi_d iq - psi_q id))",
        )?;
        let flux_range_vs = match &t.flux_range_vs {
            Some(v) => {
                let r = self.range(v, "tables.flux_range_vs", "Vs")?;
                if r.lo <= 0.0 {
                    return Err(self.err(
                        "tables.flux_range_vs",
                        format!("expected 0 < lo < hi Vs, got lo = {}", r.lo),
                    ));
                }
                r
            }
            None => DEFAULT_FLUX_RANGE_VS,
        };
        let repair = self.choice(
            t.repair.as_ref(),
            "tables.repair",
            &[
                ("none", Repair::None),
                ("smooth", Repair::Smooth),
                ("monotone", Repair::Monotone),
            ],
            Repair::None,
        )?;
        let dims = match &t.dims {
            Some(d) => Some(self.dims(d, format, with_theta)?),
            None => None,
        };
        Ok(IngestOptions {
            currents,
            values,
            repair,
            torque_tolerance_pct,
            flux_range_vs,
            dims,
            grid_check: GridCheck::Error,
            polar: Polar::default(),
            positions: Positions::DropPartial,
        })
    }

    /// `tables.dims`: the storage order of gridded .mat/JSON arrays, each dimension once.
    fn dims(&self, d: &[String], format: TableFormat, with_theta: bool) -> Result<Vec<String>> {
        if !matches!(format, TableFormat::Mat | TableFormat::Json) {
            return Err(self.err(
                "tables.dims",
                "`dims` orders the dimensions of gridded arrays; it applies to format = \
                 \"mat\" or \"json\" only: remove it",
            ));
        }
        let mut names: Vec<String> = Vec::new();
        for (k, n) in d.iter().enumerate() {
            let at = format!("tables.dims[{k}]");
            if !["id", "iq", "theta"].contains(&n.as_str()) {
                return Err(self.err(
                    &at,
                    format!("unknown dimension \"{n}\"; expected \"id\", \"iq\" and (for a 3-D map) \"theta\""),
                ));
            }
            if names.contains(n) {
                return Err(self.err(&at, format!("\"{n}\" is listed twice")));
            }
            names.push(n.clone());
        }
        let want = if with_theta { 3 } else { 2 };
        if names.len() != want {
            return Err(self.err(
                "tables.dims",
                format!(
                    "expected {want} dimensions ({}), got {}",
                    if want == 3 {
                        "id, iq and theta in storage order"
                    } else {
                        "id and iq in storage order"
                    },
                    names.len()
                ),
            ));
        }
        Ok(names)
    }

    /// `[tables.columns]` (with `tables.form`, `tables.beta` and `tables.resample`): the legacy
    /// [`Columns`] view and the front ends' [`Currents`] and [`Values`].
    fn columns(&self, t: &RawTables, format: TableFormat) -> Result<(Columns, Currents, Values)> {
        if format == TableFormat::Femag {
            return self.femag_columns(t);
        }
        let Some(cols) = &t.columns else {
            return Err(self.err_at(
                "tables.file",
                "tables.columns",
                "missing [tables.columns]: map the quantities to the file's columns, e.g. \
                 id = { name = \"id_A\", unit = \"A\" } (see docs/spec.md)",
            ));
        };
        self.mapped_once(cols, t.point_column.as_deref())?;
        let (legacy_id, legacy_iq, currents) = if cols.i.is_some() || cols.beta.is_some() {
            self.polar_currents(cols)?
        } else {
            self.dq_currents(cols)?
        };
        let (legacy_d, legacy_q, values) = self.values(t, cols)?;
        let torque = match &cols.torque {
            Some(c) => Some(self.column(c, "torque", TORQUE_UNITS, "a torque")?),
            None => None,
        };
        let (theta, theta_frame, theta_offset) = match &cols.theta {
            Some(th) => self.theta(th)?,
            None => (None, AngleFrame::Electrical, 0.0),
        };
        let columns = Columns {
            id: legacy_id,
            iq: legacy_iq,
            theta,
            theta_frame,
            theta_offset,
            psi_d: legacy_d,
            psi_q: legacy_q,
            torque,
        };
        Ok((columns, currents, values))
    }

    /// A FEMAG result file names its own quantities: no column keys apply.
    fn femag_columns(&self, t: &RawTables) -> Result<(Columns, Currents, Values)> {
        if t.columns.is_some() {
            return Err(self.err(
                "tables.columns",
                "a FEMAG result file names its own quantities (phase currents, flux \
                 linkages, torque, in A, Vs and Nm): remove [tables.columns]",
            ));
        }
        for (set, key) in [
            (t.form.is_some(), "tables.form"),
            (t.point_column.is_some(), "tables.point_column"),
        ] {
            if set {
                return Err(self.err(
                    key,
                    "does not apply to a FEMAG result file (it names its own quantities: \
                     phase currents, flux linkages and torque per rotor position): remove it",
                ));
            }
        }
        let synthetic = |name: &str, unit: &str| Column {
            name: name.to_string(),
            unit: unit.to_string(),
            to_si: 1.0,
            spec_line: 0,
        };
        let (id, iq) = (synthetic("id", "A"), synthetic("iq", "A"));
        let (psi_d, psi_q) = (synthetic("psi_d", "Vs"), synthetic("psi_q", "Vs"));
        let columns = Columns {
            id: id.clone(),
            iq: iq.clone(),
            theta: Some(synthetic("theta", "rad")),
            theta_frame: AngleFrame::Electrical,
            theta_offset: 0.0,
            psi_d: psi_d.clone(),
            psi_q: psi_q.clone(),
            torque: Some(synthetic("torque", "Nm")),
        };
        Ok((
            columns,
            Currents::Dq { id, iq },
            Values::Flux { psi_d, psi_q },
        ))
    }

    /// Each header name is mapped by one key, and not as the point column.
    fn mapped_once(&self, cols: &RawColumns, point_column: Option<&str>) -> Result<()> {
        let names = [
            cols.id.as_ref().map(|c| &c.name),
            cols.iq.as_ref().map(|c| &c.name),
            cols.i.as_ref().map(|c| &c.name),
            cols.beta.as_ref().map(|c| &c.name),
            cols.theta.as_ref().map(|c| &c.name),
            cols.psi_d.as_ref().map(|c| &c.name),
            cols.psi_q.as_ref().map(|c| &c.name),
            cols.ld.as_ref().map(|c| &c.name),
            cols.lq.as_ref().map(|c| &c.name),
            cols.psi_m.as_ref().map(|c| &c.name),
            cols.torque.as_ref().map(|c| &c.name),
        ];
        let mut seen: Vec<(&str, &String)> = Vec::new();
        for (key, name) in COLUMN_KEYS.iter().zip(names) {
            let Some(name) = name else { continue };
            if let Some((other, _)) = seen.iter().find(|(_, n)| *n == name) {
                return Err(self.err(
                    &format!("tables.columns.{key}.name"),
                    format!(
                        "column \"{name}\" is mapped twice, by tables.columns.{other} and \
                         tables.columns.{key}; each quantity needs its own column"
                    ),
                ));
            }
            seen.push((key, name));
        }
        if let Some(p) = point_column {
            if let Some((other, _)) = seen.iter().find(|(_, n)| n.as_str() == p) {
                return Err(self.err(
                    "tables.point_column",
                    format!(
                        "column \"{p}\" is mapped twice, as tables.point_column and \
                         tables.columns.{other}; the point column names the operating points"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// A column mapping the form needs: missing is an error at `[tables.columns]`.
    fn need<'c>(&self, c: &'c Option<RawColumn>, key: &str, why: &str) -> Result<&'c RawColumn> {
        c.as_ref().ok_or_else(|| {
            self.err_at(
                "tables.columns",
                &format!("tables.columns.{key}"),
                format!("missing column mapping `{key}` ({why})"),
            )
        })
    }

    /// A column mapping the form does not have: given is an error at it.
    fn refuse(&self, c: &Option<RawColumn>, key: &str, why: &str) -> Result<()> {
        match c {
            Some(_) => Err(self.err(&format!("tables.columns.{key}"), why)),
            None => Ok(()),
        }
    }

    /// Currents in (id, iq).
    fn dq_currents(&self, cols: &RawColumns) -> Result<(Column, Column, Currents)> {
        let id = self.need(&cols.id, "id", "the d-axis current")?;
        let iq = self.need(&cols.iq, "iq", "the q-axis current")?;
        let id = self.column(id, "id", CURRENT_UNITS, "a current")?;
        let iq = self.column(iq, "iq", CURRENT_UNITS, "a current")?;
        Ok((id.clone(), iq.clone(), Currents::Dq { id, iq }))
    }

    /// Currents in (I, beta) (their convention and the (id, iq) grid are [`Cx::polar`]'s).
    fn polar_currents(&self, cols: &RawColumns) -> Result<(Column, Column, Currents)> {
        let no_dq = "a table in (I, beta) has no id column; map `i` and `beta`, or `id` and `iq`";
        self.refuse(&cols.id, "id", no_dq)?;
        self.refuse(
            &cols.iq,
            "iq",
            "a table in (I, beta) has no iq column; map `i` and `beta`, or `id` and `iq`",
        )?;
        let i = self.need(&cols.i, "i", "the current amplitude of an (I, beta) table")?;
        let beta = self.need(
            &cols.beta,
            "beta",
            "the current phase of an (I, beta) table",
        )?;
        let i = self.column(i, "i", CURRENT_UNITS, "a current")?;
        let beta = self.column(beta, "beta", ANGLE_UNITS, "an angle")?;
        Ok((i.clone(), beta.clone(), Currents::Polar { i, beta }))
    }

    /// `tables.beta` and `tables.resample`: for an (I, beta) table the sign convention
    /// (required) and the (id, iq) grid (default: the largest rectangle inside the (I, beta)
    /// grid); for a FEMAG file both optional (its run type decides; the convention is FEMAG's);
    /// otherwise neither applies.
    fn polar(&self, t: &RawTables, format: TableFormat, currents: &Currents) -> Result<Polar> {
        let polar_table = matches!(currents, Currents::Polar { .. });
        let femag = format == TableFormat::Femag;
        if !polar_table && !femag {
            for (set, key) in [
                (t.beta.is_some(), "tables.beta"),
                (t.resample.is_some(), "tables.resample"),
            ] {
                if set {
                    return Err(self.err(
                        key,
                        "applies to a table in (I, beta) (columns `i` and `beta`) or a FEMAG \
                         run over current amplitude and angle: remove it",
                    ));
                }
            }
            return Ok(Polar::default());
        }
        if polar_table && t.beta.is_none() {
            return Err(self.err_at(
                "tables.columns",
                "tables.beta",
                "an (I, beta) table needs its sign convention: tables.beta = \"from-q\" \
                 (id = -I sin beta, iq = I cos beta), \"from-d\" (id = I cos beta, iq = I \
                 sin beta) or \"femag\" (id = I sin beta, iq = I cos beta)",
            ));
        }
        let convention = match &t.beta {
            None => None,
            Some(_) => Some(self.choice(
                t.beta.as_ref(),
                "tables.beta",
                &[
                    ("from-q", BetaConvention::FromQ),
                    ("from-d", BetaConvention::FromD),
                    ("femag", BetaConvention::Femag),
                ],
                BetaConvention::FromQ,
            )?),
        };
        if let (true, Some(c)) = (femag, convention) {
            if c != BetaConvention::Femag {
                return Err(self.err(
                    "tables.beta",
                    format!(
                        "a FEMAG file gives beta in FEMAG's own convention (\"femag\": {}), \
                         not \"{}\": set tables.beta = \"femag\" or remove the key",
                        BetaConvention::Femag.formula(),
                        c.name()
                    ),
                ));
            }
        }
        let resample = match &t.resample {
            None => None,
            Some(r) => Some(self.resample(r)?),
        };
        Ok(Polar {
            convention,
            resample,
        })
    }

    /// `tables.resample = { id_a, iq_a, nodes }`.
    fn resample(&self, r: &RawResample) -> Result<Resample> {
        let id = self.range(&r.id_a, "tables.resample.id_a", "A")?;
        let iq = self.range(&r.iq_a, "tables.resample.iq_a", "A")?;
        let nodes = match r.nodes.as_slice() {
            [a, b] if (2..=1000).contains(a) && (2..=1000).contains(b) => {
                [*a as usize, *b as usize]
            }
            _ => {
                return Err(self.err(
                    "tables.resample.nodes",
                    "expected [n_id, n_iq], each from 2 to 1000 nodes",
                ))
            }
        };
        Ok(Resample { id, iq, nodes })
    }

    /// The values: flux linkages (psi_d, psi_q) or the inductance form (ld, lq, psi_m).
    fn values(&self, t: &RawTables, cols: &RawColumns) -> Result<(Column, Column, Values)> {
        let inductance = self.choice(
            t.form.as_ref(),
            "tables.form",
            &[("flux", false), ("inductance", true)],
            false,
        )?;
        if inductance {
            let why = "the inductance form (tables.form = \"inductance\") maps ld, lq and psi_m, not flux columns";
            self.refuse(&cols.psi_d, "psi_d", why)?;
            self.refuse(&cols.psi_q, "psi_q", why)?;
            let form = "of the inductance form";
            let ld = self.need(
                &cols.ld,
                "ld",
                &format!("the apparent d-axis inductance {form}"),
            )?;
            let lq = self.need(
                &cols.lq,
                "lq",
                &format!("the apparent q-axis inductance {form}"),
            )?;
            let psi_m = self.need(
                &cols.psi_m,
                "psi_m",
                &format!("the magnet flux linkage {form}"),
            )?;
            let ld = self.column(ld, "ld", INDUCTANCE_UNITS, "an inductance")?;
            let lq = self.column(lq, "lq", INDUCTANCE_UNITS, "an inductance")?;
            let psi_m = self.column(psi_m, "psi_m", FLUX_UNITS, "a flux linkage")?;
            Ok((ld.clone(), lq.clone(), Values::Inductance { ld, lq, psi_m }))
        } else {
            let why = "ld, lq and psi_m are the inductance form: set tables.form = \"inductance\" (and map no psi_d, psi_q)";
            self.refuse(&cols.ld, "ld", why)?;
            self.refuse(&cols.lq, "lq", why)?;
            self.refuse(&cols.psi_m, "psi_m", why)?;
            let psi_d = self.need(&cols.psi_d, "psi_d", "the d-axis flux linkage")?;
            let psi_q = self.need(&cols.psi_q, "psi_q", "the q-axis flux linkage")?;
            let psi_d = self.column(psi_d, "psi_d", FLUX_UNITS, "a flux linkage")?;
            let psi_q = self.column(psi_q, "psi_q", FLUX_UNITS, "a flux linkage")?;
            Ok((psi_d.clone(), psi_q.clone(), Values::Flux { psi_d, psi_q }))
        }
    }

    /// The rotor angle column, its frame and offset (rad).
    fn theta(&self, th: &RawThetaColumn) -> Result<(Option<Column>, AngleFrame, f64)> {
        let col = self.named_column(&th.name, &th.unit, "theta", ANGLE_UNITS, "an angle")?;
        let frame = self.choice(
            th.frame.as_ref(),
            "tables.columns.theta.frame",
            &[
                ("electrical", AngleFrame::Electrical),
                ("mechanical", AngleFrame::Mechanical),
            ],
            AngleFrame::Electrical,
        )?;
        let offset = self.opt_num(
            th.offset_deg,
            0.0,
            "tables.columns.theta.offset_deg",
            |_| true,
            "a finite electrical angle in deg",
        )?;
        Ok((Some(col), frame, offset.to_radians()))
    }

    fn column(
        &self,
        c: &RawColumn,
        key: &str,
        units: &[(&str, f64)],
        what: &str,
    ) -> Result<Column> {
        self.named_column(&c.name, &c.unit, key, units, what)
    }

    /// The mapping `tables.columns.<key>`: a header name and a unit of `units`.
    fn named_column(
        &self,
        name: &str,
        unit: &str,
        key: &str,
        units: &[(&str, f64)],
        what: &str,
    ) -> Result<Column> {
        let field = format!("tables.columns.{key}");
        if name.is_empty() {
            return Err(self.err(
                &format!("{field}.name"),
                "expected the non-empty header name of the column",
            ));
        }
        let Some(&(_, to_si)) = units.iter().find(|(u, _)| *u == unit) else {
            let names: Vec<&str> = units.iter().map(|(u, _)| *u).collect();
            return Err(self.err(
                &format!("{field}.unit"),
                format!(
                    "unknown unit \"{unit}\" for {what}; expected one of {}",
                    list(&names)
                ),
            ));
        };
        Ok(Column {
            name: name.to_string(),
            unit: unit.to_string(),
            to_si,
            spec_line: self.line_of(&field),
        })
    }
}
