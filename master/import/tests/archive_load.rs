//! `cosim_fmi::fmu::load`: unpack, parse, validate, find and load the binary.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use cosim_fmi::fmu::{ArchiveError, LoadError, load, load_description};
use zip::write::{SimpleFileOptions, ZipWriter};

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn valid_description() -> Vec<u8> {
    fs::read(manifest().join("tests/fixtures/descriptions/valid.xml")).unwrap()
}

fn write_zip(path: &Path, entries: &[(&str, &[u8])]) {
    let mut zip = ZipWriter::new(fs::File::create(path).unwrap());
    for (name, content) in entries {
        zip.start_file(*name, SimpleFileOptions::default()).unwrap();
        zip.write_all(content).unwrap();
    }
    zip.finish().unwrap();
}

/// The FMU packaged by `cargo run -p fmu-package`.
fn packaged_musculotendon() -> Option<PathBuf> {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest().join("../../target"));
    let path = target.join("fmus/musculotendon.fmu");
    if path.is_file() {
        Some(path)
    } else if std::env::var("FMU_PACKAGE_DONE").as_deref() == Ok("1") {
        // scripts/test.sh has packaged every FMU: a missing one is a failure there.
        panic!("{} is missing though FMU_PACKAGE_DONE=1", path.display());
    } else {
        eprintln!(
            "skipped: {} does not exist; build it with `cargo run -p fmu-package`",
            path.display()
        );
        None
    }
}

#[test]
fn loads_the_packaged_musculotendon_fmu() {
    let Some(fmu) = packaged_musculotendon() else {
        return;
    };
    let cache = tempfile::tempdir().unwrap();
    let loaded = load(&fmu, cache.path()).unwrap_or_else(|e| panic!("{e}"));
    assert!(loaded.dir.starts_with(cache.path()));
    assert_eq!(loaded.description.model_identifier(), Some("musculotendon"));
    assert_eq!(
        loaded.description.file,
        loaded.dir.join("modelDescription.xml")
    );
    assert_eq!(loaded.description.model_structure.outputs.len(), 8);
    // No resources folder in the archive: the unpacked FMU gets an empty one, whose
    // URI fmi2Instantiate gets (never NULL).
    assert_eq!(loaded.resources_dir(), loaded.dir.join("resources"));
    assert!(loaded.resources_dir().is_dir());
    assert_eq!(fs::read_dir(loaded.resources_dir()).unwrap().count(), 0);
    assert!(format!("{:?}", loaded.binary).contains("musculotendon.so"));
    // Loading again reuses the unpacked directory.
    let again = load(&fmu, cache.path()).unwrap();
    assert_eq!(again.dir, loaded.dir);
}

#[test]
fn an_invalid_description_lists_every_error_and_not_its_warnings() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = temp.path().join("invalid.fmu");
    // An error (k has no start value) and a warning (an undeclared unit only
    // labels the results).
    let description = String::from_utf8(valid_description())
        .unwrap()
        .replace("<Real unit=\"m\" start=\"1\"/>", "<Real unit=\"N\"/>");
    write_zip(&fmu, &[("modelDescription.xml", description.as_bytes())]);
    let error = load(&fmu, &temp.path().join("cache")).unwrap_err();
    let ArchiveError::InvalidDescription { problems, .. } = &error else {
        panic!("{error:?}");
    };
    assert_eq!(problems.len(), 1, "{problems:#?}");
    let message = error.to_string();
    let lines: Vec<&str> = message.lines().collect();
    assert_eq!(lines.len(), 2, "{message}");
    assert!(
        lines[0].ends_with("modelDescription.xml has 1 problem:"),
        "{message}"
    );
    assert!(lines[1].contains(":8:5: variable \"k\": "), "{message}");
    assert!(lines[1].contains("needs a start value"), "{message}");
    assert!(
        !message.contains("unit \"N\""),
        "a warning is not an error: {message}"
    );
    let md = cosim_fmi::description::parse(&description, Path::new("m.xml")).unwrap();
    let warnings = cosim_fmi::fmu::description_warnings(&md);
    assert_eq!(warnings.len(), 1, "{warnings:#?}");
    assert!(
        warnings[0].message.contains("unit \"N\" is not declared"),
        "{warnings:#?}"
    );
}

