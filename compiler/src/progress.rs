//! The progress of a compile, for a caller that shows it (the command line's bar).
//!
//! Owns: the events a compile reports as it goes ([`Event`]) and the trait that receives
//! them ([`Progress`]). Must not: draw, print, time or depend on anything (a firmware
//! build.rs compiles this crate; what to show, and when, is the caller's).

/// What a compile is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event<'a> {
    /// A stage begins: "reading the tables", "deriving the behavior model", "choosing the
    /// tables", "quantizing".
    Stage(&'a str),
    /// The candidate representations of table `name` are being measured: current grid
    /// `done` of `total` (the FEA's and the coarser ones).
    Table {
        name: &'a str,
        done: usize,
        total: usize,
    },
}

/// Receives the [`Event`]s of a compile, on the compiling thread, in order.
pub trait Progress {
    fn event(&self, e: Event<'_>);
}

/// Shows nothing (what [`crate::compile`] reports to).
pub struct Silent;

impl Progress for Silent {
    fn event(&self, _: Event<'_>) {}
}
