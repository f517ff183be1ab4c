//! The CSV front end and the grid assembly on arbitrary bytes.
#![no_main]
mod common;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (src, opts) = common::csv();
    common::check(pmsmc::ingest::parse_bytes(src, opts, 4, data));
});
