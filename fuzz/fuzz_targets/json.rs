//! The JSON front end on arbitrary bytes.
#![no_main]
mod common;
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fuzz_target!(|data: &[u8]| {
    static S: OnceLock<(pmsmc::spec::TableSource, pmsmc::spec::IngestOptions)> = OnceLock::new();
    let (src, opts) = S.get_or_init(|| common::arrays(pmsmc::spec::TableFormat::Json));
    common::check(pmsmc::ingest::parse_bytes(src, opts, 2, data));
});
