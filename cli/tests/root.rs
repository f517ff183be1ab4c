//! The `pmsmc` command line's tests, run against the built binary; the HLS C simulation, the bad-input catalog and `pmsmc ir`.
//!
//! One test binary: each file beside this one is a module of it.

mod bad_inputs;
mod cli;
mod hls_backend;
mod ir_cli;
mod simulate_cli;
mod vectors_cli;
mod verilog_backend;
