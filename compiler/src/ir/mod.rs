//! The fixed-point IR: one typed dataflow program per controller step.
//!
//! Owns: the program's types. A [`Program`] is a list of [`Node`]s in topological order
//! (every operand refers to an earlier node), plus the ports (inputs, outputs, state), the
//! interpolation axes and the tables. Each value carries its type: a fixed-point
//! [`Format`], the binary angle, a table location ([`Ty::Loc`]), the corner weights of an
//! interpolation cell ([`Ty::Weights`]) or the result of a disk limit ([`Ty::Pair`]).
//!
//! Life cycle: `build` creates a program whose formats are not chosen yet ([`Node::fmt`] is
//! `None`), with its tables already in their stored representation (`compress`); `quantize`
//! propagates value ranges and error bounds from the declared input ranges, chooses the word
//! length and format of every node against the error budget and the target's costs, chooses
//! the derived constants (locate, interpolation and disk-limit parameters) and proves that no
//! result leaves its format, for any raw input and state. After that the program is final: the
//! interpreter and the back ends only read it, and may trust it.
//!
//! The bit-level meaning of every op is the numeric contract, `docs/numeric-contract.md`.
//! Must not: do I/O, or know about any back end.

pub mod format;
pub mod text;

pub use format::*;

/// Index of a node in [`Program::nodes`].
pub type V = usize;
pub type AxisId = usize;
pub type TableId = usize;

/// How the sine and cosine of a phase are computed (numeric contract, "trig").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrigMode {
    /// A 257-entry 16-bit cosine table, linear interpolation: 15 fraction bits, 16-bit
    /// products (cores without a 32x32 -> 64 multiply).
    Lerp16,
    /// A 64-sector 32-bit table and a third-order Taylor step: 30 fraction bits, 32x32 -> 64
    /// products.
    Taylor32,
}

impl TrigMode {
    /// Fraction bits of the results.
    pub fn frac(self) -> i32 {
        match self {
            TrigMode::Lerp16 => 15,
            TrigMode::Taylor32 => 30,
        }
    }
    /// The format of the sine and cosine chain the basis values are rounded from (the trig
    /// outputs and their rotations to higher harmonics).
    pub fn chain_format(self) -> Format {
        match self {
            TrigMode::Lerp16 => Format::new(16, 15),
            TrigMode::Taylor32 => Format::new(32, 30),
        }
    }
}

/// The type of a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ty {
    /// A signed fixed-point number (format chosen by `quantize`).
    Fixed,
    /// A binary angle: `u32`, 2^32 = one electrical revolution.
    Angle,
    /// A location on an axis: lower node, upper node, weight of the upper node.
    Loc,
    /// The `2^n` corner weights of a cell of `n` axes, and the cell's nodes.
    Weights,
    /// The result of a `DiskLimit`: the limited vector (two values of the node's format)
    /// and the scale factor applied to it; read with `Part`.
    Pair,
}

