//! The whole pipeline for one spec: design, firmware programs, fixed-point compilation, and
//! the emitted `no_std` crate (for `twsbr generate`) or items (for the proc-macro), or the
//! C99 modules (`twsbr generate --lang c`).
//!
//! Output is deterministic: the same spec text gives byte-identical code. The module header
//! records the spec's SHA-256, so a firmware image can be traced to the spec it came from.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use design::DesignReport;
use model_spec::Spec;
use proc_macro2::TokenStream;
use quote::quote;
use sha2::{Digest, Sha256};

use crate::balancer::balancer_module;
use crate::firmware::{FirmwareError, firmware};
use crate::fixed::{CompileError, CompileOptions, CompiledModule, compile, runtime_module};

/// Why firmware could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// The design did not complete or does not certify.
    #[error(
        "the design of {spec} does not certify, so no firmware is generated:\n{reasons}\n(run `twsbr design` for the full report)"
    )]
    Uncertified {
        /// The spec's path.
        spec: String,
        /// Each failed step or certificate, one per line.
        reasons: String,
    },
    /// The firmware programs could not be written.
    #[error(transparent)]
    Firmware(#[from] FirmwareError),
    /// A module could not be lowered to fixed point.
    #[error(transparent)]
    Compile(#[from] CompileError),
    /// The generated code did not parse back (a bug in the emitter).
    #[error("the generated code does not parse (a bug in twsbr): {0}")]
    Emit(String),
}

/// The firmware of one spec, compiled.
#[derive(Debug)]
pub struct GeneratedFirmware {
    /// The spec's path as given.
    pub spec_path: String,
    /// SHA-256 of the spec's text, hex.
    pub spec_sha256: String,
    /// The robot's name (the standalone crate is named after it).
    pub robot: String,
    /// The design the firmware carries.
    pub design: DesignReport,
    /// Every module, compiled.
    pub modules: Vec<CompiledModule>,
    /// The pole-placement decay certificate re-checked with the gains in the formats the
    /// compiler chose for them (design's quantized-gain API), when the spec has that law.
    pub quantized_certificate: Option<design::certificates::Certificate>,
    /// The firmware's items: the runtime, the modules and the `Balancer`.
    pub items: TokenStream,
}

/// Hex SHA-256 of a text.
pub fn sha256_hex(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .fold(String::new(), |mut hex, byte| {
            let _ = write!(hex, "{byte:02x}");
            hex
        })
}

/// Designs, writes and compiles the firmware of a spec.
pub fn generate(spec: &Spec) -> Result<GeneratedFirmware, GenerateError> {
    let design = design::design(spec);
    if !design.complete() {
        let reasons: Vec<String> = design
            .failures
            .iter()
            .map(|f| format!("  {}: {}", f.step, f.reason))
            .chain(
                design
                    .certificates
                    .iter()
                    .filter(|c| !c.holds)
                    .map(|c| format!("  {} does not hold: {}", c.name, c.detail)),
            )
            .collect();
        return Err(GenerateError::Uncertified {
            spec: spec.source.path.clone(),
            reasons: reasons.join("\n"),
        });
    }
    let programs = firmware(spec, &design)?.programs;
    let options = CompileOptions::default();
    let modules = programs
        .iter()
        .map(|program| compile(program, &options))
        .collect::<Result<Vec<_>, _>>()?;
    let quantized_certificate = certify_quantized_gains(spec, &design, &modules);
    if let Some(certificate) = quantized_certificate.as_ref().filter(|c| !c.holds) {
        return Err(GenerateError::Uncertified {
            spec: spec.source.path.clone(),
            reasons: format!(
                "  {} does not hold with the firmware's gains: {}",
                certificate.name, certificate.detail
            ),
        });
    }
    let runtime = runtime_module();
    let module_items: Vec<TokenStream> = modules.iter().map(CompiledModule::tokens).collect();
    let balancer = balancer_module(spec, &modules);
    let harness = harness_list(&modules);
    let items = quote! {
        #runtime
        #(#module_items)*
        #balancer
        #harness
    };
    Ok(GeneratedFirmware {
        spec_path: spec.source.path.clone(),
        spec_sha256: sha256_hex(&spec.source.text),
        robot: spec.robot.name.clone(),
        design,
        modules,
        quantized_certificate,
        items,
    })
}

/// The crate-level list of every module's `step_words` (feature `harness`).
fn harness_list(modules: &[CompiledModule]) -> TokenStream {
    let entries = modules.iter().map(|module| {
        let name = &module.program().name;
        let path = syn::Ident::new(name, proc_macro2::Span::call_site());
        quote! { (#name, #path::step_words) }
    });
    quote! {
        /// Every module's `step_words` by name (feature `harness`), for test benches.
        #[cfg(feature = "harness")]
        pub const HARNESS: &[(&str, fn(&mut [i32], &[i32], &mut [i32]))] = &[#(#entries),*];
    }
}

/// The formats the compiler chose for the pole-placement gains (found among the module's
/// constants as the nearest to ±K), and the decay certificate with the gains rounded to them.
fn certify_quantized_gains(
    spec: &Spec,
    design: &DesignReport,
    modules: &[CompiledModule],
) -> Option<design::certificates::Certificate> {
    use crate::fixed::Op;
    use design::certificates::quantized::{GainFormat, quantized_certificate};
    let gains = design.controllers.pole_placement.as_ref()?;
    let module = modules
        .iter()
        .find(|m| m.program().name == "pole_placement")?;
    let constants: Vec<(f64, crate::fixed::Format)> = module
        .lowered()
        .values
        .iter()
        .filter_map(|value| match value.op {
            Op::Const { raw } => Some((value.format.to_real(i64::from(raw)), value.format)),
            _ => None,
        })
        .collect();
    let formats: Option<Vec<GainFormat>> = gains
        .k
        .iter()
        .map(|k| {
            constants
                .iter()
                .min_by(|a, b| {
                    (a.0.abs() - k.abs())
                        .abs()
                        .total_cmp(&(b.0.abs() - k.abs()).abs())
                })
                .map(|(_, format)| GainFormat {
                    bits: format.bits,
                    frac_bits: format.frac,
                })
        })
        .collect();
    let formats = formats?;
    let discrete = design::plant::LinearPlant::upright(spec)
        .ok()?
        .subsystem(&spec.controllers.pole_placement.as_ref()?.subsystem);
    let discrete = discrete.discretize(spec.target.sample_time).ok()?;
    let control_loop = design::gains::pole_placement_loop(&discrete, gains);
    let options = design::certificates::decay::DecayOptions::default();
    Some(
        quantized_certificate(
            "pole_placement.decay.firmware_gains",
            &control_loop,
            &formats,
            &options,
        )
        .0,
    )
}

impl GeneratedFirmware {
    /// The standalone crate's `src/lib.rs`, pretty-printed.
    pub fn library_source(&self) -> Result<String, GenerateError> {
        let items = &self.items;
        let file: syn::File = syn::parse2(quote! { #items })
            .map_err(|error| GenerateError::Emit(error.to_string()))?;
        let body = prettyplease::unparse(&file);
        let mut source = String::new();
        let _ = writeln!(
            source,
            "//! Controller firmware for `{}`, generated by twsbr. Do not edit.",
            self.robot
        );
        let _ = writeln!(source, "//!");
        let _ = writeln!(source, "//! - spec: `{}`", self.spec_path);
        let _ = writeln!(source, "//! - spec SHA-256: `{}`", self.spec_sha256);
        let _ = writeln!(
            source,
            "//! - regenerate: `twsbr generate {} --out <DIR>`",
            self.spec_path
        );
        let _ = writeln!(source, "//!");
        let _ = writeln!(
            source,
            "//! Integer arithmetic only (i16/i32/u16/u32): no floats, no 64-bit integers, no heap,"
        );
        let _ = writeln!(
            source,
            "//! no `unsafe`, no panicking paths, no unbounded loops. Every item documents its"
        );
        let _ = writeln!(
            source,
            "//! fixed-point format, proven range and error bound."
        );
        let _ = writeln!(source, "#![no_std]");
        let _ = writeln!(source, "#![forbid(unsafe_code)]");
        let _ = writeln!(source);
        source.push_str(&body);
        Ok(source)
    }

    /// The standalone crate's `Cargo.toml`: no dependencies, its own workspace root.
    pub fn cargo_manifest(&self) -> String {
        let name = crate_name(&self.robot);
        format!(
            "[package]\nname = \"{name}\"\nversion = \"0.1.0\"\nedition = \"2024\"\ndescription = \"Controller firmware for {robot}, generated by twsbr (spec SHA-256 {hash})\"\nlicense = \"MIT OR Apache-2.0\"\n\n[lib]\npath = \"src/lib.rs\"\n\n[dependencies]\n\n[features]\n# Uniform slice-based entry points per module, for test benches and processor-in-the-loop runs.\nharness = []\n\n# A standalone crate, even when written inside another workspace.\n[workspace]\n\n[profile.release]\npanic = \"abort\"\nopt-level = \"s\"\n\n[profile.dev]\npanic = \"abort\"\n",
            robot = self.robot,
            hash = self.spec_sha256
        )
    }

    /// Writes the standalone crate into `directory`. Files are written next to their final
    /// place and renamed over it, so an interrupted run leaves no half-written file behind.
    pub fn write_crate(&self, directory: &Path) -> Result<Vec<PathBuf>, String> {
        let library = self.library_source().map_err(|error| error.to_string())?;
        write_staged(vec![
            (directory.join("Cargo.toml"), self.cargo_manifest()),
            (directory.join("src").join("lib.rs"), library),
        ])
    }

    /// The C99 output: `<robot>.h`, `<robot>.c` and the runtime `fx.h`, as (file name,
    /// contents).
    pub fn c_sources(&self) -> Vec<(String, String)> {
        let provenance = crate::emit::c::Provenance {
            robot: &self.robot,
            spec_path: &self.spec_path,
            spec_sha256: &self.spec_sha256,
        };
        let stem = crate::emit::c::file_stem(&self.robot);
        vec![
            (
                format!("{stem}.h"),
                crate::emit::c::header(&provenance, &self.modules),
            ),
            (
                format!("{stem}.c"),
                crate::emit::c::source(&provenance, &self.modules),
            ),
            (
                crate::emit::c::RUNTIME_FILE.to_string(),
                crate::emit::c::RUNTIME_HEADER.to_string(),
            ),
        ]
    }

    /// Writes the C99 output into `directory`, staged like [`GeneratedFirmware::write_crate`].
    pub fn write_c(&self, directory: &Path) -> Result<Vec<PathBuf>, String> {
        write_staged(
            self.c_sources()
                .into_iter()
                .map(|(name, text)| (directory.join(name), text))
                .collect(),
        )
    }
}

/// Writes every file next to its final place, then renames each over it, so an
/// interrupted run leaves no half-written file behind.
fn write_staged(files: Vec<(PathBuf, String)>) -> Result<Vec<PathBuf>, String> {
    let mut staged = Vec::new();
    for (path, contents) in &files {
        let Some(parent) = path.parent() else {
            return Err(format!("{} has no parent directory", path.display()));
        };
        std::fs::create_dir_all(parent)
            .map_err(|error| format!("cannot create {}: {error}", parent.display()))?;
        // The whole name stays in the temporary's: `x.h` and `x.c` must not share one.
        let mut temporary_name = path.file_name().unwrap_or_default().to_os_string();
        temporary_name.push(".twsbr-tmp");
        let temporary = path.with_file_name(temporary_name);
        if let Err(error) = std::fs::write(&temporary, contents) {
            for (staged_path, _) in &staged {
                let _ = std::fs::remove_file(staged_path);
            }
            let _ = std::fs::remove_file(&temporary);
            return Err(format!("cannot write {}: {error}", temporary.display()));
        }
        staged.push((temporary, path.clone()));
    }
    for (temporary, path) in &staged {
        std::fs::rename(temporary, path)
            .map_err(|error| format!("cannot move {} into place: {error}", path.display()))?;
    }
    Ok(files.into_iter().map(|(path, _)| path).collect())
}

/// A crate name from a robot name: lowercase ASCII letters, digits and `_`.
fn crate_name(robot: &str) -> String {
    let cleaned = crate::fixed::snake_case(robot);
    let cleaned = if cleaned
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic())
    {
        cleaned
    } else {
        format!("robot_{cleaned}")
    };
    format!("{cleaned}_firmware")
}
