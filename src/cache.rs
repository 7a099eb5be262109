//! The per-spec cache: the firmware crate of a spec and the `twsbr verify` runner that links
//! it with `verify`'s suite, under the workspace's target directory.
//!
//! ```text
//! target/twsbr/
//!   <key>/firmware/     the standalone crate `twsbr generate` writes (Cargo.toml, src/lib.rs)
//!   <key>/runner/       Cargo.toml, Cargo.lock, src/main.rs, bin/twsbr-verify-runner, stamp
//!   build/              the cargo target directory all runners share
//!   logs/<key>.log      cargo's output of the last build of a runner
//! ```
//!
//! The key is a SHA-256 over the spec's text and `TWSBR_SOURCE_FINGERPRINT` (the build
//! script's hash of every source that shapes a runner: model-spec, design, codegen, verify,
//! this CLI, the workspace manifest and lock file), so that neither a spec edit nor a change
//! of twsbr can reuse a stale entry. An entry with its binary and stamp is used as is,
//! without starting cargo. Each directory of an entry is written as a temporary sibling
//! (`.firmware.partial-<pid>`, `.runner.partial-<pid>`) and renamed into place once whole.
//! Each is made under the entry's lock file (`.firmware.lock`, `.runner.lock`), so that two
//! runs on one spec at once make it once: the second waits, then finds it made.
//!
//! Every runner is built in release into the shared `build/` directory with the workspace's
//! `Cargo.lock` and `[profile.release]`, offline, so that `verify` and its dependencies are
//! compiled once per machine; a new spec then compiles only its firmware crate and the thin
//! runner. The [`KEPT_ENTRIES`] most recently used entries are kept.

use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

use codegen::generate::{GenerateError, sha256_hex};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use model_spec::Spec;

/// The hash of every source that shapes a runner (see `build.rs`).
const SOURCE_FINGERPRINT: &str = env!("TWSBR_SOURCE_FINGERPRINT");

/// How many entries the cache keeps (the most recently used).
pub const KEPT_ENTRIES: usize = 16;

/// The f32 rendering of the firmware's programs inside a cached firmware crate
/// ([`codegen::emit::f32`]), for `twsbr pil`'s baselines.
pub const F32_BASELINES: &str = "baseline_f32.rs";

/// The firmware's proven error bounds per law inside a cached firmware crate
/// ([`codegen::ultimate::error_source_table`]), which the runner includes for the suite's
/// ultimate bounds.
pub const ERROR_SOURCES: &str = "error_sources.rs";

/// The runner's executable inside its entry.
const RUNNER_BINARY: &str = "twsbr-verify-runner";

/// Why a cache entry could not be made.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// The firmware could not be generated (the design does not certify, a module cannot
    /// be lowered).
    #[error(transparent)]
    Generate(#[from] GenerateError),
    /// A file-system operation failed.
    #[error("{}: {message}", .path.display())]
    Io {
        /// The path it failed on.
        path: PathBuf,
        /// The error.
        message: String,
    },
    /// cargo could not be started.
    #[error("cannot run cargo ({program}): {message}")]
    Cargo {
        /// The cargo it tried.
        program: String,
        /// The error.
        message: String,
    },
    /// cargo failed to build the runner.
    #[error(
        "building the runner crate {package} failed (cargo's output is above; log: {}; crate kept in {})",
        .log.display(), .crate_dir.display()
    )]
    Build {
        /// The runner's package name.
        package: String,
        /// The runner crate, kept for inspection.
        crate_dir: PathBuf,
        /// cargo's full output.
        log: PathBuf,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CacheError + '_ {
    move |error| CacheError::Io {
        path: path.to_path_buf(),
        message: error.to_string(),
    }
}

/// The workspace twsbr was built from (its sources are what a runner builds against).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The cache's root, `target/twsbr` (`$CARGO_TARGET_DIR/twsbr` when that is set).
pub fn cache_root() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .and_then(|dir| std::path::absolute(dir).ok())
        .unwrap_or_else(|| workspace_root().join("target"));
    target.join("twsbr")
}

/// The cache key of a spec: 32 hex digits of the SHA-256 over the spec's text and the
/// source fingerprint.
pub fn cache_key(spec: &Spec) -> String {
    let mut keyed = format!("twsbr cache 1\n{SOURCE_FINGERPRINT}\n");
    keyed.push_str(&spec.source.text);
    sha256_hex(&keyed)[..32].to_string()
}