/// An operation. Operands are earlier nodes.
#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    /// Input port `k`.
    Input(usize),
    /// The value of state variable `k` at the start of the step.
    State(usize),
    /// A constant, in engineering units; quantized to the node's format (round to nearest).
    Const(f64),
    Add(V, V),
    Sub(V, V),
    Neg(V),
    /// Product, floor-shifted to the node's format.
    Mul(V, V),
    /// The operand in the node's format (floor when fraction bits are dropped): a change of
    /// word length or scale, e.g. to 16 bits before a multiplication on a core without a
    /// 32x32 -> 64 multiply.
    Rescale(V),
    /// Clamp to constant bounds (engineering units; quantized inwards).
    Clamp {
        x: V,
        lo: f64,
        hi: f64,
    },
    /// `if a > b { then } else { otherwise }`, compared at the coarser operand's scale.
    Select {
        a: V,
        b: V,
        then: V,
        otherwise: V,
    },
    /// Locate a value on an axis: `Fixed` input for a linear axis, `Angle` for an angle axis.
    Locate {
        axis: AxisId,
        x: V,
        params: Option<LocateParams>,
    },
    /// The binary angle `k * theta + offset` (mod 2^32): the phase of harmonic `k`.
    /// `exact` is the offset it stands for, in rad (its rounding enters the error bound).
    Phase {
        theta: V,
        k: u32,
        offset: u32,
        exact: f64,
    },
    /// The binary angle `theta + turns` (mod 2^32): an angle advanced by a signal in turns
    /// (`turns` a `Fixed` in units of one electrical revolution), e.g. the angle half a
    /// sample ahead, `theta + omega Ts / (2 pi) / 2`. Exact where `turns` has at most 32
    /// fraction bits, else floored to the binary angle's resolution.
    Advance {
        theta: V,
        turns: V,
    },
    /// The binary angle of `x` turns (mod 2^32): `floor(x 2^32) mod 2^32`, e.g. the
    /// electrical angle from an encoder count, `p (count - offset) / counts_per_rev` turns.
    /// Exact where `x` has at most 32 fraction bits, else floored like `Advance`.
    Turns(V),
    /// The status word: bit `k` is set when clamp `k` (operand `k`, a `Clamp` node) acted,
    /// that is when its operand's raw value lies outside the clamp's raw bounds. Its format
    /// is pinned to 32 bits with 0 fraction bits (an integer). Used to flag an input that
    /// was saturated at its declared range.
    Status(Vec<V>),
    /// The corner weights of the cell given by one location per axis (the table's axes, in
    /// order).
    Weights(Vec<V>),
    /// The cosine and sine of a phase (a `Pair`, read with `Part` 0 and 1), by the program's
    /// [`TrigMode`].
    Trig(V),
    /// A table lookup at a cell (`at`, a `Weights` node on the table's axes). For a table in
    /// Fourier form, `basis` holds the cosine and sine of each of the table's harmonics (all in
    /// the program's basis format), in the table's order; empty for a grid.
    Interp {
        table: TableId,
        at: V,
        basis: Vec<V>,
        params: Option<InterpParams>,
    },
    /// Limit the vector `(x, y)` to the disk of radius `r` (engineering units), keeping its
    /// direction: `(x, y) * min(1, r / |(x, y)|)`. Result: a `Pair` in the node's format.
    DiskLimit {
        x: V,
        y: V,
        r: f64,
        params: Option<DiskParams>,
    },
    /// Component `k` of a `Pair`. Of a disk limit: 0 and 1 the limited vector, in the pair's
    /// format; 2 the scale factor `min(1, r/|v|)`, raw with the disk mode's scale fraction. Of a trig: 0 the
    /// cosine, 1 the sine, in the basis format.
    Part(V, u8),
}

impl Op {
    pub fn operands(&self) -> Vec<V> {
        match self {
            Op::Input(_) | Op::State(_) | Op::Const(_) => vec![],
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) => vec![*a, *b],
            Op::Neg(a) | Op::Rescale(a) | Op::Trig(a) | Op::Turns(a) => vec![*a],
            Op::Status(cs) => cs.clone(),
            Op::Clamp { x, .. } => vec![*x],
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => vec![*a, *b, *then, *otherwise],
            Op::Locate { x, .. } => vec![*x],
            Op::Phase { theta, .. } => vec![*theta],
            Op::Advance { theta, turns } => vec![*theta, *turns],
            Op::Weights(locs) => locs.clone(),
            Op::Interp { at, basis, .. } => {
                let mut v = vec![*at];
                v.extend(basis);
                v
            }
            Op::DiskLimit { x, y, .. } => vec![*x, *y],
            Op::Part(a, _) => vec![*a],
        }
    }
    /// The operands, mutably (for passes that redirect them).
    pub fn operands_mut(&mut self) -> Vec<&mut V> {
        match self {
            Op::Input(_) | Op::State(_) | Op::Const(_) => vec![],
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) => vec![a, b],
            Op::Neg(a) | Op::Rescale(a) | Op::Trig(a) | Op::Turns(a) => vec![a],
            Op::Status(cs) => cs.iter_mut().collect(),
            Op::Clamp { x, .. } => vec![x],
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => vec![a, b, then, otherwise],
            Op::Locate { x, .. } => vec![x],
            Op::Phase { theta, .. } => vec![theta],
            Op::Advance { theta, turns } => vec![theta, turns],
            Op::Weights(locs) => locs.iter_mut().collect(),
            Op::Interp { at, basis, .. } => {
                let mut v = vec![at];
                v.extend(basis.iter_mut());
                v
            }
            Op::DiskLimit { x, y, .. } => vec![x, y],
            Op::Part(a, _) => vec![a],
        }
    }
    pub fn mnemonic(&self) -> &'static str {
        match self {
            Op::Input(_) => "input",
            Op::State(_) => "state",
            Op::Const(_) => "const",
            Op::Add(..) => "add",
            Op::Sub(..) => "sub",
            Op::Neg(_) => "neg",
            Op::Mul(..) => "mul",
            Op::Rescale(_) => "rescale",
            Op::Clamp { .. } => "clamp",
            Op::Select { .. } => "select",
            Op::Locate { .. } => "locate",
            Op::Phase { .. } => "phase",
            Op::Advance { .. } => "advance",
            Op::Turns(_) => "turns",
            Op::Status(_) => "status",
            Op::Trig(_) => "trig",
            Op::Weights(_) => "weights",
            Op::Interp { .. } => "interp",
            Op::DiskLimit { .. } => "disklimit",
            Op::Part(..) => "part",
        }
    }
}

