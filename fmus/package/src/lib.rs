//! Packaging: builds every FMU crate of the workspace (a crate with the feature
//! `fmi-export`, which turns on the FMI C functions of `fmu_kit::export_fmu!`) as a
//! `cdylib` and writes `target/fmus/<modelIdentifier>.fmu`:
//!
//! ```text
//! modelDescription.xml              from modeldescriptions/<id>.xml (committed, generated)
//! binaries/linux64/<id>.so          the release cdylib, for glibc 2.17 and later
//! binaries/win64/<id>.dll           the same for 64-bit Windows
//! documentation/index.html          the variables (from the modelDescription) and the
//!                                   crate's README.md, as HTML
//! documentation/README.md
//! resources/...                     the crate's resources/ folder, if it has one
//! ```
//!
//! Before writing, the committed modelDescription is checked against the binary:
//! the binary is loaded and instantiated with the XML's GUID, which it refuses if
//! its variable table has changed since the XML was generated. Archives are
//! written to a temporary file and renamed, so a failed run never leaves a
//! half-written `.fmu`.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Deserialize;

/// The feature of an FMU crate that turns its C functions on.
pub const EXPORT_FEATURE: &str = "fmi-export";

/// Why packaging failed.
#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error("running `{command}` failed: {message}")]
    Command { command: String, message: String },
    #[error("cargo metadata output could not be read: {0}")]
    Metadata(String),
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error(
        "{xml}: {message}.\nRegenerate it with `UPDATE_MODELDESCRIPTIONS=1 cargo test -p {package} --lib`, then package again."
    )]
    Stale {
        xml: PathBuf,
        package: String,
        message: String,
    },
    #[error("no FMU crates found in the workspace (a library with the feature `fmi-export`)")]
    NoFmus,
}

/// An FMU crate of the workspace.
#[derive(Debug, Clone, PartialEq)]
pub struct FmuCrate {
    /// Cargo package name, e.g. `fmu-musculotendon`.
    pub package: String,
    /// Library name = model identifier, e.g. `musculotendon`.
    pub model_identifier: String,
    /// The crate's folder.
    pub dir: PathBuf,
    /// Whether it is built for Windows too: all but crates that say
    /// `[package.metadata.fmu] win64 = false` (with the reason beside it).
    pub win64: bool,
}

/// The workspace as far as packaging needs it.
#[derive(Debug, Clone)]
pub struct Workspace {
    pub root: PathBuf,
    pub target_dir: PathBuf,
    pub fmus: Vec<FmuCrate>,
}

#[derive(Deserialize)]
struct Metadata {
    workspace_root: PathBuf,
    target_directory: PathBuf,
    packages: Vec<MetaPackage>,
}

#[derive(Deserialize)]
struct MetaPackage {
    name: String,
    manifest_path: PathBuf,
    features: std::collections::BTreeMap<String, Vec<String>>,
    targets: Vec<MetaTarget>,
    #[serde(default)]
    metadata: Option<serde_json::Value>,
}

#[derive(Deserialize)]
struct MetaTarget {
    name: String,
    crate_types: Vec<String>,
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}

fn run(cmd: &mut Command) -> Result<Vec<u8>, PackageError> {
    let shown = format!("{cmd:?}");
    let out = cmd.output().map_err(|e| PackageError::Command {
        command: shown.clone(),
        message: e.to_string(),
    })?;
    if !out.status.success() {
        return Err(PackageError::Command {
            command: shown,
            message: format!("{}\n{}", out.status, String::from_utf8_lossy(&out.stderr)),
        });
    }
    Ok(out.stdout)
}

