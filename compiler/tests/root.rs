//! The compiler library's tests: front ends, the IR, the back ends and the build.rs API.
//!
//! One test binary: each file beside this one is a module of it.

mod build_api;
mod c_backend;
mod filetests;
mod formats;
mod ingest;
mod pipeline;
mod properties;
mod qemu_m4;
mod rsqrt_bound;
mod rust_backend;
// the emitted snapshots are whole APIs, most of which this test does not call
#[allow(dead_code)]
mod rust_backend_exec;
mod snapshots;
mod spec_errors;
mod structure;
mod verilog_graph;
