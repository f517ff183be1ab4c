//! The fixed-point IR: one typed dataflow program per controller step.
//!
//! Owns: the program's types. A [`Program`] is a list of [`Node`]s in topological order
//! (every operand refers to an earlier node), plus the ports (inputs, outputs, state), the
//! interpolation axes and the tables. Each value carries its type: a fixed-point
//! [`Format`], the binary angle, or a table location ([`Ty::Loc`]).
//!
//! Life cycle: `build` (front of the middle end) creates a program whose fixed-point formats
//! are not chosen yet ([`Node::fmt`] is `None`); `quantize` propagates value ranges and
//! error bounds from the declared input ranges, chooses every format and the derived
//! constants (locate parameters, table storage) and fills [`Node::info`]. After that the
//! program is final: the interpreter and the back ends only read it, and may trust it
//! (`quantize` checks what they rely on).
//!
//! The bit-level meaning of every op is the numeric contract, `docs/numeric-contract.md`.
//! Must not: do I/O, or know about any back end.

mod format;

pub use format::*;

/// Index of a node in [`Program::nodes`].
pub type V = usize;
pub type AxisId = usize;
pub type TableId = usize;

/// The type of a value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ty {
    /// A signed fixed-point number (format chosen by `quantize`).
    Fixed,
    /// A binary angle: `u32`, 2^32 = one electrical revolution.
    Angle,
    /// A location on an axis: segment index and interpolation weight.
    Loc,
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
    /// Product with a rounding shift to the node's format.
    Mul(V, V),
    /// Clamp to constant bounds (engineering units; quantized inwards).
    Clamp {
        x: V,
        lo: f64,
        hi: f64,
    },
    /// `if a > b { then } else { otherwise }`, exact comparison.
    Select {
        a: V,
        b: V,
        then: V,
        otherwise: V,
    },
    /// `1 / sqrt(x)` for `x > 0`, by the contract's normalize-seed-Newton algorithm.
    Rsqrt(V),
    /// Locate a value on an axis: `Fixed` input for a linear axis, `Angle` for an angle axis.
    Locate {
        axis: AxisId,
        x: V,
        params: Option<LocateParams>,
    },
    /// Multilinear interpolation of a table; one `Loc` per table axis, in the table's order.
    Interp {
        table: TableId,
        locs: Vec<V>,
    },
    /// Limit the vector `(x, y)` to the disk of radius `r` (engineering units), keeping its
    /// direction: `(x, y) * min(1, r / |(x, y)|)`. Result: a `Pair` in the node's format.
    DiskLimit {
        x: V,
        y: V,
        r: f64,
        params: Option<DiskParams>,
    },
    /// Component `k` of a `Pair`: 0 and 1 the limited vector, in the pair's format; 2 the
    /// scale factor `min(1, r/|v|)` in `Q1.(word_bits-2)`.
    Part(V, u8),
}

impl Op {
    pub fn operands(&self) -> Vec<V> {
        match self {
            Op::Input(_) | Op::State(_) | Op::Const(_) => vec![],
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) => vec![*a, *b],
            Op::Neg(a) | Op::Rsqrt(a) => vec![*a],
            Op::Clamp { x, .. } => vec![*x],
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => vec![*a, *b, *then, *otherwise],
            Op::Locate { x, .. } => vec![*x],
            Op::Interp { locs, .. } => locs.clone(),
            Op::DiskLimit { x, y, .. } => vec![*x, *y],
            Op::Part(a, _) => vec![*a],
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
            Op::Clamp { .. } => "clamp",
            Op::Select { .. } => "select",
            Op::Rsqrt(_) => "rsqrt",
            Op::Locate { .. } => "locate",
            Op::Interp { .. } => "interp",
            Op::DiskLimit { .. } => "disklimit",
            Op::Part(..) => "part",
        }
    }
}

/// What `quantize` proved about a node, in engineering units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Info {
    /// The node's ideal value lies in `[lo, hi]` (exact arithmetic, declared input ranges).
    pub lo: f64,
    pub hi: f64,
    /// `|fixed-point value - ideal value| <= err` (for `Loc`: in index units).
    pub err: f64,
}

/// One value of the program.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    pub op: Op,
    pub ty: Ty,
    /// Fixed-point format (`Ty::Fixed` only), chosen by `quantize`.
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
}

/// The fixed-point parameters of a `Locate` on a linear axis, chosen by `quantize` for the
/// input's format (see the numeric contract, "locate").
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LocateParams {
    Linear {
        /// Raw value of the axis start in the input's format.
        x0: i64,
        /// Raw length of the axis (`(len-1) * step`) in the input's format.
        t_max: i64,
        /// `pos = (t * k) >> shift` is the position in units of 2^-weight_bits segments.
        k: i64,
        shift: u32,
    },
    Angle {
        /// Binary angle of node 0.
        offset: u32,
    },
}

/// The fixed-point constants of a `DiskLimit`, chosen by `quantize` (numeric contract,
/// "disklimit").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiskParams {
    /// Common fraction bits both operands are rounded to before squaring.
    pub f: i32,
    /// The vector is limited when `X^2 + Y^2 > r2` (raw, `2f` fraction bits, u64).
    pub r2: u64,
    /// Fraction bits of `w = rsqrt(X^2 + Y^2)`.
    pub fw: i32,
    /// The radius, raw with `fr` fraction bits.
    pub r_raw: i64,
    pub fr: i32,
}

#[derive(Clone, Debug, PartialEq)]
pub enum AxisKind {
    /// `start + k * step`, `k in 0..len`, clamped at both ends.
    Linear { start: f64, step: f64 },
    /// `offset + k * 2pi/len` electrical rad, periodic.
    Angle { offset: f64 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub name: String,
    pub unit: &'static str,
    pub kind: AxisKind,
    pub len: usize,
}

/// How a table is stored. Compressed forms (Fourier series in theta, packed values,
/// symmetric folds) will be further variants; `Interp` semantics are per representation.
#[derive(Clone, Debug, PartialEq)]
pub enum TableRepr {
    /// Node values on the full grid, row-major over the table's axes (last axis fastest).
    Grid {
        /// Engineering values.
        values: Vec<f64>,
        /// Storage format, chosen by `quantize`.
        fmt: Option<Format>,
        /// Quantized values (raw), filled by `quantize`.
        raw: Vec<i64>,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub name: String,
    pub unit: &'static str,
    /// Provenance for the emitted comment: FEA file, derivation, scaling.
    pub doc: String,
    pub axes: Vec<AxisId>,
    pub repr: TableRepr,
}

impl Table {
    pub fn len(&self) -> usize {
        match &self.repr {
            TableRepr::Grid { values, .. } => values.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Bytes of storage once quantized.
    pub fn bytes(&self) -> usize {
        match &self.repr {
            TableRepr::Grid { values, fmt, .. } => {
                values.len() * fmt.map(|f| f.width as usize / 8).unwrap_or(0)
            }
        }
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
}

#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    pub name: String,
    pub doc: String,
    pub value: V,
}

/// A whole controller step.
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    pub name: String,
    /// Symbol prefix for emitted code.
    pub prefix: String,
    /// Signal word length (16 or 32).
    pub word_bits: u32,
    /// Table storage bits.
    pub table_bits: u32,
    /// Interpolation weights are `u` in `[0, 2^weight_bits]`.
    pub weight_bits: u32,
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
}
