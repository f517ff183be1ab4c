//! `pmsmc_macros::controller!("pmsmc.toml")`: compiles a pmsmc spec at build time and
//! expands to the controller module the Rust back end emits (`pub mod <prefix> { ... }`).
//!
//! ```ignore
//! pmsmc_macros::controller!("pmsmc.toml"); // relative to the crate's Cargo.toml
//! let mut s = pm270::State::reset();
//! let out = pm270::step(&mut s, &inputs);
//! ```
//!
//! The calling crate depends on `pmsmc-runtime`, which the emitted code calls. The path is
//! relative to the calling crate's `CARGO_MANIFEST_DIR`. Every error (a bad spec, bad
//! tables) becomes a `compile_error!` with the diagnostic's text, at the macro call; the
//! macro never panics. The expansion also holds `include_bytes!` of the spec and the table
//! file, so cargo rebuilds the crate when either changes.
//!
//! Owns: only the glue from the literal to `pmsmc::compile` and `pmsmc::back::rust::tokens`.

extern crate proc_macro;

use proc_macro2::{Span, TokenStream};
use quote::quote;
use std::path::PathBuf;

/// Expand a pmsmc spec into its controller module. See the crate documentation.
#[proc_macro]
pub fn controller(input: proc_macro::TokenStream) -> proc_macro::TokenStream {
    expand(input.into()).into()
}

fn expand(input: TokenStream) -> TokenStream {
    let lit: syn::LitStr = match syn::parse2(input) {
        Ok(l) => l,
        Err(e) => {
            return error(
                e.span(),
                &format!("{e}: expected the spec path, e.g. `controller!(\"pmsmc.toml\")`"),
            )
        }
    };
    let span = lit.span();
    let rel = PathBuf::from(lit.value());
    let path = match std::env::var_os("CARGO_MANIFEST_DIR") {
        Some(dir) if rel.is_relative() => PathBuf::from(dir).join(&rel),
        _ => rel,
    };
    // `pmsmc::compile` reports errors as values; a panic in it would be a bug, but it must
    // still not turn into an opaque "proc macro panicked".
    let compiled = std::panic::catch_unwind(|| pmsmc::compile(&path));
    let c = match compiled {
        Ok(Ok(c)) => c,
        Ok(Err(d)) => return error(span, &d.located_message()),
        Err(_) => {
            return error(
                span,
                &format!(
                    "internal error: pmsmc panicked compiling {}",
                    path.display()
                ),
            )
        }
    };
    let module = pmsmc::back::rust::tokens(&c.program, &Default::default());
    let tracked = c.spec.inputs().into_iter().map(|f| {
        let f = std::fs::canonicalize(&f).unwrap_or(f);
        let f = f.to_string_lossy().into_owned();
        quote! { const _: &[u8] = include_bytes!(#f); }
    });
    quote! {
        #module
        #(#tracked)*
    }
}

fn error(span: Span, msg: &str) -> TokenStream {
    quote::quote_spanned! { span => ::core::compile_error!(#msg); }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expands_the_example_with_rebuild_tracking() {
        let t = expand(quote!("../examples/pm270l8/pmsmc.toml")).to_string();
        assert!(t.contains("pub mod pm270"), "{}", &t[..t.len().min(500)]);
        assert!(!t.contains("compile_error"));
        let tracked: Vec<&str> = t
            .match_indices("include_bytes")
            .map(|(i, _)| &t[i..])
            .collect();
        assert_eq!(tracked.len(), 2);
        assert!(tracked[0].contains("pmsmc.toml") && tracked[1].contains("psidq_theta.csv"));
    }

    #[test]
    fn errors_become_compile_errors() {
        let t = expand(quote!("no/such/spec.toml")).to_string();
        assert!(
            t.contains("compile_error") && t.contains("spec.toml"),
            "{t}"
        );
        // the compiler adds its own "error: "
        assert!(!t.contains("error:"), "{t}");
        let t = expand(quote!(42)).to_string();
        assert!(
            t.contains("compile_error") && t.contains("expected the spec path"),
            "{t}"
        );
        let t = expand(quote!()).to_string();
        assert!(t.contains("compile_error"), "{t}");
    }
}
