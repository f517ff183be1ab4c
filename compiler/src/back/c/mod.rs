//! C99 back end: a quantized [`Program`] as one header and one source file.
//!
//! Owns: the C spelling of the numeric contract (`docs/numeric-contract.md`): 64-bit
//! intermediates, saturation to the node width, floor shifts written portably, no undefined
//! behaviour (clean under `-fsanitize=undefined,integer`), `stdint.h` only, no floating point.
//! Must not: re-derive formats or constants; it prints what `quantize` chose.
//!
//! The emitted API, for a program with prefix `foo`:
//! - `foo_inputs_t`, `foo_outputs_t`, `foo_state_t`: one field per input port, output and
//!   state variable, in IR order, named like them; `int32_t` (`int16_t` for 16-bit words)
//!   for fixed-point values, `uint32_t` for binary angles. Each field is documented (unit,
//!   Q format, LSB, range); `FOO_IN_<FIELD>_FRAC`, `FOO_OUT_<FIELD>_FRAC` and
//!   `FOO_STATE_<FIELD>_FRAC` give the fraction bits of every fixed-point field, and the
//!   X-macros `FOO_INPUT_FIELDS(X)`, `FOO_OUTPUT_FIELDS(X)`, `FOO_STATE_FIELDS(X)` list
//!   the fields as `X(name, c_type, frac)` (for logging and generic harnesses).
//! - `void foo_reset(foo_state_t *s);` and
//!   `void foo_step(foo_state_t *s, const foo_inputs_t *in, foo_outputs_t *out);`.
//!
//! The skeletons of both files are askama templates (`compiler/templates/c/`); the API,
//! tables and helpers are filled in by [`writer`], the step body (the shared lowering, one
//! comment and its statements per node) is printed by [`print`], which the f32 C back end
//! ([`crate::back::cf32`]) prints its float lowering with too.

pub(crate) mod print;
pub(crate) mod writer;

use crate::error::Result;
use crate::ir::Program;

/// What the C back end can be asked to do differently.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Options {
    /// Symbol and file prefix; `None` uses the program's own (`Program::prefix`).
    pub prefix: Option<String>,
}

/// The two emitted files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CFiles {
    /// `<prefix>.h`
    pub header_name: String,
    pub header: String,
    /// `<prefix>.c`
    pub source_name: String,
    pub source: String,
}

/// Emit `p` (quantized) as C99. Fails only on a program the C back end cannot express
/// (word or table width it has no type for, an unquantized node): an internal error.
pub fn write(p: &Program, opts: &Options) -> Result<CFiles> {
    writer::Writer::new(p, opts)?.finish()
}
