//! Shared by the integration tests: packaged FMUs, the C test FMU, the cosim binary.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Builds and packages every FMU of ours once per test binary (or takes them as
/// scripts/test.sh has just packaged them: `fmu_package::PACKAGED_ENV`).
pub fn packaged() -> &'static [PathBuf] {
    static FMUS: OnceLock<Vec<PathBuf>> = OnceLock::new();
    FMUS.get_or_init(|| {
        fmu_package::packaged_or_package_all(&workspace_root(), fmu_package::Toolchain::Portable)
            .unwrap_or_else(|e| panic!("{e}"))
    })
}

/// Unpacks an `.fmu` into `into`, as an importer would; every entry's path uses
/// forward slashes (the standard's, and what a Linux importer can unpack).
pub fn unpack_into(fmu: &Path, into: &Path) {
    let file = std::fs::File::open(fmu).unwrap();
    let mut archive = zip::ZipArchive::new(file).unwrap();
    for i in 0..archive.len() {
        let entry = archive.by_index(i).unwrap();
        assert!(
            !entry.name().contains('\\'),
            "forward slashes only: {}",
            entry.name()
        );
    }
    archive.extract(into).unwrap();
}

pub fn musculotendon_fmu() -> PathBuf {
    packaged()
        .iter()
        .find(|p| p.file_stem().unwrap() == "musculotendon")
        .expect("musculotendon.fmu")
        .clone()
}

/// The "foreign" C FMU of the master's tests (Integer/Boolean/String variables,
/// a resources folder, fmi2Discard, crash and error hooks), compiled and zipped into `dir`.
pub fn minimal_fmu(dir: &Path) -> PathBuf {
    minimal_fmu_with(dir, "minimal.fmu", |xml| xml)
}

/// The C test FMU with its modelDescription passed through `edit` first.
pub fn minimal_fmu_with(dir: &Path, name: &str, edit: impl FnOnce(String) -> String) -> PathBuf {
    let fixtures = workspace_root().join("master/fixtures/cfmu");
    let so = dir.join("minimal.so");
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&compiler)
        .args(["-shared", "-fPIC", "-O2", "-o"])
        .arg(&so)
        .arg(fixtures.join("minimal.c"))
        .output()
        .unwrap_or_else(|e| panic!("running {compiler}: {e}"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fmu = dir.join(name);
    let xml = edit(std::fs::read_to_string(fixtures.join("modelDescription.xml")).unwrap());
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    for (name, data) in [
        ("modelDescription.xml", xml.into_bytes()),
        ("binaries/linux64/minimal.so", std::fs::read(&so).unwrap()),
        (
            "resources/readme.txt",
            b"resources of the minimal FMU\n".to_vec(),
        ),
    ] {
        zip.start_file(name, opts).unwrap();
        zip.write_all(&data).unwrap();
    }
    zip.finish().unwrap();
    fmu
}

/// The `cosim` binary (built by `cargo test --workspace`; built here if missing).
pub fn cosim() -> PathBuf {
    static EXE: OnceLock<PathBuf> = OnceLock::new();
    EXE.get_or_init(|| {
        let exe = std::env::current_exe().unwrap();
        let path = exe.parent().unwrap().parent().unwrap().join("cosim");
        if !path.is_file() {
            let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
                .args(["build", "-p", "cosim", "--bin", "cosim"])
                .current_dir(workspace_root())
                .status()
                .unwrap();
            assert!(status.success());
        }
        path
    })
    .clone()
}

/// Runs `cosim` with `args`, a private cache dir under `dir`.
pub fn run_cosim(dir: &Path, args: &[&str]) -> Output {
    Command::new(cosim())
        .arg("--cache")
        .arg(dir.join("cache"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Reads a results CSV: header names (without units) and rows.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let r = cosim_core::observer::Results::read(path).unwrap_or_else(|e| panic!("{e}"));
    for row in &r.rows {
        assert_eq!(row.len(), r.columns.len(), "every row is complete");
    }
    (r.columns.into_iter().map(|c| c.name).collect(), r.rows)
}

/// Reads any CSV file (a sweep's summary): the header and the rows, as text.
pub fn read_table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut csv =
        csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = csv.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = csv
        .records()
        .map(|r| r.unwrap().iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

pub fn column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let k = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    rows.iter().map(|r| r[k]).collect()
}

/// The column names, every recorded row (time first) and the metrics of a run,
/// values as bits: two runs compared bit for bit.
pub type RunBits = (Vec<String>, Vec<Vec<u64>>, Vec<(String, u64)>);

/// Runs `exp` to the end (FMUs unpacked into `cache`) and gives its [`RunBits`].
pub fn run_bits(exp: &cosim_core::experiment::Experiment, cache: &Path) -> RunBits {
    let options = cosim_core::SessionOptions {
        cache_dir: cache.to_path_buf(),
        ..cosim_core::SessionOptions::default()
    };
    let mut session = cosim_core::Session::new(exp, &options).unwrap();
    let rec = cosim_core::observer::MemoryRecorder::shared();
    session.observe(Box::new(rec.clone()));
    let summary = session.run().unwrap();
    let rec = rec.lock();
    let names = rec.columns.iter().map(|c| c.name.clone()).collect();
    let rows = rec
        .times
        .iter()
        .zip(&rec.rows)
        .map(|(t, r)| std::iter::once(t).chain(r).map(|x| x.to_bits()).collect())
        .collect();
    let metrics = summary
        .metrics
        .iter()
        .map(|(n, v)| (n.clone(), v.to_bits()))
        .collect();
    (names, rows, metrics)
}