impl Workspace {
    /// Reads the workspace containing `dir` with `cargo metadata`.
    pub fn discover(dir: &Path) -> Result<Workspace, PackageError> {
        let out = run(Command::new(cargo())
            .args(["metadata", "--format-version", "1", "--no-deps"])
            .current_dir(dir))?;
        let meta: Metadata =
            serde_json::from_slice(&out).map_err(|e| PackageError::Metadata(e.to_string()))?;
        let mut fmus: Vec<FmuCrate> = meta
            .packages
            .iter()
            .filter(|p| p.features.contains_key(EXPORT_FEATURE))
            .filter_map(|p| {
                let lib = p
                    .targets
                    .iter()
                    .find(|t| t.crate_types.iter().any(|c| c == "lib" || c == "rlib"))?;
                Some(FmuCrate {
                    package: p.name.clone(),
                    model_identifier: lib.name.replace('-', "_"),
                    dir: p.manifest_path.parent()?.to_path_buf(),
                    win64: p
                        .metadata
                        .as_ref()
                        .and_then(|m| m.pointer("/fmu/win64"))
                        .and_then(serde_json::Value::as_bool)
                        .unwrap_or(true),
                })
            })
            .collect();
        fmus.sort_by(|a, b| a.model_identifier.cmp(&b.model_identifier));
        Ok(Workspace {
            root: meta.workspace_root,
            target_dir: meta.target_directory,
            fmus,
        })
    }

    /// Where packaged FMUs go: `target/fmus/`.
    pub fn fmu_dir(&self) -> PathBuf {
        self.target_dir.join("fmus")
    }

    /// The committed modelDescription of a model.
    pub fn model_description(&self, model_identifier: &str) -> PathBuf {
        self.root
            .join("modeldescriptions")
            .join(format!("{model_identifier}.xml"))
    }

    /// Builds every FMU crate's release cdylib with its C functions:
    /// `cargo rustc --release --lib -p <crate> --features <crate>/fmi-export
    /// --crate-type cdylib` (one crate per invocation, as `cargo rustc` takes), with
    /// `cargo-zigbuild` for [`Toolchain::Portable`].
    pub fn build(&self, toolchain: Toolchain) -> Result<(), PackageError> {
        for f in &self.fmus {
            let cmd = match toolchain {
                Toolchain::Host => {
                    let mut cmd = Command::new(cargo());
                    cmd.arg("rustc").current_dir(&self.root);
                    cmd
                }
                Toolchain::Portable => self.zigbuild()?,
            };
            self.cdylib(cmd, f)?;
            if toolchain == Toolchain::Portable && f.win64 {
                self.cdylib(self.win64()?, f)?;
            }
        }
        Ok(())
    }

    /// Runs one `cargo rustc` of `f` as a cdylib with its C functions.
    fn cdylib(&self, mut cmd: Command, f: &FmuCrate) -> Result<(), PackageError> {
        cmd.args(["--release", "--lib", "-p", &f.package])
            .arg("--features")
            .arg(format!("{}/{EXPORT_FEATURE}", f.package))
            .args(["--crate-type", "cdylib"]);
        let status = cmd.status().map_err(|e| PackageError::Command {
            command: format!("{cmd:?}"),
            message: e.to_string(),
        })?;
        if !status.success() {
            return Err(PackageError::Command {
                command: format!("{cmd:?}"),
                message: status.to_string(),
            });
        }
        Ok(())
    }

