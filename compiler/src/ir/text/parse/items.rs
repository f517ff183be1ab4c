//! The items with more than one line or a deferred reference: tables, ports, states,
//! nodes, outputs; and the end of the file, where references are resolved.

use super::*;

impl Parser {
    pub(super) fn table(&mut self, d: &mut Draft) -> Result<()> {
        let line = self.atom("`table`")?.1.line;
        let (r, pos) = self.atom("a table id `tN`")?;
        let Some(n) = id(&r, 't') else {
            return Err(err(pos, format!("expected a table id `tN`, found `{r}`")));
        };
        if d.table_ids.contains_key(&n) {
            return Err(err(pos, format!("table `{r}` is defined twice")));
        }
        let what = format!("table `{r}`");
        let name = self.text("the table's name")?.0;
        let unit = intern(&self.text("the table's unit")?.0);
        self.punct('(')?;
        let mut axes = vec![];
        while !self.eat(')') {
            if !axes.is_empty() {
                self.punct(',')?;
            }
            axes.push(self.axis_ref(d)?);
        }
        self.punct('{')?;
        self.line_end(line, &format!("`{{` of {what}"))?;
        let mut doc = None;
        let mut choice = None;
        let mut quantity = None;
        let mut slice = None;
        let mut error = None;
        let mut repr = None;
        while !self.eat('}') {
            let (key, kpos) = self.atom(&format!("a line of {what} or `}}`"))?;
            let dup = |set: bool| -> Result<()> {
                match set {
                    true => Err(err(kpos, format!("{what}: `{key}` is given twice"))),
                    false => Ok(()),
                }
            };
            match key.as_str() {
                "doc" => {
                    dup(doc.is_some())?;
                    doc = Some(self.text("the table's doc")?.0);
                }
                "choice" => {
                    dup(choice.is_some())?;
                    choice = Some(self.text("the table's choice")?.0);
                }
                "quantity" => {
                    dup(quantity.is_some())?;
                    quantity = Some(self.text("the table's quantity")?.0);
                }
                "slice" => {
                    dup(slice.is_some())?;
                    slice = Some(self.float("slice")?);
                }
                "error" => {
                    dup(error.is_some())?;
                    let mut f = self.fields(Some(kpos.line), &format!("the error of {what}"))?;
                    error = Some(TableError {
                        bound: f.f64("bound")?,
                        node_max: f.f64("node_max")?,
                        node_rms: f.f64("node_rms")?,
                        max_abs: f.f64("max_abs")?,
                        held_out_theta: f.opt_f64("held_out_theta")?,
                        held_out_current: f.opt_f64("held_out_current")?,
                        midpoint_max: f.opt_f64("midpoint_max")?,
                        between_max: f.opt_f64("between_max")?,
                    });
                    f.done()?;
                }
                "grid" | "fourier" => {
                    dup(repr.is_some())?;
                    repr = Some(self.repr(&key, kpos, &what)?);
                    continue;
                }
                _ => {
                    return Err(err(
                        kpos,
                        format!("{what}: expected doc, choice, quantity, slice, error, grid, fourier or `}}`, found `{key}`"),
                    ))
                }
            }
            self.line_end(kpos.line, &format!("`{key}` of {what}"))?;
        }
        let need = |x: Option<String>, k: &str| {
            x.ok_or_else(|| err(pos, format!("{what} needs a `{k}` line")))
        };
        let table = Table {
            name,
            unit,
            doc: need(doc, "doc")?,
            axes,
            repr: repr.ok_or_else(|| {
                err(
                    pos,
                    format!("{what} needs its values: a `grid` or `fourier` block"),
                )
            })?,
            error: error.ok_or_else(|| err(pos, format!("{what} needs an `error` line")))?,
            choice: need(choice, "choice")?,
            quantity: quantity.unwrap_or_default(),
            slice,
        };
        let nodes: usize = table.axes.iter().map(|&a| d.axes[a].len).product();
        let want = nodes * table.repr.record();
        let (got, widths_ok) = match &table.repr {
            TableRepr::Grid { fmt, raw } => (raw.len(), matches!(fmt.width, 8 | 16 | 32)),
            TableRepr::Fourier {
                mean_fmt,
                harm_fmt,
                raw,
                ..
            } => (
                raw.len(),
                mean_fmt.width == 16 && matches!(harm_fmt.width, 8 | 16),
            ),
        };
        if got != want {
            return Err(err(
                pos,
                format!(
                    "{what} has {got} raw values; its {nodes} nodes of {} need {want}",
                    table.repr.record()
                ),
            ));
        }
        let fits = |f: &Format, raw: &[i64]| raw.iter().all(|&r| f.holds(r as i128));
        let in_range = match &table.repr {
            TableRepr::Grid { fmt, raw } => fits(fmt, raw),
            TableRepr::Fourier {
                mean_fmt,
                harm_fmt,
                raw,
                ..
            } => raw
                .chunks(table.repr.record())
                .all(|r| fits(mean_fmt, &r[..1]) && fits(harm_fmt, &r[1..])),
        };
        if !in_range {
            return Err(err(
                pos,
                format!("{what}: a raw value does not fit its storage format"),
            ));
        }
        if !widths_ok {
            return Err(err(pos, format!("{what}: storage widths are 8, 16 or 32 bits for a grid, 16 (mean) and 8 or 16 (harmonics) for a Fourier table")));
        }
        d.table_ids.insert(n, d.tables.len());
        d.tables.push(table);
        self.line_end(self.toks[self.k - 1].pos.line, &what)
    }

