//! pmsmc-sim: what pmsmc's controllers are measured against, kept apart from the compiler.
//!
//! - [`plant`]: the independent plant, built from the raw FEA map (`pmsmc::model::FluxMap`)
//!   only, never from the controller's tables or the IR;
//! - [`drive`]: the one closed-loop driver of a compiled program (run by the exact
//!   interpreter) on that plant, with the sensor and inverter models of the spec, and the
//!   closed-loop golden-vector trace;
//! - [`scenario`]: the closed-loop scenarios (`pmsmc simulate`): metrics, time series and
//!   charts as data;
//! - [`reference`]: the f64 controller written from the equations, not from the IR;
//! - [`emit`]: the back ends and the golden vectors by name, shared by the CLI and the
//!   Python package.
//!
//! Must not: be a dependency of the compiler, of build.rs users or of the proc-macro.

pub mod drive;
pub mod emit;
pub mod plant;
pub mod reference;
pub mod scenario;
