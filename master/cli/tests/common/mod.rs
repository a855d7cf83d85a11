//! Helpers of the command-line tests: the test C FMU (`../fixtures/cfmu/minimal.c`)
//! compiled and packed as vendor exports are, and `cosim` run on it.
#![allow(dead_code)] // each test file uses some of them

use std::fs;
use std::io::Write;
use std::path::Path;
use std::process::Command;

use zip::write::{SimpleFileOptions, ZipWriter};

pub fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The C FMU's modelDescription.
pub fn description() -> String {
    fs::read_to_string(manifest().join("../fixtures/cfmu/modelDescription.xml")).unwrap()
}

/// The C FMU compiled with `defines` into `dir`, as the library's bytes.
pub fn compile(dir: &Path, defines: &[&str]) -> Vec<u8> {
    let library = dir.join("minimal.so");
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let output = Command::new(&compiler)
        .args(["-shared", "-fPIC", "-O1", "-o"])
        .arg(&library)
        .arg(manifest().join("../fixtures/cfmu/minimal.c"))
        .args(defines)
        .output()
        .unwrap_or_else(|e| panic!("running the C compiler `{compiler}`: {e}"));
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    fs::read(&library).unwrap()
}

/// An .fmu of `description`, with the binary if given (and no `resources/`).
pub fn pack(path: &Path, description: &str, binary: Option<&[u8]>) {
    let mut zip = ZipWriter::new(fs::File::create(path).unwrap());
    zip.start_file("modelDescription.xml", SimpleFileOptions::default())
        .unwrap();
    zip.write_all(description.as_bytes()).unwrap();
    if let Some(b) = binary {
        zip.start_file("binaries/linux64/minimal.so", SimpleFileOptions::default())
            .unwrap();
        zip.write_all(b).unwrap();
    }
    zip.finish().unwrap();
}

/// The C FMU compiled with `defines`, packed into `fmu` with its modelDescription
/// and its binary only (no `resources/`).
pub fn vendor_fmu(dir: &Path, fmu: &Path, defines: &[&str]) {
    vendor_fmu_described(dir, fmu, defines, |xml| xml);
}

/// The same with the modelDescription edited by `edit`.
pub fn vendor_fmu_described(
    dir: &Path,
    fmu: &Path,
    defines: &[&str],
    edit: impl FnOnce(String) -> String,
) {
    let binary = compile(dir, defines);
    pack(fmu, &edit(description()), Some(&binary));
}

/// `cosim --cache <dir>/cache ARGS` in `dir`, as it ended.
pub fn cosim_output(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("--cache")
        .arg(dir.join("cache"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// [`cosim_output`]: its exit code and output (stdout, then stderr).
pub fn cosim(dir: &Path, args: &[&str]) -> (i32, String) {
    let out = cosim_output(dir, args);
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap_or(-1), text)
}