/// Where one spec's entry lives.
#[derive(Clone, Debug)]
struct Entry {
    key: String,
    directory: PathBuf,
}

impl Entry {
    fn of(spec: &Spec) -> Entry {
        let key = cache_key(spec);
        Entry {
            directory: cache_root().join(&key),
            key,
        }
    }

    fn firmware(&self) -> PathBuf {
        self.directory.join("firmware")
    }

    /// Whether the firmware crate is in place.
    fn has_firmware(&self) -> bool {
        let firmware = self.firmware();
        firmware.join("Cargo.toml").is_file()
            && firmware.join("src/lib.rs").is_file()
            && firmware.join(F32_BASELINES).is_file()
            && firmware.join(ERROR_SOURCES).is_file()
    }

    fn runner(&self) -> PathBuf {
        self.directory.join("runner")
    }

    fn binary(&self) -> PathBuf {
        self.runner()
            .join("bin")
            .join(format!("{RUNNER_BINARY}{}", std::env::consts::EXE_SUFFIX))
    }

    fn stamp(&self) -> PathBuf {
        self.runner().join("stamp")
    }

    /// The runner's package (and binary) name in the shared target directory.
    fn package(&self) -> String {
        format!("{RUNNER_BINARY}-{}", self.key)
    }

    /// Holds the entry's lock `name` exclusively until the file is dropped. Two runs on one
    /// spec (two test threads, two terminals) would otherwise both make the entry: build the
    /// same runner package into the shared target directory at once, and each take the
    /// other's published directory for an incomplete one. The second run waits here, then
    /// finds the entry made.
    fn lock(&self, name: &str) -> Result<std::fs::File, CacheError> {
        std::fs::create_dir_all(&self.directory).map_err(io(&self.directory))?;
        let path = self.directory.join(format!(".{name}.lock"));
        let file = std::fs::File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(io(&path))?;
        file.lock().map_err(io(&path))?;
        Ok(file)
    }

    /// A fresh temporary sibling for the entry's directory `name`.
    fn partial(&self, name: &str) -> Result<PathBuf, CacheError> {
        std::fs::create_dir_all(&self.directory).map_err(io(&self.directory))?;
        let partial = self
            .directory
            .join(format!(".{name}.partial-{}", std::process::id()));
        if partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
        }
        Ok(partial)
    }
}

/// Renames a whole temporary directory into place; when another run got there first, its
/// entry is kept and ours removed.
fn publish(partial: &Path, destination: &Path) -> Result<(), CacheError> {
    match std::fs::rename(partial, destination) {
        Ok(()) => Ok(()),
        Err(_) if destination.is_dir() => {
            let _ = std::fs::remove_dir_all(partial);
            Ok(())
        }
        Err(error) => {
            let _ = std::fs::remove_dir_all(partial);
            Err(io(destination)(error))
        }
    }
}

/// What making an entry took.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Generating the firmware (design, fixed-point compilation, emission), when it was not
    /// cached.
    pub codegen: Option<Duration>,
    /// Building the runner with cargo, when it was not cached.
    pub build: Option<Duration>,
}

/// The firmware crate of `spec` in the cache, generated now when absent: the standalone
/// crate `twsbr generate` writes (its `Cargo.toml` and `src/lib.rs`), for any tool that
/// wants the spec's firmware as a crate (the runner, a processor-in-the-loop build).
pub fn cached_firmware(spec: &Spec) -> Result<PathBuf, CacheError> {
    let entry = Entry::of(spec);
    let directory = entry.firmware();
    if entry.has_firmware() {
        return Ok(directory);
    }
    let _lock = entry.lock("firmware")?;
    if entry.has_firmware() {
        return Ok(directory);
    }
    let generated = codegen::generate::generate(spec)?;
    let partial = entry.partial("firmware")?;
    let written = generated.write_crate(&partial).and_then(|_| {
        // The f32 rendering of the same programs, beside the crate (not part of it): the
        // processor-in-the-loop's baselines.
        let path = partial.join(F32_BASELINES);
        std::fs::write(&path, codegen::emit::f32::source(&generated.modules))
            .map_err(|e| format!("{}: {e}", path.display()))?;
        // The proven error bounds of every module, for the runner's ultimate bounds.
        let path = partial.join(ERROR_SOURCES);
        let table =
            codegen::ultimate::error_source_table(spec, &generated.design, &generated.modules)?;
        std::fs::write(&path, table + "\n").map_err(|e| format!("{}: {e}", path.display()))
    });
    if let Err(message) = written {
        let _ = std::fs::remove_dir_all(&partial);
        return Err(CacheError::Io {
            path: partial,
            message,
        });
    }
    if directory.exists() {
        // Incomplete (a file was removed by hand): the cache's own directory.
        std::fs::remove_dir_all(&directory).map_err(io(&directory))?;
    }
    publish(&partial, &directory)?;
    Ok(directory)
}