    /// `cargo rustc --target x86_64-pc-windows-gnu` with Debian's rustc-web (whose
    /// standard library sources, rust-web-src, `-Zbuild-std` builds for Windows:
    /// rustup cannot fetch a Windows standard library here) and mingw-w64's gcc
    /// as the linker; SUNDIALS is cross-compiled by the same gcc. Its own target
    /// folder (target/win64), stripped, no build paths, like [`Self::zigbuild`].
    fn win64(&self) -> Result<Command, PackageError> {
        let missing: Vec<&str> = [
            (DEBIAN_CARGO, "cargo-web"),
            (DEBIAN_RUSTC, "rustc-web"),
            (
                "/usr/lib/rustlib/src/rust/library/std/Cargo.toml",
                "rust-web-src",
            ),
            ("/usr/bin/x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64"),
        ]
        .into_iter()
        .filter(|(path, _)| !Path::new(path).exists())
        .map(|(_, package)| package)
        .collect();
        if !missing.is_empty() {
            return Err(PackageError::Command {
                command: "the win64 build".into(),
                message: format!(
                    "the Debian packages {} are missing: `bash scripts/setup.sh` installs them; \
                     or package with --host-glibc (Linux binaries only)",
                    missing.join(", ")
                ),
            });
        }
        let (mut rustflags, cflags) = self.reproducible_flags();
        // The standard library is built from its sources here: remap them as
        // rustup's prebuilt one is (/rustc/...).
        rustflags.push_str("\x1f--remap-path-prefix=/usr/lib/rustlib/src/rust=/rustc");
        // libclang (bindgen, for SUNDIALS) needs its own headers for this target,
        // and 64-bit long doubles: mingw's 80-bit long-double union is both packed
        // and aligned, which Rust cannot express (SUNDIALS uses no long double).
        let mut bindgen = "-mlong-double-64".to_string();
        if let Some(include) = clang_include() {
            bindgen = format!("-isystem {} {bindgen}", include.display());
        }
        let mut cmd = Command::new(DEBIAN_CARGO);
        cmd.arg("rustc")
            .arg("--manifest-path")
            .arg(self.root.join("Cargo.toml"))
            .args([
                "--locked",
                "--target",
                WIN64_TARGET,
                "-Zbuild-std=std,panic_abort",
            ])
            .current_dir(&self.root)
            .env("RUSTC", DEBIAN_RUSTC)
            // -Zbuild-std is unstable; rustc-web is a stable compiler.
            .env("RUSTC_BOOTSTRAP", "1")
            .env("CARGO_TARGET_DIR", self.target_dir.join("win64"))
            .env(
                "CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER",
                "x86_64-w64-mingw32-gcc",
            )
            .env("BINDGEN_EXTRA_CLANG_ARGS_x86_64_pc_windows_gnu", bindgen)
            .env("CARGO_ENCODED_RUSTFLAGS", rustflags)
            .env("CFLAGS_x86_64_pc_windows_gnu", cflags)
            // rustup's toolchain settings must not reach Debian's cargo.
            .env_remove("RUSTUP_TOOLCHAIN")
            .env_remove("CARGO");
        Ok(cmd)
    }