    /// `grid Q.. [ raw ]` or `fourier origin=.. mean=.. harm=.. harmonics=(..) [ raw ]`.
    fn repr(&mut self, key: &str, kpos: Pos, what: &str) -> Result<TableRepr> {
        let repr = if key == "grid" {
            let (s, pos) = self.atom("the grid's storage format")?;
            TableRepr::Grid {
                fmt: format(&s, pos)?,
                raw: vec![],
            }
        } else {
            let mut f = self.fields(Some(kpos.line), &format!("the Fourier form of {what}"))?;
            let mut harmonics = vec![];
            for item in f.list("harmonics")? {
                let k = int(&item[0].0, item[0].1, "harmonic")?;
                let cos_only = match item.get(1) {
                    None => false,
                    Some((s, _)) if s == "cos_only" && item.len() == 2 => true,
                    Some((s, p)) => {
                        return Err(err(
                            *p,
                            format!("a harmonic is `k` or `k cos_only`, found `{s}`"),
                        ))
                    }
                };
                harmonics.push(Harmonic { k, cos_only });
            }
            let r = TableRepr::Fourier {
                harmonics,
                origin: f.f64("origin")?,
                mean_fmt: f.fmt("mean")?,
                harm_fmt: f.fmt("harm")?,
                raw: vec![],
            };
            f.done()?;
            r
        };
        self.punct('[')?;
        let mut values = vec![];
        while !self.eat(']') {
            values.push(self.int::<i64>("a raw table value")?);
        }
        Ok(match repr {
            TableRepr::Grid { fmt, .. } => TableRepr::Grid { fmt, raw: values },
            TableRepr::Fourier {
                harmonics,
                origin,
                mean_fmt,
                harm_fmt,
                ..
            } => TableRepr::Fourier {
                harmonics,
                origin,
                mean_fmt,
                harm_fmt,
                raw: values,
            },
        })
    }

    pub(super) fn input(&mut self, d: &mut Draft) -> Result<()> {
        let pos = self.atom("`input`")?.1;
        let name = self.text("the input's name")?.0;
        let unit = intern(&self.text("the input's unit")?.0);
        let (t, tpos) = self.atom("`fixed` or `angle`")?;
        let ty = match t.as_str() {
            "fixed" => Ty::Fixed,
            "angle" => Ty::Angle,
            _ => {
                return Err(err(
                    tpos,
                    format!("an input is `fixed` or `angle`, found `{t}`"),
                ))
            }
        };
        let what = format!("input `{name}`");
        let mut f = self.fields(Some(pos.line), &what)?;
        let (lo, hi) = f.range("range")?;
        let node = self.field_ref(&mut f, "node")?;
        let doc = f.text("doc")?;
        f.done()?;
        let port = Port {
            name,
            unit,
            ty,
            lo,
            hi,
            doc,
            node: 0,
        };
        d.inputs.push((port, node, pos));
        self.line_end(pos.line, &what)
    }

