//! The FEMAG front end (parse, dq transform, grid assembly) on arbitrary text.
#![no_main]
mod common;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let _ = pmsmc::ingest::parse_femag(std::path::Path::new("fuzz.BATCH"), &text);
    let (src, opts) = common::femag();
    common::check(pmsmc::ingest::parse_bytes(src, opts, 4, data));
});