#[test]
fn an_unparsable_description_is_reported_with_its_position() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = temp.path().join("broken.fmu");
    write_zip(
        &fmu,
        &[(
            "modelDescription.xml",
            b"<fmiModelDescription fmiVersion=\"1.0\"/>",
        )],
    );
    let error = load(&fmu, &temp.path().join("cache")).unwrap_err();
    assert!(matches!(error, ArchiveError::Description(_)), "{error:?}");
    let message = error.to_string();
    assert!(message.contains("modelDescription.xml:1:1: "), "{message}");
    assert!(message.contains("only FMI 2.0"), "{message}");
}

#[test]
#[cfg(target_os = "linux")]
fn a_missing_binary_lists_the_platforms() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = temp.path().join("windows_only.fmu");
    write_zip(
        &fmu,
        &[
            ("modelDescription.xml", &valid_description()),
            ("binaries/win64/fixture.dll", b"MZ"),
        ],
    );
    let error = load(&fmu, &temp.path().join("cache")).unwrap_err();
    assert!(
        matches!(error, ArchiveError::NoPlatformBinary { .. }),
        "{error:?}"
    );
    assert!(
        error.to_string().contains("binaries only for win64"),
        "{error}"
    );
    // Also when its description has problems: the platform is what stops it here.
    let broken = temp.path().join("windows_only_broken.fmu");
    let description = String::from_utf8(valid_description())
        .unwrap()
        .replace("<Real unit=\"m\" start=\"1\"/>", "<Real/>");
    write_zip(
        &broken,
        &[
            ("modelDescription.xml", description.as_bytes()),
            ("binaries/win64/fixture.dll", b"MZ"),
        ],
    );
    assert!(load_description(&broken, &temp.path().join("cache")).is_err());
    let error = load(&broken, &temp.path().join("cache")).unwrap_err();
    assert!(
        matches!(error, ArchiveError::NoPlatformBinary { .. }),
        "{error:?}"
    );
}

#[test]
#[cfg(target_os = "linux")]
fn a_binary_that_does_not_load_is_a_load_error() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = temp.path().join("garbage.fmu");
    write_zip(
        &fmu,
        &[
            ("modelDescription.xml", &valid_description()),
            ("binaries/linux64/fixture.so", b"not an ELF file"),
        ],
    );
    let error = load(&fmu, &temp.path().join("cache")).unwrap_err();
    assert!(
        matches!(error, ArchiveError::Binary(LoadError::Open { .. })),
        "{error:?}"
    );
}

#[test]
#[cfg(target_os = "linux")]
fn loads_a_compiled_c_fmu_with_resources() {
    let temp = tempfile::tempdir().unwrap();
    let library = temp.path().join("fixture.so");
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let output = Command::new(&compiler)
        .args(["-shared", "-fPIC", "-O1", "-o"])
        .arg(&library)
        .arg(manifest().join("../fixtures/cfmu/minimal.c"))
        .output()
        .unwrap_or_else(|error| panic!("running the C compiler `{compiler}`: {error}"));
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let fmu = temp.path().join("fixture.fmu");
    write_zip(
        &fmu,
        &[
            ("modelDescription.xml", &valid_description()),
            ("binaries/linux64/fixture.so", &fs::read(&library).unwrap()),
            ("resources/table.csv", b"t,x\n"),
        ],
    );
    let loaded = load(&fmu, &temp.path().join("cache")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.resources_dir(), loaded.dir.join("resources"));
    assert!(loaded.resources_dir().join("table.csv").is_file());
    assert_eq!(loaded.description.guid, "{fixture}");
}
