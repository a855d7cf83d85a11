//! Where a result came from: the master's version and commit, the experiment file
//! and its SHA-256, the overrides, every FMU's GUID and SHA-256, the host and the
//! time the run started. `cosim run` writes it beside the results
//! (`X.provenance.json`) and into the summary JSON; `cosim sweep` beside the
//! sweep's summary.

use std::io::Read;
use std::path::Path;

use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::Setup;

/// An FMU of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FmuIdentity {
    pub instance: String,
    /// The `.fmu` file (or unpacked folder, or `linked:<id>` for a linked model).
    pub file: String,
    pub guid: String,
    /// Of the `.fmu` file (none for a folder or a linked model).
    pub sha256: Option<String>,
}

/// The experiment file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FileIdentity {
    pub file: String,
    pub sha256: String,
}

/// Where a result came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    pub cosim_version: &'static str,
    /// The commit the program was built from, as the program says
    /// ([`Provenance::with_commit`]); `unknown` by default.
    pub commit: String,
    /// None for an experiment built in code (or an FMU run alone).
    pub experiment: Option<FileIdentity>,
    /// The files the experiment file extends, nearest first.
    pub extends: Vec<FileIdentity>,
    /// `--set` overrides, as given.
    pub overrides: Vec<String>,
    /// The program's command line (times, input files, isolation and replays given
    /// there change results too).
    pub command: Vec<String>,
    pub fmus: Vec<FmuIdentity>,
    /// The tables that drive inputs (`kind = "table"`, `--input`), each once.
    pub inputs: Vec<FileIdentity>,
    pub host: String,
    /// When it was taken (the start of the run), RFC 3339, UTC.
    pub started: String,
}

/// A path as provenance shows it: absolute, with `.` and `..` folded away
/// (`/lab/experiments/../target/fmus/jumper.fmu` is `/lab/target/fmus/jumper.fmu`),
/// lexically: symbolic links are kept as the user named them.
pub fn shown(path: &Path) -> String {
    use std::path::Component;
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut out = std::path::PathBuf::new();
    for c in absolute.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !matches!(
                    out.components().next_back(),
                    None | Some(Component::RootDir)
                ) {
                    out.pop();
                }
            }
            other => out.push(other),
        }
    }
    out.display().to_string()
}

/// This machine's name (empty if it cannot be read).
fn host_name() -> String {
    #[cfg(unix)]
    return nix::unistd::gethostname()
        .map(|h| h.to_string_lossy().into_owned())
        .unwrap_or_default();
    #[cfg(not(unix))]
    return std::env::var("COMPUTERNAME").unwrap_or_default();
}

/// The SHA-256 of a file, in hex; none if it is not a readable file.
pub fn sha256_file(path: &Path) -> Option<String> {
    let mut file = std::fs::File::open(path).ok()?;
    if !file.metadata().ok()?.is_file() {
        return None;
    }
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut buffer).ok()?;
        if n == 0 {
            break;
        }
        hasher.update(&buffer[..n]);
    }
    Some(
        hasher
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect(),
    )
}

impl Provenance {
    /// Of a set-up experiment, with the overrides given to it; the time is now.
    pub fn of(setup: &Setup, overrides: &[String]) -> Provenance {
        let resolved = setup.resolved();
        let experiment = sha256_file(&resolved.file).map(|sha256| FileIdentity {
            file: shown(&resolved.file),
            sha256,
        });
        let extends = resolved
            .extends
            .iter()
            .filter_map(|f| {
                Some(FileIdentity {
                    file: shown(f),
                    sha256: sha256_file(f)?,
                })
            })
            .collect();
        let fmus = resolved
            .instances
            .iter()
            .map(|i| FmuIdentity {
                instance: i.name.clone(),
                file: shown(&i.fmu),
                guid: setup
                    .description(&i.name)
                    .map(|d| d.guid.clone())
                    .unwrap_or_default(),
                sha256: sha256_file(&i.fmu),
            })
            .collect();
        let mut inputs: Vec<FileIdentity> = Vec::new();
        for s in &resolved.sources {
            if let crate::experiment::Signal::Table(t) = &s.signal {
                let file = shown(&t.file);
                if !inputs.iter().any(|i| i.file == file)
                    && let Some(sha256) = sha256_file(&t.file)
                {
                    inputs.push(FileIdentity { file, sha256 });
                }
            }
        }
        Provenance {
            cosim_version: env!("CARGO_PKG_VERSION"),
            commit: "unknown".into(),
            experiment,
            extends,
            overrides: overrides.to_vec(),
            command: std::env::args().collect(),
            fmus,
            inputs,
            host: host_name(),
            started: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        }
    }

    /// The commit of the program that runs (the `cosim` program records its own).
    pub fn with_commit(mut self, commit: &str) -> Provenance {
        commit.clone_into(&mut self.commit);
        self
    }

    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_shown_absolute_without_dot_dot() {
        assert_eq!(
            shown(Path::new("/lab/experiments/../target/./fmus/jumper.fmu")),
            "/lab/target/fmus/jumper.fmu"
        );
        assert_eq!(shown(Path::new("/../a")), "/a");
        let relative = shown(Path::new("x/../y.toml"));
        assert!(
            relative.starts_with('/') && relative.ends_with("/y.toml") && !relative.contains("..")
        );
    }

    #[test]
    fn a_file_is_hashed_as_sha256() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x");
        std::fs::write(&path, b"abc").unwrap();
        // The standard's test vector for "abc".
        assert_eq!(
            sha256_file(&path).as_deref(),
            Some("ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad")
        );
        assert_eq!(sha256_file(dir.path()), None);
        assert_eq!(sha256_file(&dir.path().join("missing")), None);
    }

    #[test]
    fn the_provenance_names_the_experiment_its_fmus_and_the_build() {
        use crate::experiment::{Experiment, InstanceSpec};
        let exp = Experiment::new(0.0, 0.01, 1e-3).instance(
            "ground",
            InstanceSpec::fmu(crate::model::linked::<substrate::Substrate>()),
        );
        let setup = Setup::new(&exp, &crate::SessionOptions::default()).unwrap();
        let p = Provenance::of(&setup, &["ground.preset=2".into()]);
        assert_eq!(p.cosim_version, env!("CARGO_PKG_VERSION"));
        assert_eq!(p.commit, "unknown");
        assert_eq!(p.clone().with_commit("abc").commit, "abc");
        assert_eq!(p.experiment, None, "built in code: no file");
        assert_eq!(p.overrides, ["ground.preset=2"]);
        assert_eq!(p.fmus.len(), 1);
        assert_eq!(p.fmus[0].instance, "ground");
        assert!(p.fmus[0].guid.starts_with('{'), "{:?}", p.fmus[0]);
        assert_eq!(p.fmus[0].sha256, None, "a linked model has no file");
        assert!(
            p.started.ends_with('Z') && p.started.len() == 20,
            "{}",
            p.started
        );
        let json = p.to_json();
        assert_eq!(json["overrides"][0], "ground.preset=2");
    }
}
