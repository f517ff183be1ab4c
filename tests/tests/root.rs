//! The cross-crate tests: the interpreter against the C (FFI), the Rust (macro), the f64 reference and the independent plant.
//!
//! One test binary: each file beside this one is a module of it.

mod back_emf;
mod differential;
mod drive;
mod f32_backend;
mod grid_nodes;
mod mtpa;
mod reference_bound;
mod scenarios;
