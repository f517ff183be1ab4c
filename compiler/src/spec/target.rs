//! Target profiles: the files in `targets/`, embedded in the compiler so that a spec anywhere on
//! disk can name them.

use crate::error::{Diagnostic, Result};
use serde::Deserialize;

/// The embedded profile files, by name.
const PROFILE_FILES: &[(&str, &str)] = &[
    ("cortex-m0", include_str!("../../../targets/cortex-m0.toml")),
    ("cortex-m4", include_str!("../../../targets/cortex-m4.toml")),
    ("host", include_str!("../../../targets/host.toml")),
];

/// One target profile (`targets/<name>.toml`).
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub name: String,
    pub description: String,
    /// Signal word length: 16 or 32.
    pub word_bits: u32,
    /// The CPU has a 32x32 -> 64 multiply instruction.
    pub mul_64: bool,
    pub hardware_divide: bool,
    pub fpu: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    name: String,
    description: String,
    word_bits: u32,
    mul_64: bool,
    hardware_divide: bool,
    fpu: bool,
}

/// The names of the embedded profiles, sorted.
pub fn profile_names() -> Vec<&'static str> {
    PROFILE_FILES.iter().map(|(n, _)| *n).collect()
}

/// The embedded profile `name`, or `Ok(None)` if there is no such profile. An embedded file
/// that does not parse is an internal error (the unit tests check every one).
pub fn profile(name: &str) -> Result<Option<Profile>> {
    let Some((_, text)) = PROFILE_FILES.iter().find(|(n, _)| *n == name) else {
        return Ok(None);
    };
    let raw: RawProfile = toml::from_str(text).map_err(|e| {
        Diagnostic::internal(format!(
            "embedded target profile `{name}` is invalid: {}",
            e.message()
        ))
    })?;
    if raw.name != name || !(raw.word_bits == 16 || raw.word_bits == 32) {
        return Err(Diagnostic::internal(format!(
            "embedded target profile `{name}` is inconsistent (name `{}`, word_bits {})",
            raw.name, raw.word_bits
        )));
    }
    Ok(Some(Profile {
        name: raw.name,
        description: raw.description,
        word_bits: raw.word_bits,
        mul_64: raw.mul_64,
        hardware_divide: raw.hardware_divide,
        fpu: raw.fpu,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_profile_parses() {
        for name in profile_names() {
            let p = profile(name).expect("valid profile").expect("present");
            assert_eq!(p.name, name);
            assert_eq!(p.word_bits, 32);
        }
        let m0 = profile("cortex-m0").expect("valid").expect("present");
        assert!(!m0.mul_64 && !m0.hardware_divide && !m0.fpu);
        let m4 = profile("cortex-m4").expect("valid").expect("present");
        assert!(m4.mul_64 && m4.hardware_divide && m4.fpu);
        assert_eq!(profile("z80").expect("no error"), None);
    }
}