    /// RUSTFLAGS (as CARGO_ENCODED_RUSTFLAGS) and CFLAGS of the packaged
    /// binaries: stripped, the workspace's and cargo's folders remapped.
    fn reproducible_flags(&self) -> (String, String) {
        let cargo_home = std::env::var_os("CARGO_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))
            .unwrap_or_else(|| PathBuf::from("/nonexistent"));
        let root = self.root.display();
        let home = cargo_home.display();
        let rustflags = [
            "-Cstrip=symbols".to_string(),
            format!("--remap-path-prefix={root}=."),
            format!("--remap-path-prefix={home}=/cargo"),
        ];
        let cflags = format!("-ffile-prefix-map={root}=. -ffile-prefix-map={home}=/cargo");
        (rustflags.join("\x1f"), cflags)
    }

    /// `cargo-zigbuild rustc --target x86_64-unknown-linux-gnu.2.17`: zig links
    /// against glibc 2.17's symbol versions and compiles the C (SUNDIALS) with its
    /// headers. Every crate of that build is stripped and has the workspace's and
    /// cargo's folders remapped, so no build path is embedded; the C gets the same
    /// through `-ffile-prefix-map`. The target folder is its own
    /// (target/x86_64-unknown-linux-gnu), so these flags do not rebuild the host's.
    fn zigbuild(&self) -> Result<Command, PackageError> {
        // setup.sh installs cargo-zigbuild and zig from PyPI into .venv.
        let venv = self.root.join(".venv/bin");
        let zigbuild = [venv.join("cargo-zigbuild")]
            .into_iter()
            .find(|p| p.is_file())
            .unwrap_or_else(|| PathBuf::from("cargo-zigbuild"));
        let mut cmd = Command::new(&zigbuild);
        let probe = Command::new(&zigbuild).arg("--version").output();
        if !probe.is_ok_and(|o| o.status.success()) {
            return Err(PackageError::Command {
                command: "cargo-zigbuild --version".into(),
                message: "cargo-zigbuild is not installed: `bash scripts/setup.sh` installs it \
                          and zig from PyPI into .venv; or package with --host-glibc, for \
                          binaries that need this machine's glibc"
                    .into(),
            });
        }
        let (rustflags, cflags) = self.reproducible_flags();
        // zig prints its include folders relative to the working folder when they
        // lie below it (they do: .venv/), and bindgen, which runs in another folder,
        // then finds no <stdio.h>: work from target/, with the manifest given.
        fs::create_dir_all(&self.target_dir).map_err(|e| PackageError::File {
            path: self.target_dir.clone(),
            message: e.to_string(),
        })?;
        cmd.arg("rustc")
            .arg("--manifest-path")
            .arg(self.root.join("Cargo.toml"))
            .args(["--target", PORTABLE_TARGET])
            .current_dir(&self.target_dir)
            .env("CARGO_ENCODED_RUSTFLAGS", rustflags)
            .env("CFLAGS_x86_64_unknown_linux_gnu", cflags);
        let venv_python = venv.join("python3");
        if std::env::var_os("CARGO_ZIGBUILD_PYTHON_PATH").is_none() && venv_python.is_file() {
            // zig from PyPI (`python -m ziglang`), installed by setup.sh.
            cmd.env("CARGO_ZIGBUILD_PYTHON_PATH", venv_python);
        }
        Ok(cmd)
    }

    /// The Windows DLL of a model (built by [`Toolchain::Portable`]).
    pub fn win64_binary(&self, model_identifier: &str) -> PathBuf {
        self.target_dir
            .join("win64")
            .join(WIN64_TARGET)
            .join("release")
            .join(format!("{model_identifier}.dll"))
    }

    /// The release binary of a model.
    pub fn binary(&self, model_identifier: &str, toolchain: Toolchain) -> PathBuf {
        let dir = match toolchain {
            Toolchain::Host => self.target_dir.join("release"),
            // cargo-zigbuild's target folder drops the glibc suffix.
            Toolchain::Portable => self.target_dir.join("x86_64-unknown-linux-gnu/release"),
        };
        dir.join(format!("lib{model_identifier}.so"))
    }
}

/// The target triple of the portable build: x86_64 Linux, glibc 2.17 and later
/// (RHEL/CentOS 7, Ubuntu 14.04, Debian 8 on), in cargo-zigbuild's spelling.
pub const PORTABLE_TARGET: &str = "x86_64-unknown-linux-gnu.2.17";

/// The Windows target: x86_64 with mingw-w64's C runtime (msvcrt), which every
/// Windows has.
pub const WIN64_TARGET: &str = "x86_64-pc-windows-gnu";
/// Debian's rustc-web and its cargo (bookworm: 1.96), for the Windows build.
const DEBIAN_RUSTC: &str = "/usr/bin/rustc";
const DEBIAN_CARGO: &str = "/usr/bin/cargo";

/// libclang's own headers (stddef.h, mm_malloc.h), which bindgen does not find
/// by itself for a cross target: the newest /usr/lib/llvm-*/lib/clang/*/include.
fn clang_include() -> Option<PathBuf> {
    let mut found: Vec<PathBuf> = fs::read_dir("/usr/lib")
        .ok()?
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("llvm-"))
        .flat_map(|e| {
            fs::read_dir(e.path().join("lib/clang"))
                .into_iter()
                .flatten()
        })
        .flatten()
        .map(|e| e.path().join("include"))
        .filter(|p| p.join("stddef.h").is_file())
        .collect();
    found.sort();
    found.pop()
}

/// How the binaries are built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Toolchain {
    /// Linux with cargo-zigbuild for glibc 2.17 and Windows (x86_64) with mingw-w64,
    /// stripped, no build paths: binaries/linux64 loads on any x86_64 Linux of
    /// the last ten years and binaries/win64 on 64-bit Windows. The default.
    Portable,
    /// With the machine's own cargo and linker: the binary needs this machine's
    /// glibc (or a newer one).
    Host,
}

/// The attributes packaging needs from a modelDescription.
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptionHeader {
    pub guid: String,
    pub model_identifier: String,
}

/// Reads the GUID and the co-simulation model identifier from a modelDescription
/// (`file` names it in messages), with the importer's parser.
pub fn read_header(xml: &str, file: &Path) -> Result<DescriptionHeader, String> {
    let md = cosim_fmi::description::parse(xml, file).map_err(|e| e.to_string())?;
    let id = md
        .model_identifier()
        .ok_or("no <CoSimulation modelIdentifier=...> element")?
        .to_string();
    Ok(DescriptionHeader {
        guid: md.guid,
        model_identifier: id,
    })
}