    fn field_ref(&self, f: &mut Fields, key: &str) -> Result<Ref> {
        let (pos, v) = f.req(key)?;
        let s = f.scalar(key, pos, v)?;
        match id(&s, 'v') {
            Some(id) => Ok(Ref { id, pos }),
            None => Err(err(
                pos,
                format!("`{key}`: expected a node `vN`, found `{s}`"),
            )),
        }
    }

    pub(super) fn state(&mut self, d: &mut Draft) -> Result<()> {
        let pos = self.atom("`state`")?.1;
        let name = self.text("the state's name")?.0;
        let unit = intern(&self.text("the state's unit")?.0);
        let what = format!("state `{name}`");
        let mut f = self.fields(Some(pos.line), &what)?;
        let (lo, hi) = f.range("range")?;
        let init = f.f64("init")?;
        let node = self.field_ref(&mut f, "node")?;
        let next = self.field_ref(&mut f, "next")?;
        let budget = budget_kind(&mut f)?;
        let doc = f.text("doc")?;
        f.done()?;
        let s = StateVar {
            name,
            unit,
            lo,
            hi,
            init,
            doc,
            node: 0,
            next: 0,
            budget,
        };
        d.states.push((s, node, next, pos));
        self.line_end(pos.line, &what)
    }

    pub(super) fn output(&mut self, d: &mut Draft) -> Result<()> {
        let pos = self.atom("`output`")?.1;
        let name = self.text("the output's name")?.0;
        let value = self.node_ref("the output's node `vN`")?;
        let what = format!("output `{name}`");
        let mut f = self.fields(Some(pos.line), &what)?;
        let budget = budget_kind(&mut f)?;
        let doc = f.text("doc")?;
        f.done()?;
        let o = Output {
            name,
            doc,
            value: 0,
            budget,
        };
        d.outputs.push((o, value));
        self.line_end(pos.line, &what)
    }

    /// `vN = op args : type [format] unit [[lo, hi] err=..] attributes`.
    pub(super) fn node(&mut self, d: &mut Draft) -> Result<()> {
        let (r, pos) = self.atom("a node `vN`")?;
        let n = id(&r, 'v').expect("the caller saw a node id");
        if d.node_ids.contains_key(&n) {
            return Err(err(pos, format!("node `{r}` is defined twice")));
        }
        self.punct('=')?;
        let (mn, mpos) = self.atom("an op")?;
        let op = self.op(&mn, mpos, d)?;
        if self.pos().line != pos.line {
            return Err(err(
                self.pos(),
                format!("node `{r}`: expected `:` and its type on its line"),
            ));
        }
        self.punct(':')?;
        let (t, tpos) = self.atom("a type or a format")?;
        let (ty, mut fmt) = if is_format(&t) {
            (Ty::Fixed, Some(format(&t, tpos)?))
        } else {
            let ty = ty_word(&t).ok_or_else(|| {
                err(tpos, format!("expected a format (Q2.29) or a type (fixed, angle, loc, weights, pair), found `{t}`"))
            })?;
            (ty, None)
        };
        if fmt.is_none() {
            if let Some(Token {
                tok: Tok::Atom(s),
                pos: p,
            }) = self.peek().cloned()
            {
                if is_format(&s) && p.line == pos.line {
                    self.k += 1;
                    fmt = Some(format(&s, p)?);
                }
            }
        }
        let (unit, upos) = self.text("the node's unit")?;
        if upos.line != pos.line {
            return Err(err(
                upos,
                format!("node `{r}`: its unit belongs on its line"),
            ));
        }
        let range = if self.is_punct('[') && self.pos().line == pos.line {
            let mut f = Fields {
                what: format!("node `{r}`"),
                start: self.pos(),
                items: vec![("range".into(), self.pos(), self.value("range")?)],
            };
            f.opt_range("range")?
        } else {
            None
        };
        let mut f = self.fields(Some(pos.line), &format!("node `{r}`"))?;
        let info = match range {
            Some((lo, hi)) => Some(Info {
                lo,
                hi,
                err: f.f64("err")?,
                err_tables: f.opt_f64("tables")?.unwrap_or(0.0),
                jump: f.opt_f64("jump")?.unwrap_or(0.0),
            }),
            None => None,
        };
        let name = f.opt_text("name")?;
        let range_hint = f.opt_range("hint")?;
        let pin = match f.take("pin") {
            Some((p, Val::Atom(s))) => Some(format(&s, p)?),
            Some((p, _)) => return Err(err(p, "`pin`: expected a format")),
            None => None,
        };
        let width = f.opt_int("width")?;
        let (basis, chain) = (f.flag("basis")?, f.flag("chain")?);
        let doc = f.opt_text("doc")?;
        f.done()?;
        let node = Node {
            op,
            ty,
            fmt,
            name,
            unit: intern(&unit),
            doc,
            info,
            range_hint,
            pin,
            width,
            basis,
            chain,
        };
        d.node_ids.insert(n, d.nodes.len());
        d.nodes.push(node);
        d.node_pos.push(pos);
        self.line_end(pos.line, &format!("node `{r}`"))
    }

