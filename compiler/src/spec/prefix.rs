//! The symbol prefix (`controller.prefix`): what the C, C++ and Rust back ends can use as the
//! start of every emitted name and as a file and module name.
//!
//! Owns: the keyword lists, the C standard's reserved names and headers, the length limit.
//! Must not: know the rest of the spec.

const C_KEYWORDS: &[&str] = &[
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "alignas",
    "alignof",
    "bool",
    "constexpr",
    "false",
    "nullptr",
    "static_assert",
    "thread_local",
    "true",
    "typeof",
    "typeof_unqual",
];

/// C++ keywords not already C keywords (the HLS back end emits C++).
const CPP_KEYWORDS: &[&str] = &[
    "and",
    "and_eq",
    "asm",
    "bitand",
    "bitor",
    "catch",
    "char8_t",
    "char16_t",
    "char32_t",
    "class",
    "compl",
    "concept",
    "consteval",
    "constinit",
    "const_cast",
    "co_await",
    "co_return",
    "co_yield",
    "decltype",
    "delete",
    "dynamic_cast",
    "explicit",
    "export",
    "friend",
    "mutable",
    "namespace",
    "new",
    "noexcept",
    "not",
    "not_eq",
    "operator",
    "or",
    "or_eq",
    "private",
    "protected",
    "public",
    "reinterpret_cast",
    "requires",
    "static_cast",
    "template",
    "this",
    "throw",
    "try",
    "typeid",
    "typename",
    "using",
    "virtual",
    "wchar_t",
    "xor",
    "xor_eq",
];

const RUST_KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub",
    "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "gen", "macro",
    "override", "priv", "try", "typeof", "unsized", "virtual", "yield", "union",
];

/// Why `s` cannot be the symbol prefix, or `None` if it can.
pub(super) fn prefix_problem(s: &str) -> Option<String> {
    let mut chars = s.chars();
    let first_ok = matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_');
    if !first_ok || !s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Some(format!(
            "`{s}` is not a C identifier: expected a letter or `_` followed by letters, digits \
             or `_` (e.g. \"pm270\")"
        ));
    }
    if s == "_" {
        return Some(
            "`_` alone cannot be a prefix (a Rust placeholder); choose a name".to_string(),
        );
    }
    let reserved_c = s.starts_with("__")
        || (s.starts_with('_') && s[1..].starts_with(|c: char| c.is_ascii_uppercase()));
    if reserved_c {
        return Some(format!(
            "`{s}` is reserved in C (it starts with `__` or `_` and a capital letter); choose \
             another prefix"
        ));
    }
    if C_KEYWORDS.contains(&s) || CPP_KEYWORDS.contains(&s) {
        return Some(format!("`{s}` is a C/C++ keyword; choose another prefix"));
    }
    if RUST_KEYWORDS.contains(&s) {
        return Some(format!("`{s}` is a Rust keyword; choose another prefix"));
    }
    if s.len() > MAX_PREFIX {
        return Some(format!(
            "the prefix is {} characters long, more than {MAX_PREFIX}: with the suffixes the C \
             back end adds (`_locate_linear`, 15 characters) the longest symbol must stay within \
             C99's 63 significant characters of an identifier; choose a shorter prefix",
            s.len()
        ));
    }
    if s.chars().any(|c| c.is_ascii_uppercase()) {
        return Some(format!(
            "`{s}` has capital letters: the C back end writes symbols in lower case and macros \
             in upper case, so `{s}` would become `{}`; write the prefix in lower case",
            s.to_ascii_lowercase()
        ));
    }
    if C_HEADERS.contains(&s) {
        return Some(format!(
            "`{s}.h` would shadow the C standard header <{s}.h> for code that puts the output \
             folder on its include path; choose another prefix"
        ));
    }
    if let Some(why) = c_reserved_prefix(s) {
        return Some(format!(
            "symbols `{s}_...` are reserved by the C standard ({why}); choose another prefix"
        ));
    }
    if RUST_RESERVED_MODULES.contains(&s) {
        return Some(format!(
            "`{s}` would shadow the Rust crate `{s}` in the module that includes the output; \
             choose another prefix"
        ));
    }
    None
}

/// The longest prefix: 63 significant characters (C99 5.2.4.1) less the longest suffix.
const MAX_PREFIX: usize = 48;

/// C standard library headers (C99 to C23) and the common POSIX ones: `<prefix>.h` must not
/// shadow them.
const C_HEADERS: &[&str] = &[
    "assert",
    "complex",
    "ctype",
    "errno",
    "fenv",
    "float",
    "inttypes",
    "iso646",
    "limits",
    "locale",
    "math",
    "setjmp",
    "signal",
    "stdalign",
    "stdarg",
    "stdatomic",
    "stdbit",
    "stdbool",
    "stdckdint",
    "stddef",
    "stdint",
    "stdio",
    "stdlib",
    "stdnoreturn",
    "string",
    "tgmath",
    "threads",
    "time",
    "uchar",
    "wchar",
    "wctype",
    "unistd",
    "fcntl",
    "strings",
    "pthread",
    "sched",
    "semaphore",
    "dirent",
    "poll",
    "termios",
    "syslog",
    "dlfcn",
    "regex",
    "glob",
    "libgen",
    "netdb",
    "search",
    "spawn",
    "utime",
    "memory",
    "malloc",
    "alloca",
];

/// Which reservation of the C standard (7.1.3, 7.31 "future library directions") covers
/// external names that begin with `<s>_`, if any.
fn c_reserved_prefix(s: &str) -> Option<&'static str> {
    let lower_after = |p: &str| {
        s.strip_prefix(p)
            .and_then(|r| r.chars().next())
            .is_some_and(|c| c.is_ascii_lowercase())
    };
    if lower_after("is") || lower_after("to") {
        return Some(
            "names beginning with `is` or `to` and a lower-case letter belong to <ctype.h>",
        );
    }
    if lower_after("str") || lower_after("mem") || lower_after("wcs") {
        return Some("names beginning with `str`, `mem` or `wcs` and a lower-case letter belong to <string.h>");
    }
    if s.starts_with('e') && s[1..].starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Some("its upper-case macros `E<letter or digit>...` belong to <errno.h>");
    }
    if s.starts_with("sig")
        || s.starts_with("lc_")
        || s.starts_with("prix")
        || s.starts_with("scnx")
    {
        return Some("its upper-case macros `SIG...`, `LC_...`, `PRIX...` or `SCNX...` belong to <signal.h>, <locale.h> or <inttypes.h>");
    }
    if s.starts_with("int") || s.starts_with("uint") {
        return Some("its upper-case macros `INT..._MAX`/`UINT...` and types `int..._t` belong to <stdint.h>");
    }
    if s.starts_with("atomic_")
        || s.starts_with("memory_")
        || s.starts_with("cnd_")
        || s.starts_with("mtx_")
        || s.starts_with("thrd_")
        || s.starts_with("tss_")
    {
        return Some("names beginning like this belong to <stdatomic.h> or <threads.h>");
    }
    None
}

/// Crates every Rust program can name: a module of that name shadows them.
const RUST_RESERVED_MODULES: &[&str] = &["core", "std", "alloc", "proc_macro", "test"];