/// A built runner.
#[derive(Clone, Debug)]
pub struct Runner {
    /// Its executable.
    pub binary: PathBuf,
    /// Its entry.
    pub directory: PathBuf,
    /// What was made now (nothing when the entry was cached).
    pub timings: Timings,
}

/// The built `twsbr verify` runner of `spec`: used as is when its binary and stamp are in
/// the cache (cargo is not started), else generated and built, with a spinner fed by
/// cargo's JSON messages when `show_progress`.
pub fn cached_runner(spec: &Spec, show_progress: bool) -> Result<Runner, CacheError> {
    let entry = Entry::of(spec);
    let cached = |entry: &Entry| {
        (entry.binary().is_file() && entry.stamp().is_file()).then(|| {
            touch(&entry.stamp());
            Runner {
                binary: entry.binary(),
                directory: entry.runner(),
                timings: Timings::default(),
            }
        })
    };
    if let Some(runner) = cached(&entry) {
        return Ok(runner);
    }
    let _lock = entry.lock("runner")?;
    if let Some(runner) = cached(&entry) {
        return Ok(runner);
    }
    eprintln!(
        "twsbr verify: building the runner of {} (its firmware and a thin runner crate, in {})",
        spec.source.path,
        entry.directory.display()
    );
    let spinner = spinner(show_progress);
    spinner.set_message(format!("generating the firmware of {}", spec.source.path));
    let mut timings = Timings::default();
    let started = Instant::now();
    let generate = !entry.has_firmware();
    let firmware = cached_firmware(spec)?;
    if generate {
        timings.codegen = Some(started.elapsed());
    }
    let started = Instant::now();
    let partial = entry.partial("runner")?;
    write_runner_crate(&entry, spec, &firmware, &partial)?;
    let built = build(&entry, &partial, &spinner);
    spinner.finish_and_clear();
    let executable = match built {
        Ok(executable) => executable,
        Err(error) => {
            keep_failed(&entry, &partial);
            return Err(error);
        }
    };
    let binary = partial
        .join("bin")
        .join(entry.binary().file_name().unwrap_or_default());
    if let Some(parent) = binary.parent() {
        std::fs::create_dir_all(parent).map_err(io(parent))?;
    }
    std::fs::rename(&executable, &binary)
        .or_else(|_| std::fs::copy(&executable, &binary).map(|_| ()))
        .map_err(io(&binary))?;
    let stamp = format!(
        "key {}\nspec {}\nspec SHA-256 {}\nsource fingerprint {SOURCE_FINGERPRINT}\n",
        entry.key,
        spec.source.path,
        sha256_hex(&spec.source.text)
    );
    std::fs::write(partial.join("stamp"), stamp).map_err(io(&partial))?;
    if entry.runner().exists() {
        // Without its binary or stamp: the cache's own, incomplete directory.
        std::fs::remove_dir_all(entry.runner()).map_err(io(&entry.runner()))?;
    }
    publish(&partial, &entry.runner())?;
    timings.build = Some(started.elapsed());
    evict(&entry.key);
    Ok(Runner {
        binary: entry.binary(),
        directory: entry.runner(),
        timings,
    })
}

/// A spinner on stderr (hidden unless `show`), for a build or a run whose length is not
/// known in advance.
pub(crate) fn spinner(show: bool) -> ProgressBar {
    let spinner = ProgressBar::with_draw_target(
        None,
        if show {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} ({elapsed})") {
        spinner.set_style(style);
    }
    spinner.enable_steady_tick(Duration::from_millis(120));
    spinner
}

