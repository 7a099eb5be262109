//! `firmware!("path/to/spec.toml")`: the whole twsbr pipeline at build time.
//!
//! The macro is thin: it resolves the path against the calling crate's manifest directory,
//! calls [`codegen::generate::generate`], and returns the firmware's items. Any problem (an
//! invalid spec, a design that does not certify, a range no format can hold) becomes a
//! `compile_error!` carrying the same diagnostics `twsbr` prints. The items also include the
//! spec through `include_bytes!`, which is what makes cargo rebuild when the spec changes.
//!
//! A user's crate writes `firmware!("spec.toml")` and gets the firmware alone. A crate that
//! drives every module from a test bench writes `firmware!("spec.toml", harness = "NAME")`
//! and gets each module's `step_words` and the `HARNESS` list behind
//! `#[cfg(feature = "NAME")]`, a feature it declares (the bundled `generated` crate does).

use std::path::PathBuf;

use codegen::generate::Harness;
use proc_macro::TokenStream;
use quote::quote;
use syn::parse::{Parse, ParseStream};
use syn::{LitStr, Token, parse_macro_input};

/// The macro's arguments: the spec's path and, optionally, `harness = "FEATURE"`.
struct Arguments {
    /// The spec's path, relative to the calling crate's `Cargo.toml`.
    spec: LitStr,
    /// The feature the harness items are gated on, when asked for.
    harness_feature: Option<LitStr>,
}

impl Parse for Arguments {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let spec: LitStr = input.parse()?;
        let mut harness_feature = None;
        if input.parse::<Option<Token![,]>>()?.is_some() && !input.is_empty() {
            let key: syn::Ident = input.parse()?;
            if key != "harness" {
                return Err(syn::Error::new(
                    key.span(),
                    format!("unknown option `{key}`: the only option is `harness = \"FEATURE\"`"),
                ));
            }
            input.parse::<Token![=]>()?;
            let feature: LitStr = input.parse()?;
            if feature.value().is_empty() {
                return Err(syn::Error::new(
                    feature.span(),
                    "`harness` names the feature its items are gated on; it cannot be empty",
                ));
            }
            harness_feature = Some(feature);
            input.parse::<Option<Token![,]>>()?;
        }
        Ok(Arguments {
            spec,
            harness_feature,
        })
    }
}

/// Expands to the firmware generated from the spec at the given path (relative to the
/// calling crate's `Cargo.toml`); `harness = "FEATURE"` adds the test-bench entry points
/// behind that feature.
#[proc_macro]
pub fn firmware(input: TokenStream) -> TokenStream {
    let arguments = parse_macro_input!(input as Arguments);
    let relative = arguments.spec.value();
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
    let feature = arguments.harness_feature.as_ref().map(LitStr::value);
    let harness = feature
        .as_deref()
        .map_or(Harness::Omitted, Harness::Feature);
    let items = generated.items(harness);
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