/// Checks that the binary accepts the XML's GUID (fmi2Instantiate refuses otherwise).
pub fn verify_guid(binary: &Path, guid: &str) -> Result<(), String> {
    use cosim_fmi::fmu::{Fmi2Binary, Fmi2Instance};
    let lib = Fmi2Binary::load(binary).map_err(|e| e.to_string())?;
    let sink: cosim_fmi::fmu::LogSink = std::sync::Arc::new(|_: &cosim_fmi::fmu::LogRecord| {});
    Fmi2Instance::instantiate(lib, "fmu-package-check", guid, None, false, sink)
        .map(drop)
        .map_err(|e| e.to_string())
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `documentation/index.html`: the model's variables as the modelDescription
/// declares them (read back with the importer's parser: what a tool sees), its
/// Enumerations and DefaultExperiment, then the crate's README (its equations,
/// parameters and their sources) rendered from Markdown.
pub fn documentation_html(
    md: &cosim_fmi::description::ModelDescription,
    readme: &str,
    platforms: &[&str],
) -> String {
    use cosim_fmi::description::{Causality, VariableKind};
    use std::fmt::Write as _;
    let e = html_escape;
    let num = |x: Option<f64>| x.map(|v| format!("{v}")).unwrap_or_default();
    let int = |x: Option<i32>| x.map(|v| v.to_string()).unwrap_or_default();
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>{name}</title>\n<style>\
         body{{font-family:sans-serif;max-width:72em;margin:2em auto;padding:0 1em;line-height:1.4}}\
         table{{border-collapse:collapse;font-size:90%}}td,th{{border:1px solid #ccc;padding:2px 6px;vertical-align:top;text-align:left}}\
         th{{background:#eee}}code,pre{{background:#f6f6f6}}pre{{padding:0.5em;overflow-x:auto}}\
         </style></head>\n<body>\n<h1>{name}</h1>\n<p>{desc}</p>\n",
        name = e(&md.model_name),
        desc = e(md.description.as_deref().unwrap_or("")),
    );
    let id = md.model_identifier().unwrap_or_default();
    let _ = writeln!(
        h,
        "<p>FMI 2.0 co-simulation, model identifier <code>{}</code>, version {}, GUID <code>{}</code>, generated by {}; binaries for {}.</p>",
        e(id),
        e(md.version.as_deref().unwrap_or("")),
        e(&md.guid),
        e(md.generation_tool.as_deref().unwrap_or("")),
        e(&platforms.join(", "))
    );
    if let Some(d) = &md.default_experiment {
        let _ = writeln!(
            h,
            "<p>Default experiment: from {} s to {} s, step {} s.</p>",
            num(d.start_time),
            num(d.stop_time),
            num(d.step_size)
        );
    }
    let _ = writeln!(h, "<h2>Variables</h2>");
    for (title, causality) in [
        ("Parameters", Causality::Parameter),
        ("Calculated parameters", Causality::CalculatedParameter),
        ("Inputs", Causality::Input),
        ("Outputs", Causality::Output),
        ("Locals (for analysis)", Causality::Local),
    ] {
        let vars: Vec<_> = md
            .variables
            .iter()
            .filter(|v| v.causality == causality)
            .collect();
        if vars.is_empty() {
            continue;
        }
        let _ = writeln!(
            h,
            "<h3>{title} ({})</h3>\n<table>\n<tr><th>name</th><th>type</th><th>variability</th><th>start</th><th>unit</th><th>min</th><th>max</th><th>description</th></tr>",
            vars.len()
        );
        for v in vars {
            let (kind, start, unit, min, max) = match &v.kind {
                VariableKind::Real {
                    start,
                    unit,
                    display_unit,
                    min,
                    max,
                    ..
                } => {
                    let unit = match (unit, display_unit) {
                        (Some(u), Some(d)) => format!("{u} (shown in {d})"),
                        (Some(u), None) => u.clone(),
                        _ => String::new(),
                    };
                    ("Real".to_string(), num(*start), unit, num(*min), num(*max))
                }
                VariableKind::Integer {
                    start, min, max, ..
                } => (
                    "Integer".to_string(),
                    int(*start),
                    String::new(),
                    int(*min),
                    int(*max),
                ),
                VariableKind::Boolean { start, .. } => (
                    "Boolean".to_string(),
                    start.map(|b| b.to_string()).unwrap_or_default(),
                    String::new(),
                    String::new(),
                    String::new(),
                ),
                VariableKind::String { start, .. } => (
                    "String".to_string(),
                    start
                        .as_ref()
                        .map(|s| format!("\"{s}\""))
                        .unwrap_or_default(),
                    String::new(),
                    String::new(),
                    String::new(),
                ),
                VariableKind::Enumeration {
                    declared_type,
                    start,
                    ..
                } => {
                    let items = md.enumeration_items(declared_type);
                    let name = |x: Option<i32>| {
                        x.map(|x| {
                            items
                                .iter()
                                .find(|(_, value)| *value == x)
                                .map_or(x.to_string(), |(n, _)| format!("{n} ({x})"))
                        })
                        .unwrap_or_default()
                    };
                    let all: Vec<&str> = items.iter().map(|(n, _)| n.as_str()).collect();
                    (
                        format!("Enumeration {declared_type}: {}", all.join(", ")),
                        name(*start),
                        String::new(),
                        String::new(),
                        String::new(),
                    )
                }
            };
            let _ = writeln!(
                h,
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                e(&v.name),
                e(&kind),
                v.variability.as_str(),
                e(&start),
                e(&unit),
                e(&min),
                e(&max),
                e(v.description.as_deref().unwrap_or(""))
            );
        }
        let _ = writeln!(h, "</table>");
    }
    let _ = writeln!(h, "<h2>The model</h2>");
    let parser = pulldown_cmark::Parser::new_ext(readme, pulldown_cmark::Options::ENABLE_TABLES);
    pulldown_cmark::html::push_html(&mut h, parser);
    h.push_str("</body></html>\n");
    h
}

/// Every file below `dir`, as (path inside the archive, absolute path), sorted.
fn files_below(dir: &Path, prefix: &str) -> Result<Vec<(String, PathBuf)>, PackageError> {
    let mut out = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), prefix.to_string())];
    while let Some((d, p)) = stack.pop() {
        let entries = fs::read_dir(&d).map_err(|e| PackageError::File {
            path: d.clone(),
            message: e.to_string(),
        })?;
        for entry in entries {
            let entry = entry.map_err(|e| PackageError::File {
                path: d.clone(),
                message: e.to_string(),
            })?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = entry.path();
            let kind = entry.file_type().map_err(|e| PackageError::File {
                path: path.clone(),
                message: e.to_string(),
            })?;
            if kind.is_dir() {
                stack.push((path, format!("{p}{name}/")));
            } else if kind.is_file() {
                out.push((format!("{p}{name}"), path));
            } else {
                return Err(PackageError::File {
                    path,
                    message: "links and special files cannot go into an FMU; copy the file itself"
                        .into(),
                });
            }
        }
    }
    out.sort();
    Ok(out)
}

fn read(path: &Path) -> Result<Vec<u8>, PackageError> {
    fs::read(path).map_err(|e| PackageError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Writes one `.fmu` for an already built crate; returns its path.
pub fn package(
    ws: &Workspace,
    fmu: &FmuCrate,
    toolchain: Toolchain,
) -> Result<PathBuf, PackageError> {
    let id = &fmu.model_identifier;
    let xml_path = ws.model_description(id);
    let stale = |message: String| PackageError::Stale {
        xml: xml_path.clone(),
        package: fmu.package.clone(),
        message,
    };
    let xml = fs::read_to_string(&xml_path).map_err(|e| stale(format!("cannot be read ({e})")))?;
    let header = read_header(&xml, &xml_path).map_err(stale)?;
    if header.model_identifier != *id {
        return Err(stale(format!(
            "its modelIdentifier is \"{}\" but the crate's library is \"{id}\"",
            header.model_identifier
        )));
    }
    let binary = ws.binary(id, toolchain);
    if !binary.is_file() {
        return Err(PackageError::File {
            path: binary,
            message: "binary not built (run without --no-build)".into(),
        });
    }
    verify_guid(&binary, &header.guid).map_err(|e| {
        stale(format!(
            "the binary refuses its GUID {}, so the XML is stale: {e}",
            header.guid
        ))
    })?;

    let readme_path = fmu.dir.join("README.md");
    let readme = fs::read_to_string(&readme_path).map_err(|e| PackageError::File {
        path: readme_path.clone(),
        message: format!(
            "{e}; every FMU crate needs a README.md with its equations (it becomes documentation/)"
        ),
    })?;
    let md = cosim_fmi::description::parse(&xml, &xml_path).map_err(|e| stale(e.to_string()))?;
    let platforms: &[&str] = if toolchain == Toolchain::Portable && fmu.win64 {
        &["linux64 (glibc 2.17 and later)", "win64"]
    } else if toolchain == Toolchain::Portable {
        &["linux64 (glibc 2.17 and later)"]
    } else {
        &["linux64 (this machine's glibc)"]
    };
    let index = documentation_html(&md, &readme, platforms);

    let mut entries: Vec<(String, Vec<u8>, u32)> = vec![
        ("modelDescription.xml".into(), xml.into_bytes(), 0o644),
        (format!("binaries/linux64/{id}.so"), read(&binary)?, 0o755),
    ];
    if toolchain == Toolchain::Portable && fmu.win64 {
        // Checked by loading it under wine (tests/tests/packaged_fmus.rs).
        let dll = ws.win64_binary(id);
        entries.push((format!("binaries/win64/{id}.dll"), read(&dll)?, 0o755));
    }
    entries.extend([
        ("documentation/index.html".into(), index.into_bytes(), 0o644),
        ("documentation/README.md".into(), readme.into_bytes(), 0o644),
    ]);
    let resources = fmu.dir.join("resources");
    if resources.is_dir() {
        for (name, path) in files_below(&resources, "resources/")? {
            entries.push((name, read(&path)?, 0o644));
        }
    }

    let out_dir = ws.fmu_dir();
    fs::create_dir_all(&out_dir).map_err(|e| PackageError::File {
        path: out_dir.clone(),
        message: e.to_string(),
    })?;
    let dest = out_dir.join(format!("{id}.fmu"));
    // One name per process: test binaries that package at once (each finding the
    // FMUs stale) would otherwise write, and rename, each other's file.
    let tmp = out_dir.join(format!(".{id}.fmu.{}.partial", std::process::id()));
    let io = |e: std::io::Error| PackageError::File {
        path: tmp.clone(),
        message: e.to_string(),
    };
    let zipio = |e: zip::result::ZipError| PackageError::File {
        path: tmp.clone(),
        message: e.to_string(),
    };
    {
        let file = fs::File::create(&tmp).map_err(io)?;
        let mut zip = zip::ZipWriter::new(file);
        for (name, data, mode) in &entries {
            let options = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Deflated)
                .unix_permissions(*mode);
            zip.start_file(name.as_str(), options).map_err(zipio)?;
            zip.write_all(data).map_err(io)?;
        }
        let file = zip.finish().map_err(zipio)?;
        file.sync_all().map_err(io)?;
    }
    fs::rename(&tmp, &dest).map_err(io)?;
    Ok(dest)
}

/// The environment variable that says every FMU was just packaged (scripts/test.sh
/// sets it after its packaging stage): then [`packaged_or_package_all`] takes the
/// `.fmu` files as they are instead of running the 16 cargo builds again in every
/// test binary (about 12 s each even when nothing changed: most of it zig's and
/// cargo's start-up).
pub const PACKAGED_ENV: &str = "FMU_PACKAGE_DONE";

/// The packaged `.fmu` of every FMU crate, as [`package_all`] would return them:
/// without building or packaging when [`PACKAGED_ENV`] is `1` (then a missing file
/// is an error that says so), otherwise by [`package_all`] with a build.
pub fn packaged_or_package_all(
    dir: &Path,
    toolchain: Toolchain,
) -> Result<Vec<PathBuf>, PackageError> {
    if std::env::var(PACKAGED_ENV).as_deref() != Ok("1") {
        return package_all(dir, true, toolchain);
    }
    packaged_files(&Workspace::discover(dir)?)
}

/// The `.fmu` of every FMU crate of `ws` as they are in its target folder; a
/// missing one is an error naming it.
fn packaged_files(ws: &Workspace) -> Result<Vec<PathBuf>, PackageError> {
    if ws.fmus.is_empty() {
        return Err(PackageError::NoFmus);
    }
    ws.fmus
        .iter()
        .map(|f| {
            let path = ws.fmu_dir().join(format!("{}.fmu", f.model_identifier));
            if path.is_file() {
                Ok(path)
            } else {
                Err(PackageError::File {
                    path,
                    message: format!(
                        "not packaged, though {PACKAGED_ENV}=1 says every FMU was: \
                         run `cargo run -p fmu-package`, or unset {PACKAGED_ENV}"
                    ),
                })
            }
        })
        .collect()
}

/// Builds (unless `build` is false) and packages every FMU crate.
pub fn package_all(
    dir: &Path,
    build: bool,
    toolchain: Toolchain,
) -> Result<Vec<PathBuf>, PackageError> {
    let ws = Workspace::discover(dir)?;
    if ws.fmus.is_empty() {
        return Err(PackageError::NoFmus);
    }
    if build {
        ws.build(toolchain)?;
    }
    ws.fmus.iter().map(|f| package(&ws, f, toolchain)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_read_and_errors_are_located() {
        let xml = r#"<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" guid="{g}" modelName="m"><CoSimulation modelIdentifier="m"/><ModelVariables/><ModelStructure/></fmiModelDescription>"#;
        let file = Path::new("m.xml");
        assert_eq!(
            read_header(xml, file).unwrap(),
            DescriptionHeader {
                guid: "{g}".into(),
                model_identifier: "m".into()
            }
        );
        let no_cs = xml.replace(r#"<CoSimulation modelIdentifier="m"/>"#, "");
        assert!(
            read_header(&no_cs, file)
                .unwrap_err()
                .contains("CoSimulation")
        );
        let err = read_header("<fmiModelDescription guid=\"x\"><a></b>", file).unwrap_err();
        assert!(err.starts_with("m.xml:1:"), "{err}");
    }

    #[test]
    fn resources_are_listed_with_forward_slashes_and_links_refused() {
        let dir = tempfile::tempdir().unwrap();
        let res = dir.path().join("resources");
        fs::create_dir_all(res.join("tables/feet")).unwrap();
        fs::write(res.join("a.csv"), "x").unwrap();
        fs::write(res.join("tables/feet/ar14.csv"), "y").unwrap();
        let names: Vec<String> = files_below(&res, "resources/")
            .unwrap()
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        assert_eq!(names, ["resources/a.csv", "resources/tables/feet/ar14.csv"]);
        std::os::unix::fs::symlink(res.join("a.csv"), res.join("link.csv")).unwrap();
        let err = files_below(&res, "resources/").unwrap_err().to_string();
        assert!(err.contains("link.csv") && err.contains("links"), "{err}");
    }

    #[test]
    fn taking_the_fmus_as_packaged_names_a_missing_one_and_what_to_do() {
        let mut ws = Workspace::discover(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap();
        let dir = tempfile::tempdir().unwrap();
        ws.target_dir = dir.path().to_path_buf();
        fs::create_dir_all(ws.fmu_dir()).unwrap();
        for f in &ws.fmus {
            if f.model_identifier != "substrate" {
                fs::write(ws.fmu_dir().join(format!("{}.fmu", f.model_identifier)), "").unwrap();
            }
        }
        let err = packaged_files(&ws).unwrap_err().to_string();
        assert!(
            err.contains(&format!("{}", ws.fmu_dir().join("substrate.fmu").display())),
            "{err}"
        );
        assert!(
            err.contains("FMU_PACKAGE_DONE=1 says every FMU was: run `cargo run -p fmu-package`, or unset FMU_PACKAGE_DONE"),
            "{err}"
        );
        fs::write(ws.fmu_dir().join("substrate.fmu"), "").unwrap();
        assert_eq!(packaged_files(&ws).unwrap().len(), ws.fmus.len());
    }

    #[test]
    fn workspace_lists_the_fmu_crates() {
        let ws = Workspace::discover(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap();
        let ids: Vec<&str> = ws
            .fmus
            .iter()
            .map(|f| f.model_identifier.as_str())
            .collect();
        assert!(ids.contains(&"musculotendon"), "{ids:?}");
        assert!(ws.model_description("musculotendon").is_file());
    }
}
