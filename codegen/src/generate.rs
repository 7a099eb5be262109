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

use crate::balancer::{Wiring, WiringError};
pub use crate::emit::rust::{Harness, STANDALONE_HARNESS};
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
    /// The `Balancer` could not be wired from the compiled modules.
    #[error(transparent)]
    Wiring(#[from] WiringError),
    /// The certificate of a law with the gains the firmware holds could not be computed.
    #[error("the firmware-gain certificate of {law} cannot be computed: {reason}")]
    GainCertificate {
        /// The pitch law.
        law: String,
        /// Why.
        reason: String,
    },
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
    /// The pole-placement decay certificate re-checked with the gains the firmware holds
    /// (design's quantized-gain API); `None` only when the spec has no pole placement.
    pub quantized_certificate: Option<design::certificates::Certificate>,
    /// How the `Balancer` wires the compiled modules.
    pub wiring: Wiring,
    /// The `Balancer` module, printed from the wiring.
    balancer: TokenStream,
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

/// Writes and compiles every module of the firmware of a designed spec, in the order the
/// `Balancer` runs them: formats by the 1-LSB rule, then, when the spec declares
/// `target.wobble_budget`, cheaper ones wherever the closed-loop budget allows
/// ([`crate::ultimate::budget_formats`]).
pub fn compile_firmware(
    spec: &Spec,
    design: &DesignReport,
) -> Result<Vec<CompiledModule>, GenerateError> {
    let options = CompileOptions::default();
    let mut modules = firmware(spec, design)?
        .programs
        .iter()
        .map(|program| compile(program, &options))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(budget) = spec.target.wobble_budget {
        crate::ultimate::budget_formats(spec, design, &mut modules, budget)?;
    }
    Ok(modules)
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
    let modules = compile_firmware(spec, &design)?;
    let quantized_certificate = certify_quantized_gains(spec, &design, &modules)?;
    if let Some(certificate) = quantized_certificate.as_ref().filter(|c| !c.holds) {
        return Err(GenerateError::Uncertified {
            spec: spec.source.path.clone(),
            reasons: format!(
                "  {} does not hold with the firmware's gains: {}",
                certificate.name, certificate.detail
            ),
        });
    }
    let wiring = Wiring::of(spec, &modules)?;
    let balancer = wiring.rust();
    Ok(GeneratedFirmware {
        spec_path: spec.source.path.clone(),
        spec_sha256: sha256_hex(&spec.source.text),
        robot: spec.robot.name.clone(),
        design,
        modules,
        quantized_certificate,
        wiring,
        balancer,
    })
}

/// The crate-level list of every module's `step_words`, behind the harness's feature;
/// nothing with [`Harness::Omitted`].
fn harness_list(modules: &[CompiledModule], harness: Harness) -> TokenStream {
    let Harness::Feature(feature) = harness else {
        return TokenStream::new();
    };
    let doc =
        format!(" Every module's `step_words` by name (feature `{feature}`), for test benches.");
    let entries = modules.iter().map(|module| {
        let name = &module.program().name;
        let path = syn::Ident::new(name, proc_macro2::Span::call_site());
        quote! { (#name, #path::step_words) }
    });
    quote! {
        #[doc = #doc]
        #[cfg(feature = #feature)]
        pub const HARNESS: &[(&str, fn(&mut [i32], &[i32], &mut [i32]))] = &[#(#entries),*];
    }
}

/// The pole-placement gains by the names `firmware.rs` gives them, in the order of `K`.
const POLE_PLACEMENT_GAINS: [&str; 4] = ["K_THETA", "K_THETA_DOT", "K_X", "K_X_DOT"];

/// The pole-placement decay certificate with the gains as the compiled module holds them:
/// each gain is found by its name among the module's constants, and its format is the one
/// the certificate rounds the design's gain to (the module holds exactly that rounding,
/// which is checked). `None` when the spec has no pole placement; an error when the
/// certificate cannot be computed, saying why.
fn certify_quantized_gains(
    spec: &Spec,
    design: &DesignReport,
    modules: &[CompiledModule],
) -> Result<Option<design::certificates::Certificate>, GenerateError> {
    use design::certificates::quantized::{GainFormat, quantized_certificate};
    let Some(declared) = spec.controllers.pole_placement.as_ref() else {
        return Ok(None);
    };
    let cannot = |reason: String| GenerateError::GainCertificate {
        law: "pole_placement".into(),
        reason,
    };
    let gains = design
        .controllers
        .pole_placement
        .as_ref()
        .ok_or_else(|| cannot("the design has no pole-placement gain".into()))?;
    let module = modules
        .iter()
        .find(|m| m.program().name == "pole_placement")
        .ok_or_else(|| cannot("the firmware has no pole_placement module".into()))?;
    if gains.k.len() != POLE_PLACEMENT_GAINS.len() {
        return Err(cannot(format!(
            "the gain has {} entries, the firmware holds {}",
            gains.k.len(),
            POLE_PLACEMENT_GAINS.len()
        )));
    }
    let mut formats = Vec::new();
    for (name, &k) in POLE_PLACEMENT_GAINS.iter().zip(&gains.k) {
        let format = match module.held(name).as_slice() {
            // Folded away: a gain of 0 multiplies nothing and ±1 is a plain sum, both exact
            // in any format.
            [] if k == 0.0 || k.abs() == 1.0 => GainFormat {
                bits: 16,
                frac_bits: 0,
            },
            [] => {
                return Err(cannot(format!(
                    "the gain {name} = {k} is not among the compiled module's constants"
                )));
            }
            [held] => {
                let format = GainFormat {
                    bits: held.format.bits,
                    frac_bits: held.format.frac,
                };
                let rounded = format.quantize(k).map_err(|reason| {
                    cannot(format!("{name} = {k} in {}: {reason}", held.format))
                })?;
                if rounded != held.value() {
                    return Err(cannot(format!(
                        "{name} = {k} is held as raw {} in {} ({}{}), not as {k} rounded to that format ({rounded})",
                        held.raw,
                        held.format,
                        if held.negated { "negated, " } else { "" },
                        held.value()
                    )));
                }
                format
            }
            several => {
                let list: Vec<String> = several.iter().map(|h| h.format.to_string()).collect();
                return Err(cannot(format!(
                    "the gain {name} is held in {} formats ({}); the certificate takes one per gain",
                    several.len(),
                    list.join(", ")
                )));
            }
        };
        formats.push(format);
    }
    let plant = design::plant::LinearPlant::upright(spec)
        .map_err(|error| cannot(format!("the upright linearization: {error}")))?;
    let discrete = plant
        .subsystem(&declared.subsystem)
        .discretize(spec.target.sample_time)
        .map_err(|error| cannot(format!("the discretization: {error}")))?;
    let control_loop = design::gains::pole_placement_loop(&discrete, gains);
    let options = design::certificates::decay::DecayOptions::default();
    Ok(Some(
        quantized_certificate(
            "pole_placement.decay.firmware_gains",
            &control_loop,
            &formats,
            &options,
        )
        .0,
    ))
}

impl GeneratedFirmware {
    /// The firmware's items: the runtime, the modules and the `Balancer`, and the harness
    /// entry points as asked (the proc-macro's option; the standalone crate's feature).
    pub fn items(&self, harness: Harness) -> TokenStream {
        let runtime = runtime_module();
        let modules = self
            .modules
            .iter()
            .map(|module| module.tokens_with(harness));
        let balancer = &self.balancer;
        let list = harness_list(&self.modules, harness);
        quote! {
            #runtime
            #(#modules)*
            #balancer
            #list
        }
    }

    /// The standalone crate's `src/lib.rs`, pretty-printed (its harness behind the feature
    /// `harness` that its manifest declares).
    pub fn library_source(&self) -> Result<String, GenerateError> {
        let items = self.items(STANDALONE_HARNESS);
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
                crate::emit::c::header(&provenance, &self.modules, &self.wiring),
            ),
            (
                format!("{stem}.c"),
                crate::emit::c::source(&provenance, &self.modules, &self.wiring),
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