/// What `quantize` proved about a node, in engineering units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Info {
    /// The node's ideal value lies in `[lo, hi]` (exact arithmetic on the model, declared
    /// input and state ranges).
    pub lo: f64,
    pub hi: f64,
    /// `|fixed-point value - ideal value| <= err` for inputs and states in their declared
    /// ranges, excluding a possible flip of an upstream comparison (`jump`). For `Loc`: in
    /// cells.
    pub err: f64,
    /// The part of `err` that the tables' representation error contributes.
    pub err_tables: f64,
    /// Where an upstream comparison (`Select`) may decide differently in fixed point than
    /// in exact arithmetic, the value may in addition jump by at most this much.
    pub jump: f64,
}

/// One value of the program.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    pub op: Op,
    pub ty: Ty,
    /// Fixed-point format (`Ty::Fixed` and `Ty::Pair`), chosen by `quantize`.
    pub fmt: Option<Format>,
    /// A name for emitted code and reports (`v_ff_d`), if the builder gave one.
    pub name: Option<String>,
    /// Engineering unit ("A", "V", "Nm", "V/A"...).
    pub unit: &'static str,
    /// Where a constant comes from (`R = machine.resistance_ohm`), for emitted comments.
    pub doc: Option<String>,
    pub info: Option<Info>,
    /// For a `Const` that stands for a signal (a constant current command): the range whose
    /// format it should have, so it meets the signals it is compared and located with at
    /// their scale rather than at the finest scale its own magnitude allows.
    pub range_hint: Option<(f64, f64)>,
    /// A format the node must have (basis values, the disk limit's scale factor).
    pub pin: Option<Format>,
    /// A word length the node must have (16 for an operand narrowed before a product).
    pub width: Option<u32>,
    /// A basis value (a cosine or sine of a harmonic, as a Fourier lookup reads it): its format
    /// is the program's basis format.
    pub basis: bool,
    /// A value of the sine and cosine chain (a trig output or a rotation of them): its format
    /// is the program's chain format.
    pub chain: bool,
}

/// The fixed-point parameters of a `Locate`, chosen by `quantize` for the input's format
/// (numeric contract, "locate").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LocateParams {
    Linear {
        /// The input is clamped to `[x0, x0 + t_max]` (raw, the input's format; `x0` is the
        /// axis start) ...
        x0: i64,
        t_max: i64,
        /// ... and its offset `t` from `x0` becomes the position `((t >> s1) * k) >> s2`
        /// in units of `2^-weight_bits` cells, at most `(len - 1) 2^weight_bits - 1`.
        s1: u32,
        k: i64,
        s2: u32,
    },
    Angle {
        /// Binary angle of node 0.
        offset: u32,
        /// The axis spans `1/period` of a revolution: `t = ((theta - offset) * period) mod
        /// 2^32` (both wrapping, in 32 bits).
        period: u32,
        /// The position is `((t >> pre) * len) >> post`, `pre + post = 32 - weight_bits`.
        pre: u32,
    },
}

/// The fixed-point parameters of an `Interp`, chosen by `quantize`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InterpParams {
    /// Fourier form: each corner's series value is floor-shifted by this much before the
    /// weights are applied (0 for a grid); it then fits 32 bits.
    pub pre: u32,
    /// Fourier form: a corner's series sum needs 64 bits.
    pub wide_corner: bool,
    /// The weighted sum of the corners needs 64 bits (it does not fit in 32).
    pub wide: bool,
    /// The weighted sum is floor-shifted by this much (at most the weight bits), keeping as
    /// many of its fraction bits as fit 31 bits.
    pub post: u32,
}

