//! The emitted header's field lists, read from its X-macros
//! (`FOO_INPUT_FIELDS(X)`, `FOO_OUTPUT_FIELDS(X)`, `FOO_STATE_FIELDS(X)`, each line
//! `X(name, c_type, frac)`): the harness and the vectors are typed from them, so a build
//! whose fields are `float` needs nothing else.

use crate::error::{err, Result};

/// The C type of a field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CType {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
}

impl CType {
    pub fn parse(s: &str) -> Option<CType> {
        Some(match s {
            "int8_t" => CType::I8,
            "int16_t" => CType::I16,
            "int32_t" => CType::I32,
            "int64_t" => CType::I64,
            "uint8_t" => CType::U8,
            "uint16_t" => CType::U16,
            "uint32_t" => CType::U32,
            "uint64_t" => CType::U64,
            "float" => CType::F32,
            "double" => CType::F64,
            _ => return None,
        })
    }
    pub fn bytes(self) -> usize {
        match self {
            CType::I8 | CType::U8 => 1,
            CType::I16 | CType::U16 => 2,
            CType::I32 | CType::U32 | CType::F32 => 4,
            CType::I64 | CType::U64 | CType::F64 => 8,
        }
    }
    pub fn is_float(self) -> bool {
        matches!(self, CType::F32 | CType::F64)
    }
    /// The range of an integer type.
    pub fn int_range(self) -> Option<(i128, i128)> {
        let b = 8 * self.bytes() as u32;
        match self {
            CType::I8 | CType::I16 | CType::I32 | CType::I64 => {
                Some((-(1i128 << (b - 1)), (1i128 << (b - 1)) - 1))
            }
            CType::U8 | CType::U16 | CType::U32 | CType::U64 => Some((0, (1i128 << b) - 1)),
            CType::F32 | CType::F64 => None,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    pub ty: CType,
}

/// The three field lists of one emitted header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Api {
    pub prefix: String,
    pub inputs: Vec<Field>,
    pub outputs: Vec<Field>,
    pub states: Vec<Field>,
}

impl Api {
    /// Read the X-macros of the header of `prefix`.
    pub fn parse(header: &str, prefix: &str) -> Result<Api> {
        let uc = prefix.to_ascii_uppercase();
        let list = |what: &str| -> Result<Vec<Field>> {
            let start = format!("#define {uc}_{what}_FIELDS(X)");
            let mut lines = header.lines().skip_while(|l| !l.starts_with(&start));
            let first = match lines.next() {
                Some(l) => l,
                None => return err(format!("the header has no {start}")),
            };
            let mut fields = vec![];
            let mut more = first.trim_end().ends_with('\\');
            for line in lines {
                if !more {
                    break;
                }
                more = line.trim_end().ends_with('\\');
                let body = line.trim().trim_end_matches('\\').trim();
                let inner = body
                    .strip_prefix("X(")
                    .and_then(|b| b.strip_suffix(')'))
                    .ok_or_else(|| {
                        crate::error::Error(format!("{start}: cannot read '{}'", line.trim()))
                    })?;
                let parts: Vec<&str> = inner.split(',').map(str::trim).collect();
                if parts.len() != 3 {
                    return err(format!(
                        "{start}: expected X(name, c_type, frac) in '{body}'"
                    ));
                }
                let ty = CType::parse(parts[1]).ok_or_else(|| {
                    crate::error::Error(format!(
                        "{start}: field {}: unsupported C type '{}'",
                        parts[0], parts[1]
                    ))
                })?;
                fields.push(Field {
                    name: parts[0].to_string(),
                    ty,
                });
            }
            Ok(fields)
        };
        Ok(Api {
            prefix: prefix.to_string(),
            inputs: list("INPUT")?,
            outputs: list("OUTPUT")?,
            states: list("STATE")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: &str = "#define FOO_INPUT_FIELDS(X) \\\n    X(id, int32_t, 23) \\\n    X(theta, uint32_t, 0)\n\
                     #define FOO_OUTPUT_FIELDS(X) \\\n    X(vd, float, 0)\n\
                     #define FOO_STATE_FIELDS(X) \\\n    X(a, int16_t, 10) \\\n    X(b, double, 0)\n\
                     typedef struct { int32_t id; } foo_inputs_t;\n";

    #[test]
    fn reads_the_field_lists() {
        let a = Api::parse(H, "foo").unwrap();
        let names = |v: &[Field]| v.iter().map(|f| (f.name.clone(), f.ty)).collect::<Vec<_>>();
        assert_eq!(
            names(&a.inputs),
            vec![("id".into(), CType::I32), ("theta".into(), CType::U32)]
        );
        assert_eq!(names(&a.outputs), vec![("vd".into(), CType::F32)]);
        assert_eq!(
            names(&a.states),
            vec![("a".into(), CType::I16), ("b".into(), CType::F64)]
        );
    }

    #[test]
    fn refuses_what_it_cannot_read() {
        assert!(Api::parse(H, "bar").is_err());
        assert!(Api::parse(&H.replace("int16_t", "long"), "foo").is_err());
        assert!(Api::parse(&H.replace("X(vd, float, 0)", "X(vd float)"), "foo").is_err());
    }
}