    /// The end of the file: every header line present, references resolved, the whole
    /// program checked.
    pub(super) fn finish(self, mut d: Draft) -> Result<Program> {
        let end = self.end;
        let missing = |k: &str| err(end, format!("the program has no `{k}` line"));
        let (name, prefix) = d.program.take().ok_or_else(|| missing("program"))?;
        let (weight_bits, trig, basis_frac, disk, mul_hi) =
            d.settings.take().ok_or_else(|| missing("settings"))?;
        let resolve = |r: Ref| -> Result<V> {
            d.node_ids
                .get(&r.id)
                .copied()
                .ok_or_else(|| err(r.pos, format!("`v{}` is not a node of this program", r.id)))
        };
        let mut inputs = vec![];
        let mut ports = vec![];
        for (mut p, r, pos) in std::mem::take(&mut d.inputs) {
            p.node = resolve(r)?;
            ports.push((pos, p.node));
            inputs.push(p);
        }
        let mut states = vec![];
        let mut state_pos = vec![];
        for (mut s, node, next, pos) in std::mem::take(&mut d.states) {
            s.node = resolve(node)?;
            s.next = resolve(next)?;
            state_pos.push((pos, s.node));
            states.push(s);
        }
        let mut outputs = vec![];
        for (mut o, r) in std::mem::take(&mut d.outputs) {
            o.value = resolve(r)?;
            outputs.push(o);
        }
        let p = Program {
            name,
            prefix,
            costs: d.costs.take().ok_or_else(|| missing("costs"))?,
            budget: d.budget.take().ok_or_else(|| missing("budget"))?,
            weight_bits,
            trig,
            basis_frac,
            disk,
            mul_hi,
            provenance: d.provenance,
            inputs,
            states,
            outputs,
            nodes: d.nodes,
            axes: d.axes,
            tables: d.tables,
        };
        for (k, (pos, v)) in ports.iter().enumerate() {
            if p.nodes[*v].op != Op::Input(k) {
                return Err(err(
                    *pos,
                    format!(
                        "input {k} (`{}`): its node must be `input {k}`",
                        p.inputs[k].name
                    ),
                ));
            }
        }
        for (k, (pos, v)) in state_pos.iter().enumerate() {
            if p.nodes[*v].op != Op::State(k) {
                return Err(err(
                    *pos,
                    format!(
                        "state {k} (`{}`): its node must be `state {k}`",
                        p.states[k].name
                    ),
                ));
            }
        }
        check(&p, &d.node_pos, end)?;
        Ok(p)
    }
}
