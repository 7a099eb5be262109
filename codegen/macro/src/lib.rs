//! `firmware!("path/to/spec.toml")`: the whole twsbr pipeline at build time.
//!
//! The macro is thin: it resolves the path against the calling crate's manifest directory,
//! calls [`codegen::generate::generate`], and returns the firmware's items. Any problem (an
//! invalid spec, a design that does not certify, a range no format can hold) becomes a
//! `compile_error!` carrying the same diagnostics `twsbr` prints. The items also include the
//! spec through `include_bytes!`, which is what makes cargo rebuild when the spec changes.

use std::path::PathBuf;

use proc_macro::TokenStream;
use quote::quote;
use syn::{LitStr, parse_macro_input};

/// Expands to the firmware generated from the spec at the given path (relative to the
/// calling crate's `Cargo.toml`).
#[proc_macro]
pub fn firmware(input: TokenStream) -> TokenStream {
    let literal = parse_macro_input!(input as LitStr);
    let relative = literal.value();
    let manifest = std::env::var("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_default();
    let path = manifest.join(&relative);
    let fail = |message: String| -> TokenStream {
        let message = format!("twsbr firmware!({relative:?}):\n{message}");
        quote!(compile_error!(#message);).into()
    };
    let spec = match model_spec::Spec::load(&path) {
        Ok(spec) => spec,
        Err(diagnostics) => return fail(diagnostics.to_string()),
    };
    let generated = match codegen::generate::generate(&spec) {
        Ok(generated) => generated,
        Err(error) => return fail(error.to_string()),
    };
    let items = generated.items;
    let tracked = path.display().to_string();
    let hash = generated.spec_sha256;
    quote! {
        /// The spec this firmware was generated from (tracked so that editing it rebuilds).
        #[doc = concat!("SHA-256 `", #hash, "`.")]
        pub const SPEC_TOML: &[u8] = include_bytes!(#tracked);
        #items
    }
    .into()
}
