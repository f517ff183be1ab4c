//! The spec loader on arbitrary text (the table file it names must exist to get further:
//! seeds from the example spec name it by absolute path).
#![no_main]
mod common;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let path = common::root().join("examples/pm270l8/pmsmc.toml");
        if let Err(d) = pmsmc::spec::parse_all(text, &path) {
            assert_eq!(d.kind, pmsmc::error::Kind::Input, "{d}");
            assert!(!d.to_string().contains('\n'), "{d}");
        }
    }
});
