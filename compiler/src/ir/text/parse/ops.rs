//! The op of a node line: its mnemonic, operands and parameters (what stands between `=`
//! and `:`).

use super::*;

const OPS: &str = "input, state, const, add, sub, neg, mul, rescale, clamp, select, locate, phase, advance, turns, status, weights, trig, interp, disklimit, part";

impl Parser {
    fn two(&mut self, d: &Draft) -> Result<(V, V)> {
        let a = self.operand(d)?;
        self.punct(',')?;
        Ok((a, self.operand(d)?))
    }

    /// Operands separated by commas, up to `:` (or the end of the line), possibly none.
    fn operands(&mut self, d: &Draft, line: usize) -> Result<Vec<V>> {
        let mut vs = vec![];
        if self.atom_on(line) {
            vs.push(self.operand(d)?);
            while self.eat(',') {
                vs.push(self.operand(d)?);
            }
        }
        Ok(vs)
    }

    pub(super) fn op(&mut self, mn: &str, pos: Pos, d: &Draft) -> Result<Op> {
        let line = pos.line;
        Ok(match mn {
            "input" => Op::Input(self.int("an input index")?),
            "state" => Op::State(self.int("a state index")?),
            "const" => Op::Const(self.float("a constant")?),
            "add" | "sub" | "mul" => {
                let (a, b) = self.two(d)?;
                match mn {
                    "add" => Op::Add(a, b),
                    "sub" => Op::Sub(a, b),
                    _ => Op::Mul(a, b),
                }
            }
            "neg" | "rescale" | "trig" | "turns" => {
                let a = self.operand(d)?;
                match mn {
                    "neg" => Op::Neg(a),
                    "rescale" => Op::Rescale(a),
                    "trig" => Op::Trig(a),
                    _ => Op::Turns(a),
                }
            }
            "clamp" => {
                let x = self.operand(d)?;
                self.punct(',')?;
                let lo = self.float("the clamp's lower bound")?;
                self.punct(',')?;
                let hi = self.float("the clamp's upper bound")?;
                Op::Clamp { x, lo, hi }
            }
            "select" => {
                let (a, b) = self.two(d)?;
                self.punct(',')?;
                let (then, otherwise) = self.two(d)?;
                Op::Select {
                    a,
                    b,
                    then,
                    otherwise,
                }
            }
            "locate" => {
                let axis = self.axis_ref(d)?;
                self.punct(',')?;
                let x = self.operand(d)?;
                let params = if self.eat('{') {
                    Some(self.locate_params()?)
                } else {
                    None
                };
                Op::Locate { axis, x, params }
            }
            "phase" => {
                let theta = self.operand(d)?;
                let mut f = self.fields(Some(line), "`phase`")?;
                let op = Op::Phase {
                    theta,
                    k: f.int("k")?,
                    offset: f.int("offset")?,
                    exact: f.f64("exact")?,
                };
                f.done()?;
                op
            }
            "advance" => {
                let (theta, turns) = self.two(d)?;
                Op::Advance { theta, turns }
            }
            "status" => Op::Status(self.operands(d, line)?),
            "weights" => Op::Weights(self.operands(d, line)?),
            "interp" => self.interp(d)?,
            "disklimit" => {
                let (x, y) = self.two(d)?;
                let mut f = self.fields(Some(line), "`disklimit`")?;
                let r = f.f64("r")?;
                f.done()?;
                let params = if self.eat('{') {
                    let mut f = self.fields(None, "the disk limit's parameters")?;
                    let q = DiskParams {
                        mode: disk_mode(f.word("mode", &["narrow", "wide"])?),
                        f: f.int("f")?,
                        r_raw: f.int("r_raw")?,
                        fr: f.int("fr")?,
                        r2: f.int("r2")?,
                        fw: f.int("fw")?,
                    };
                    f.done()?;
                    self.punct('}')?;
                    Some(q)
                } else {
                    None
                };
                Op::DiskLimit { x, y, r, params }
            }
            "part" => {
                let a = self.operand(d)?;
                self.punct(',')?;
                Op::Part(a, self.int("a part index")?)
            }
            _ => return Err(err(pos, format!("unknown op `{mn}` (the ops: {OPS})"))),
        })
    }

    /// After `{`: `linear x0=.. t_max=.. s1=.. k=.. s2=..}` or `angle offset=.. period=..
    /// pre=..}`.
    fn locate_params(&mut self) -> Result<LocateParams> {
        let (kind, kpos) = self.atom("`linear` or `angle`")?;
        let mut f = self.fields(None, "the locate's parameters")?;
        let q = match kind.as_str() {
            "linear" => LocateParams::Linear {
                x0: f.int("x0")?,
                t_max: f.int("t_max")?,
                s1: f.int("s1")?,
                k: f.int("k")?,
                s2: f.int("s2")?,
            },
            "angle" => LocateParams::Angle {
                offset: f.int("offset")?,
                period: f.int("period")?,
                pre: f.int("pre")?,
            },
            _ => {
                return Err(err(
                    kpos,
                    format!(
                        "the locate's parameters start with `linear` or `angle`, found `{kind}`"
                    ),
                ))
            }
        };
        f.done()?;
        self.punct('}')?;
        Ok(q)
    }

    /// `interp tN, vA [basis(vB, ...)] [{pre=.. post=.. wide_corner=.. wide=..}]`.
    fn interp(&mut self, d: &Draft) -> Result<Op> {
        let (r, pos) = self.atom("a table `tN`")?;
        let table = id(&r, 't')
            .and_then(|n| d.table_ids.get(&n).copied())
            .ok_or_else(|| err(pos, format!("`{r}` is not a table defined above")))?;
        self.punct(',')?;
        let at = self.operand(d)?;
        let mut basis = vec![];
        if matches!(self.peek(), Some(Token { tok: Tok::Atom(s), .. }) if s == "basis") {
            self.k += 1;
            self.punct('(')?;
            while !self.eat(')') {
                if !basis.is_empty() {
                    self.punct(',')?;
                }
                basis.push(self.operand(d)?);
            }
        }
        let params = if self.eat('{') {
            let mut f = self.fields(None, "the lookup's parameters")?;
            let q = InterpParams {
                pre: f.int("pre")?,
                post: f.int("post")?,
                wide_corner: f.bool("wide_corner")?,
                wide: f.bool("wide")?,
            };
            f.done()?;
            self.punct('}')?;
            Some(q)
        } else {
            None
        };
        Ok(Op::Interp {
            table,
            at,
            basis,
            params,
        })
    }
}