/// Writes the runner crate: its manifest (the workspace's release profile, `verify` by
/// absolute path, the firmware by relative path), the workspace's lock file, and a `main`
/// that hands the firmware's adapter to `verify::command::main`.
fn write_runner_crate(
    entry: &Entry,
    spec: &Spec,
    firmware: &Path,
    partial: &Path,
) -> Result<(), CacheError> {
    let workspace = workspace_root();
    let firmware_manifest = firmware.join("Cargo.toml");
    let firmware_package = package_name(&firmware_manifest)?;
    let verify = workspace.join("verify");
    let manifest = format!(
        "# The `twsbr verify` runner of one spec, written by twsbr: do not edit (see src/cache.rs).\n\
         [package]\nname = \"{package}\"\nversion = \"0.1.0\"\nedition = \"2024\"\npublish = false\n\n\
         [[bin]]\nname = \"{package}\"\npath = \"src/main.rs\"\n\n\
         [dependencies]\nverify = {{ path = {verify} }}\nfirmware = {{ path = \"../firmware\", package = \"{firmware_package}\" }}\n\n\
         # Its own workspace, not a member of twsbr's.\n[workspace]\n\n{profile}",
        package = entry.package(),
        verify = toml_string(&verify.display().to_string()),
        profile = release_profile(&workspace)?,
    );
    let main = format!(
        "//! The `twsbr verify` runner of `{path}` (spec SHA-256 `{sha}`), written by twsbr:\n\
         //! the suite of the `verify` crate over the firmware generated from that spec.\n\n\
         verify::firmware_adapter!(\n    /// The firmware generated from the spec.\n    SpecFirmware,\n    firmware,\n    spec_sha256 = \"{sha}\"\n);\n\n\
         /// The firmware's proven error bounds, for the ultimate bounds (written by twsbr).\n\
         const ERROR_SOURCES: &[verify::wobble::FirmwareErrorSource] = include!(\"../../firmware/{ERROR_SOURCES}\");\n\n\
         fn main() -> std::process::ExitCode {{\n    verify::command::main(&SpecFirmware, ERROR_SOURCES)\n}}\n",
        path = spec.source.path.replace('`', "'"),
        sha = sha256_hex(&spec.source.text),
    );
    let source = partial.join("src");
    std::fs::create_dir_all(&source).map_err(io(&source))?;
    let write = |path: PathBuf, text: &str| std::fs::write(&path, text).map_err(io(&path));
    write(partial.join("Cargo.toml"), &manifest)?;
    write(source.join("main.rs"), &main)?;
    let lock = workspace.join("Cargo.lock");
    if lock.is_file() {
        // The workspace's versions, so that the runner builds what twsbr was tested with.
        std::fs::copy(&lock, partial.join("Cargo.lock")).map_err(io(&lock))?;
    }
    Ok(())
}

/// A TOML basic string.
fn toml_string(text: &str) -> String {
    toml::Value::String(text.to_string()).to_string()
}

/// The `[package] name` of a manifest.
fn package_name(manifest: &Path) -> Result<String, CacheError> {
    let text = std::fs::read_to_string(manifest).map_err(io(manifest))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| CacheError::Io {
        path: manifest.to_path_buf(),
        message: e.to_string(),
    })?;
    table
        .get("package")
        .and_then(|p| p.get("name"))
        .and_then(toml::Value::as_str)
        .map(str::to_string)
        .ok_or_else(|| CacheError::Io {
            path: manifest.to_path_buf(),
            message: "no [package] name".into(),
        })
}