/// The fixed-point constants of a `DiskLimit`, chosen by `quantize` (numeric contract,
/// "disklimit").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DiskParams {
    pub mode: DiskMode,
    /// Common fraction bits both operands are brought to.
    pub f: i32,
    /// The radius, raw with `fr` fraction bits (15 bits wide in `Narrow`, 31 in `Wide`).
    pub r_raw: i64,
    pub fr: i32,
    /// `Wide`: the vector is limited when `X^2 + Y^2 > r2` (u64, `2f` fraction bits).
    pub r2: u64,
    /// `Wide`: fraction bits of `w = 1/|v|`.
    pub fw: i32,
}

/// How a disk limit computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiskMode {
    /// 16-bit normalized operands and a 16-bit reciprocal square root (32-bit products).
    Narrow,
    /// 32-bit operands, a 64-bit sum of squares and a Q30 reciprocal square root (64-bit
    /// products).
    Wide,
}

impl DiskMode {
    /// Fraction bits of the scale factor (`Part 2`).
    pub fn scale_frac(self) -> i32 {
        match self {
            DiskMode::Narrow => 15,
            DiskMode::Wide => 30,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum AxisKind {
    /// `start + k * step`, `k in 0..len`, clamped at both ends.
    Linear { start: f64, step: f64 },
    /// `offset + k * 2pi/(period len)` electrical rad, `k in 0..len`, periodic with
    /// `2pi/period` (a quantity whose harmonics are all multiples of `period` is stored over
    /// one such period).
    Angle { offset: f64, period: u32 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub name: String,
    pub unit: &'static str,
    pub kind: AxisKind,
    pub len: usize,
}

/// How a table is stored, quantized. `Interp` semantics are per representation.
#[derive(Clone, Debug, PartialEq)]
pub enum TableRepr {
    /// Node values on the full grid of the table's axes, row-major (last axis fastest).
    Grid {
        /// Storage format (width 8, 16 or 32).
        fmt: Format,
        raw: Vec<i64>,
    },
    /// At every node of the (current) axes, a mean and harmonics in the rotor angle:
    /// `mean + sum_h a_h cos(k_h phi) + b_h sin(k_h phi)`, `phi` the angle from the table's
    /// angle origin. The record of a node is `[mean, a_1, b_1, a_2, b_2, ...]`, without
    /// `b` for a harmonic marked `cos_only` (the Nyquist harmonic of the samples).
    Fourier {
        harmonics: Vec<Harmonic>,
        /// Angle of phi = 0 (the FEA's first sample), electrical rad.
        origin: f64,
        mean_fmt: Format,
        harm_fmt: Format,
        /// Records, node after node (row-major over the axes).
        raw: Vec<i64>,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Harmonic {
    pub k: u32,
    pub cos_only: bool,
}

impl TableRepr {
    /// Values per node record.
    pub fn record(&self) -> usize {
        match self {
            TableRepr::Grid { .. } => 1,
            TableRepr::Fourier { harmonics, .. } => {
                1 + harmonics
                    .iter()
                    .map(|h| if h.cos_only { 1 } else { 2 })
                    .sum::<usize>()
            }
        }
    }
    /// Bytes of storage.
    pub fn bytes(&self) -> usize {
        match self {
            TableRepr::Grid { fmt, raw } => raw.len() * fmt.width as usize / 8,
            TableRepr::Fourier {
                mean_fmt,
                harm_fmt,
                raw,
                ..
            } => {
                let r = self.record();
                let nodes = raw.len() / r;
                nodes * (mean_fmt.width as usize + (r - 1) * harm_fmt.width as usize) / 8
            }
        }
    }
    /// The number of basis values an `Interp` of this table takes.
    pub fn basis_len(&self) -> usize {
        self.record() - 1
    }
}

/// What the table's representation costs in accuracy, measured by `compress` against the
/// model (engineering units).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct TableError {
    /// A bound on |table - model| anywhere in the table's domain (what enters the error
    /// analysis).
    pub bound: f64,
    /// Largest and RMS error at the FEA nodes and samples.
    pub node_max: f64,
    pub node_rms: f64,
    /// Largest error on held-out samples (refitted without them): every other angle sample,
    /// and every other current node. `None` where the held-out fit is not defined.
    pub held_out_theta: Option<f64>,
    pub held_out_current: Option<f64>,
    /// Largest error between the current nodes, against the model's C1 spline in current,
    /// at every FEA angle sample: at the cell midpoints, and anywhere on a lattice of 4 x 4 points
    /// per cell (nodes and midpoints included). Reported, not yet the budget's criterion.
    /// `None` where not measured (no current axis, or a program read from text without it).
    pub midpoint_max: Option<f64>,
    pub between_max: Option<f64>,
    /// The model quantity's largest |value|, for relative figures.
    pub max_abs: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub name: String,
    pub unit: &'static str,
    /// Provenance for the emitted comment: FEA file, derivation, scaling.
    pub doc: String,
    pub axes: Vec<AxisId>,
    pub repr: TableRepr,
    pub error: TableError,
    /// What was chosen and why (for the report): e.g. "Fourier 0,6,12 (16/8 bit)".
    pub choice: String,
    /// The model quantity it stores (`linc_dd_per_ts`), and the constant first current
    /// coordinate it is sliced at, if any.
    pub quantity: String,
    pub slice: Option<f64>,
}

impl Table {
    pub fn bytes(&self) -> usize {
        self.repr.bytes()
    }
}

/// An input port.
#[derive(Clone, Debug, PartialEq)]
pub struct Port {
    pub name: String,
    pub unit: &'static str,
    pub ty: Ty,
    /// Declared range, engineering units (the program clamps to it).
    pub lo: f64,
    pub hi: f64,
    pub doc: String,
    /// The node that reads it.
    pub node: V,
}

#[derive(Clone, Debug, PartialEq)]
pub struct StateVar {
    pub name: String,
    pub unit: &'static str,
    pub lo: f64,
    pub hi: f64,
    /// Value after reset, engineering units.
    pub init: f64,
    pub doc: String,
    /// The node that reads it.
    pub node: V,
    /// The node whose value is stored for the next step.
    pub next: V,
    /// The budget its next value is held to.
    pub budget: BudgetKind,
}

/// Which budget an output's bound is held to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BudgetKind {
    Voltage,
    Torque,
    Current,
    ModelCurrent,
    /// Not budgeted (an output that is a copy of a state or an input).
    None,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    pub name: String,
    pub doc: String,
    pub value: V,
    pub budget: BudgetKind,
}

/// The error budget, engineering units (`[budget]` in the spec): the largest error of the
/// fixed-point arithmetic, one step, against the same model in exact arithmetic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    pub voltage: f64,
    pub torque: f64,
    pub current: f64,
    pub model_current: f64,
}

impl Budget {
    pub fn of(&self, k: BudgetKind) -> Option<f64> {
        match k {
            BudgetKind::Voltage => Some(self.voltage),
            BudgetKind::Torque => Some(self.torque),
            BudgetKind::Current => Some(self.current),
            BudgetKind::ModelCurrent => Some(self.model_current),
            BudgetKind::None => None,
        }
    }
}

/// What the target makes cheap, from its profile.
#[derive(Clone, Debug, PartialEq)]
pub struct Costs {
    /// Target name, for messages.
    pub target: String,
    /// Signal word length (16 or 32).
    pub word_bits: u32,
    /// A 32x32 -> 64 multiply instruction exists (else products must fit 32 bits).
    pub mul_64: bool,
}

/// The most fraction bits a product gives up to keep its high word (`Program::mul_hi`).
pub const MUL_HI_LOSS: i32 = 3;

/// A whole controller step.
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    pub name: String,
    /// Symbol prefix for emitted code.
    pub prefix: String,
    pub costs: Costs,
    pub budget: Budget,
    /// Locations and corner weights are in units of `2^-weight_bits` (chosen by `quantize`).
    pub weight_bits: u32,
    /// How sines and cosines are computed (chosen by `quantize`).
    pub trig: TrigMode,
    /// Fraction bits of the basis values a Fourier lookup reads (chosen by `quantize`):
    /// the chain's rounded, to 16-bit words with `Lerp16`, to 32-bit ones with `Taylor32`.
    pub basis_frac: i32,
    /// How disk limits compute (chosen by `quantize`).
    pub disk: DiskMode,
    /// A product of two 32-bit words keeps its high word (a shift of 32: one `SMULL` on a
    /// Cortex-M4, no shift) where that costs at most [`MUL_HI_LOSS`] fraction bits of the
    /// best format (chosen by `quantize`).
    pub mul_hi: bool,
    /// Provenance: spec and table files, for comments.
    pub provenance: Vec<String>,
    pub inputs: Vec<Port>,
    pub states: Vec<StateVar>,
    pub outputs: Vec<Output>,
    pub nodes: Vec<Node>,
    pub axes: Vec<Axis>,
    pub tables: Vec<Table>,
}

impl Program {
    /// The format of the basis values a Fourier lookup reads.
    pub fn basis_format(&self) -> Format {
        match (self.trig, self.basis_frac) {
            (TrigMode::Lerp16, f) => Format::new(16, f),
            (TrigMode::Taylor32, f) if f <= 15 => Format::new(16, f),
            (TrigMode::Taylor32, f) => Format::new(32, f),
        }
    }
    pub fn fmt(&self, v: V) -> Format {
        self.nodes[v]
            .fmt
            .expect("fixed-point formats are chosen before the program is read")
    }
    pub fn info(&self, v: V) -> Info {
        self.nodes[v]
            .info
            .expect("ranges are analysed before the program is read")
    }
    /// Storage format of state variable `k` (the format of its reading node).
    pub fn state_fmt(&self, k: usize) -> Format {
        self.fmt(self.states[k].node)
    }
    pub fn table_bytes(&self) -> usize {
        self.tables.iter().map(|t| t.bytes()).sum()
    }
    /// A printable name for node `v`: its given name, or `t{v}`.
    pub fn value_name(&self, v: V) -> String {
        match &self.nodes[v].name {
            Some(n) => n.clone(),
            None => format!("t{v}"),
        }
    }
    /// The `Loc` nodes of a `Weights` node.
    pub fn weight_locs(&self, w: V) -> &[V] {
        match &self.nodes[w].op {
            Op::Weights(l) => l,
            _ => &[],
        }
    }
}

/// Remove what no output and no next state depends on: nodes (input and state reads are
/// kept, they are ports), then tables no lookup reads and axes no table or locate uses.
/// Node, table and axis ids are renumbered in order. Run by the builder before `quantize`
/// (a product with a constant zero folds to a constant and leaves its operands dead, e.g.
/// the inductance column of a current command that never changes).
pub fn remove_dead(p: &mut Program) {
    let n = p.nodes.len();
    let mut live = vec![false; n];
    let mut stack: Vec<V> = p.outputs.iter().map(|o| o.value).collect();
    stack.extend(p.states.iter().flat_map(|s| [s.node, s.next]));
    stack.extend(p.inputs.iter().map(|i| i.node));
    while let Some(v) = stack.pop() {
        if !live[v] {
            live[v] = true;
            stack.extend(p.nodes[v].op.operands());
        }
    }
    let mut map = vec![usize::MAX; n];
    let mut nodes = Vec::with_capacity(n);
    for (v, node) in std::mem::take(&mut p.nodes).into_iter().enumerate() {
        if live[v] {
            map[v] = nodes.len();
            nodes.push(node);
        }
    }
    for node in &mut nodes {
        for x in node.op.operands_mut() {
            *x = map[*x];
        }
    }
    p.nodes = nodes;
    for o in &mut p.outputs {
        o.value = map[o.value];
    }
    for s in &mut p.states {
        s.node = map[s.node];
        s.next = map[s.next];
    }
    for i in &mut p.inputs {
        i.node = map[i.node];
    }
    // tables
    let mut tmap = vec![usize::MAX; p.tables.len()];
    let used_tables: Vec<bool> = (0..p.tables.len())
        .map(|t| {
            p.nodes
                .iter()
                .any(|x| matches!(x.op, Op::Interp { table, .. } if table == t))
        })
        .collect();
    let mut tables = vec![];
    for (t, tab) in std::mem::take(&mut p.tables).into_iter().enumerate() {
        if used_tables[t] {
            tmap[t] = tables.len();
            tables.push(tab);
        }
    }
    p.tables = tables;
    for node in &mut p.nodes {
        if let Op::Interp { table, .. } = &mut node.op {
            *table = tmap[*table];
        }
    }
    // axes
    let mut used_axes = vec![false; p.axes.len()];
    for t in &p.tables {
        for &a in &t.axes {
            used_axes[a] = true;
        }
    }
    for node in &p.nodes {
        if let Op::Locate { axis, .. } = node.op {
            used_axes[axis] = true;
        }
    }
    let mut amap = vec![usize::MAX; p.axes.len()];
    let mut axes = vec![];
    for (a, ax) in std::mem::take(&mut p.axes).into_iter().enumerate() {
        if used_axes[a] {
            amap[a] = axes.len();
            axes.push(ax);
        }
    }
    p.axes = axes;
    for t in &mut p.tables {
        for a in &mut t.axes {
            *a = amap[*a];
        }
    }
    for node in &mut p.nodes {
        if let Op::Locate { axis, .. } = &mut node.op {
            *axis = amap[*axis];
        }
    }
}