/// The workspace's `[profile.release]` settings (without its per-package tables, which
/// name packages a runner does not have), as a TOML table for the runner's manifest.
fn release_profile(workspace: &Path) -> Result<String, CacheError> {
    let path = workspace.join("Cargo.toml");
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| CacheError::Io {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let mut release = table
        .get("profile")
        .and_then(|p| p.get("release"))
        .and_then(toml::Value::as_table)
        .cloned()
        .unwrap_or_default();
    release.retain(|_, value| !value.is_table());
    let mut out = String::from("[profile.release]\n");
    for (key, value) in &release {
        out.push_str(&format!("{key} = {value}\n"));
    }
    Ok(out)
}

/// Builds the runner crate in `partial` into the shared target directory; returns the
/// executable cargo wrote.
fn build(entry: &Entry, partial: &Path, spinner: &ProgressBar) -> Result<PathBuf, CacheError> {
    let root = cache_root();
    let logs = root.join("logs");
    std::fs::create_dir_all(&logs).map_err(io(&logs))?;
    let log_path = logs.join(format!("{}.log", entry.key));
    let log = std::fs::File::create(&log_path).map_err(io(&log_path))?;
    let program = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut command = Command::new(&program);
    command
        .args(["build", "--release", "--offline", "--color", "never"])
        .args(["--message-format", "json-render-diagnostics"])
        .arg("--manifest-path")
        .arg(partial.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(root.join("build"))
        .current_dir(partial)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // The shared target directory must see the same settings on every build.
    for variable in [
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET",
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
    ] {
        command.env_remove(variable);
    }
    let mut child = command.spawn().map_err(|e| CacheError::Cargo {
        program: program.to_string_lossy().into_owned(),
        message: e.to_string(),
    })?;
    spinner.set_message(format!(
        "building the runner (the first build compiles verify and its dependencies once; log: {})",
        log_path.display()
    ));
    let stderr = child.stderr.take();
    let copier = std::thread::spawn(move || {
        let mut log = log;
        if let Some(stderr) = stderr {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = writeln!(log, "{line}");
            }
        }
    });
    let mut executable = None;
    let mut compiled = 0usize;
    if let Some(stdout) = child.stdout.take() {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let Ok(message) = serde_json::from_str::<serde_json::Value>(&line) else {
                continue;
            };
            if message["reason"] != "compiler-artifact" {
                continue;
            }
            compiled += 1;
            let name = message["target"]["name"].as_str().unwrap_or("?");
            spinner.set_message(format!(
                "building the runner: {compiled} crates ready, last {name}"
            ));
            if let Some(path) = message["executable"].as_str() {
                executable = Some(PathBuf::from(path));
            }
        }
    }
    let status = child.wait().map_err(|e| CacheError::Cargo {
        program: program.to_string_lossy().into_owned(),
        message: e.to_string(),
    })?;
    let _ = copier.join();
    match executable {
        Some(executable) if status.success() => Ok(executable),
        _ => {
            spinner.finish_and_clear();
            if let Ok(text) = std::fs::read_to_string(&log_path) {
                eprint!("{text}");
            }
            Err(CacheError::Build {
                package: entry.package(),
                crate_dir: entry.directory.join("runner.failed"),
                log: log_path,
            })
        }
    }
}

/// Keeps a runner crate that failed to build as `<key>/runner.failed` (for inspection).
fn keep_failed(entry: &Entry, partial: &Path) {
    let failed = entry.directory.join("runner.failed");
    let _ = std::fs::remove_dir_all(&failed);
    if std::fs::rename(partial, &failed).is_err() {
        let _ = std::fs::remove_dir_all(partial);
    }
}

/// Marks a stamp as just used (for [`evict`]).
fn touch(path: &Path) {
    if let Ok(file) = std::fs::File::options().append(true).open(path) {
        let _ = file.set_modified(SystemTime::now());
    }
}

/// Removes all but the [`KEPT_ENTRIES`] most recently used entries (never `current`), and
/// their executables in the shared target directory. Everything removed is the cache's.
/// Whether another run holds one of the entry's locks (it is making the entry now).
fn in_use(entry: &Path) -> bool {
    ["firmware", "runner"].iter().any(|name| {
        std::fs::File::options()
            .write(true)
            .open(entry.join(format!(".{name}.lock")))
            .is_ok_and(|file| file.try_lock().is_err())
    })
}

fn evict(current: &str) {
    let root = cache_root();
    let Ok(read) = std::fs::read_dir(&root) else {
        return;
    };
    let mut entries: Vec<(SystemTime, String)> = read
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let is_key = name.len() == 32 && name.chars().all(|c| c.is_ascii_hexdigit());
            (is_key && name != current).then_some(name)
        })
        // An entry another run is making holds its lock: never evicted under it.
        .filter(|name| !in_use(&root.join(name)))
        .map(|name| {
            // Last used: the runner's stamp, else when the entry was made (a firmware-only
            // entry of `twsbr pil`), so that a fresh entry is not the first to go.
            let modified = |path: PathBuf| {
                std::fs::metadata(path)
                    .and_then(|m| m.modified())
                    .unwrap_or(SystemTime::UNIX_EPOCH)
            };
            let entry = root.join(&name);
            let used = modified(entry.join("runner/stamp")).max(modified(entry.clone()));
            (used, name)
        })
        .collect();
    entries.sort();
    let excess = (entries.len() + 1).saturating_sub(KEPT_ENTRIES);
    let deps = root.join("build/release/deps");
    for (_, key) in entries.into_iter().take(excess) {
        let _ = std::fs::remove_dir_all(root.join(&key));
        let _ = std::fs::remove_file(root.join("logs").join(format!("{key}.log")));
        // cargo names the executable `<crate name>-<hash>` in `deps/`.
        let prefix = format!("{}_{key}-", RUNNER_BINARY.replace('-', "_"));
        if let Ok(files) = std::fs::read_dir(&deps) {
            for file in files.flatten() {
                if file.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(file.path());
                }
            }
        }
    }
}
