//! Unpacking FMU archives: zips built in a temporary directory per test, from a
//! valid minimal layout to zip slips, symbolic links and zip bombs.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use cosim_fmi::fmu::{ArchiveError, Limits, binary_path, unpack, unpack_with_limits};
use zip::CompressionMethod;
use zip::write::{SimpleFileOptions, ZipWriter};

fn description() -> Vec<u8> {
    fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/descriptions/valid.xml"))
        .unwrap()
}

fn options() -> SimpleFileOptions {
    SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .unix_permissions(0o644)
}

/// Writes a zip with these (name, content) file entries; names ending in `/` are directories.
fn write_zip(path: &Path, entries: &[(&str, &[u8])]) {
    let mut zip = ZipWriter::new(fs::File::create(path).unwrap());
    for (name, content) in entries {
        if name.ends_with('/') {
            zip.add_directory(*name, options()).unwrap();
        } else {
            zip.start_file(*name, options()).unwrap();
            zip.write_all(content).unwrap();
        }
    }
    zip.finish().unwrap();
}

/// A valid minimal FMU layout without a binary.
fn minimal_fmu(dir: &Path) -> PathBuf {
    let path = dir.join("minimal.fmu");
    let description = description();
    write_zip(
        &path,
        &[
            ("modelDescription.xml", &description),
            ("documentation/", b""),
            ("documentation/index.html", b"<html></html>"),
            ("resources/data/table.csv", b"t,x\n0,1\n"),
        ],
    );
    path
}

fn entries_of(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn unpacks_a_minimal_fmu_into_the_cache() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = minimal_fmu(temp.path());
    let cache = temp.path().join("cache");
    let dir = unpack(&fmu, &cache).unwrap();
    assert_eq!(dir.parent(), Some(cache.as_path()));
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with("minimal-") && name.len() == "minimal-".len() + 16,
        "{name}"
    );
    assert_eq!(
        fs::read(dir.join("modelDescription.xml")).unwrap(),
        description()
    );
    assert_eq!(
        fs::read(dir.join("resources/data/table.csv")).unwrap(),
        b"t,x\n0,1\n"
    );
    assert!(dir.join("documentation/index.html").is_file());
    // Only the complete entry is left in the cache: no temporary directories.
    assert_eq!(entries_of(&cache), vec![name]);
}

#[test]
fn reuses_a_complete_cache_entry() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = minimal_fmu(temp.path());
    let cache = temp.path().join("cache");
    let first = unpack(&fmu, &cache).unwrap();
    fs::write(first.join("sentinel"), b"still here").unwrap();
    let second = unpack(&fmu, &cache).unwrap();
    assert_eq!(first, second);
    assert!(
        second.join("sentinel").is_file(),
        "the entry was unpacked again"
    );

    // A relative path to the same file hits the same entry.
    let relative_cache = cache.clone();
    let from_other_spelling =
        unpack(&temp.path().join(".").join("minimal.fmu"), &relative_cache).unwrap();
    assert_eq!(from_other_spelling, first);

    // A changed FMU (other size) gets a new entry.
    let description = description();
    write_zip(
        &fmu,
        &[
            ("modelDescription.xml", &description),
            ("resources/extra.txt", b"new"),
        ],
    );
    let third = unpack(&fmu, &cache).unwrap();
    assert_ne!(third, first);
    assert!(third.join("resources/extra.txt").is_file());
}

#[test]
fn replaces_an_incomplete_cache_entry() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = minimal_fmu(temp.path());
    let cache = temp.path().join("cache");
    let dir = unpack(&fmu, &cache).unwrap();
    // Simulate a half-written entry (as an older unpacker could leave): no marker.
    let marker: Vec<PathBuf> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    assert_eq!(marker.len(), 1, "one marker file: {marker:?}");
    fs::remove_file(&marker[0]).unwrap();
    fs::remove_file(dir.join("resources/data/table.csv")).unwrap();
    let again = unpack(&fmu, &cache).unwrap();
    assert_eq!(again, dir);
    assert!(dir.join("resources/data/table.csv").is_file());
    assert!(marker[0].is_file());
}

#[test]
fn a_directory_is_returned_unchanged() {
    let temp = tempfile::tempdir().unwrap();
    let unpacked = temp.path().join("unpacked");
    fs::create_dir(&unpacked).unwrap();
    let error = unpack(&unpacked, temp.path()).unwrap_err();
    assert!(
        matches!(error, ArchiveError::MissingModelDescription { .. }),
        "{error}"
    );
    fs::write(unpacked.join("modelDescription.xml"), description()).unwrap();
    assert_eq!(unpack(&unpacked, temp.path()).unwrap(), unpacked);
}

/// Unpacking must fail without writing anything outside the cache, nor a cache entry.
fn refused(entries: &[(&str, &[u8])]) -> (ArchiveError, String) {
    let temp = tempfile::tempdir().unwrap();
    let fmu = temp.path().join("bad.fmu");
    write_zip(&fmu, entries);
    let cache = temp.path().join("cache");
    let error = unpack(&fmu, &cache).unwrap_err();
    assert!(!temp.path().join("evil.txt").exists());
    if cache.exists() {
        assert!(entries_of(&cache).is_empty(), "{:?}", entries_of(&cache));
    }
    let message = error.to_string();
    assert!(message.contains(&fmu.display().to_string()), "{message}");
    (error, message)
}

#[test]
fn refuses_parent_directory_entries() {
    let description = description();
    let (error, message) = refused(&[
        ("modelDescription.xml", &description),
        ("../evil.txt", b"x"),
    ]);
    assert!(
        matches!(error, ArchiveError::UnsafePath { .. }),
        "{error:?}"
    );
    assert!(
        message.contains("\"../evil.txt\"") && message.contains("'..'"),
        "{message}"
    );
    let (error, _) = refused(&[
        ("modelDescription.xml", &description),
        ("resources/../../evil.txt", b"x"),
    ]);
    assert!(
        matches!(error, ArchiveError::UnsafePath { .. }),
        "{error:?}"
    );
}

#[test]
fn refuses_absolute_entries() {
    let description = description();
    let (error, message) = refused(&[("modelDescription.xml", &description), ("/abs/path", b"x")]);
    assert!(
        matches!(error, ArchiveError::UnsafePath { .. }),
        "{error:?}"
    );
    assert!(
        message.contains("\"/abs/path\"") && message.contains("absolute"),
        "{message}"
    );
    let (_, message) = refused(&[
        ("modelDescription.xml", &description),
        ("C:/evil.txt", b"x"),
    ]);
    assert!(message.contains("drive letter"), "{message}");
}

#[test]
fn refuses_backslash_entries() {
    let description = description();
    let (error, message) = refused(&[
        ("modelDescription.xml", &description),
        ("..\\evil.txt", b"x"),
    ]);
    assert!(
        matches!(error, ArchiveError::UnsafePath { .. }),
        "{error:?}"
    );
    assert!(message.contains("backslash"), "{message}");
}

#[test]
fn refuses_symlink_entries() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = temp.path().join("link.fmu");
    let mut zip = ZipWriter::new(fs::File::create(&fmu).unwrap());
    zip.start_file("modelDescription.xml", options()).unwrap();
    zip.write_all(&description()).unwrap();
    zip.add_symlink("resources/passwd", "/etc/passwd", options())
        .unwrap();
    zip.finish().unwrap();
    let cache = temp.path().join("cache");
    let error = unpack(&fmu, &cache).unwrap_err();
    assert!(matches!(error, ArchiveError::Symlink { .. }), "{error:?}");
    let message = error.to_string();
    assert!(
        message.contains("\"resources/passwd\"") && message.contains("symbolic link"),
        "{message}"
    );
    assert!(!cache.join("resources").exists());
}

/// An FMU with `big.bin`: 2 MiB of zeros, deflated.
fn bomb(dir: &Path, method: CompressionMethod) -> PathBuf {
    let path = dir.join("bomb.fmu");
    let mut zip = ZipWriter::new(fs::File::create(&path).unwrap());
    zip.start_file("modelDescription.xml", options()).unwrap();
    zip.write_all(&description()).unwrap();
    let level = (method == CompressionMethod::Deflated).then_some(9);
    let big = options()
        .compression_method(method)
        .compression_level(level);
    zip.start_file("resources/big.bin", big).unwrap();
    zip.write_all(&vec![0u8; 2 << 20]).unwrap();
    zip.finish().unwrap();
    path
}

#[test]
fn refuses_a_high_compression_ratio() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = bomb(temp.path(), CompressionMethod::Deflated);
    let cache = temp.path().join("cache");
    let error = unpack(&fmu, &cache).unwrap_err();
    let ArchiveError::CompressionRatio {
        entry,
        size,
        compressed,
        limit,
        ..
    } = &error
    else {
        panic!("{error:?}");
    };
    assert_eq!(
        (entry.as_str(), *size, *limit),
        ("resources/big.bin", 2 << 20, 1000)
    );
    assert!(size / compressed > 1000);
    let message = error.to_string();
    assert!(
        message.contains("zip bomb") && message.contains("max_ratio"),
        "{message}"
    );
    // A looser limit lets it through.
    let limits = Limits {
        max_ratio: 100_000,
        ..Limits::default()
    };
    let dir = unpack_with_limits(&fmu, &cache, limits).unwrap();
    assert_eq!(
        fs::metadata(dir.join("resources/big.bin")).unwrap().len(),
        2 << 20
    );
}

#[test]
fn refuses_a_total_size_above_the_limit() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = bomb(temp.path(), CompressionMethod::Stored);
    let limits = Limits {
        max_total: 1 << 20,
        ..Limits::default()
    };
    let error = unpack_with_limits(&fmu, &temp.path().join("cache"), limits).unwrap_err();
    assert!(
        matches!(error, ArchiveError::TooLarge { limit: 1048576, .. }),
        "{error:?}"
    );
    assert!(error.to_string().contains("max_total"), "{error}");
}

/// Many entries, each under the per-entry ratio (and the per-entry size it applies
/// above), together far more than the archive's size: refused, with the sizes.
#[test]
fn refuses_an_archive_that_unpacks_to_far_more_than_its_size() {
    let temp = tempfile::tempdir().unwrap();
    let path = temp.path().join("many.fmu");
    let mut zip = ZipWriter::new(fs::File::create(&path).unwrap());
    zip.start_file("modelDescription.xml", options()).unwrap();
    zip.write_all(&description()).unwrap();
    for k in 0..8 {
        let deflated = options()
            .compression_method(CompressionMethod::Deflated)
            .compression_level(Some(9));
        zip.start_file(format!("resources/part{k}.bin"), deflated)
            .unwrap();
        zip.write_all(&vec![0u8; 600_000]).unwrap();
    }
    zip.finish().unwrap();
    let archive = fs::metadata(&path).unwrap().len();
    let limits = Limits {
        max_archive_ratio: 100,
        archive_ratio_min_size: 1 << 20,
        ..Limits::default()
    };
    let error = unpack_with_limits(&path, &temp.path().join("cache"), limits).unwrap_err();
    let ArchiveError::ArchiveRatio {
        archive: a,
        total,
        limit,
        ..
    } = &error
    else {
        panic!("{error:?}");
    };
    assert_eq!((*a, *limit), (archive, 100));
    assert!(
        *total > 100 * archive && *total <= 8 * 600_000 + 10_000,
        "{error}"
    );
    let message = error.to_string();
    assert!(
        message.contains("zip bomb") && message.contains("max_archive_ratio"),
        "{message}"
    );
    // Under the default limits (above 256 MiB only) it unpacks.
    unpack(&path, &temp.path().join("cache")).unwrap();
}

/// Rewrites the declared uncompressed size of `entry` in its local and central headers.
fn lie_about_size(bytes: &mut [u8], entry: &str, size: u32) {
    let mut patched = 0;
    for i in 0..bytes.len().saturating_sub(46) {
        // (offset of the name length, of the name, of the uncompressed size)
        let (name_length_at, name_at, size_at) = match &bytes[i..i + 4] {
            b"PK\x03\x04" => (26, 30, 22),
            b"PK\x01\x02" => (28, 46, 24),
            _ => continue,
        };
        let name_length =
            u16::from_le_bytes([bytes[i + name_length_at], bytes[i + name_length_at + 1]]) as usize;
        if bytes.get(i + name_at..i + name_at + name_length) == Some(entry.as_bytes()) {
            let at = i + size_at;
            bytes[at..at + 4].copy_from_slice(&size.to_le_bytes());
            patched += 1;
        }
    }
    assert_eq!(patched, 2, "local and central header of {entry}");
}

#[test]
fn counts_bytes_when_declared_sizes_lie() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = bomb(temp.path(), CompressionMethod::Deflated);
    let mut bytes = fs::read(&fmu).unwrap();
    lie_about_size(&mut bytes, "resources/big.bin", 1000);
    fs::write(&fmu, &bytes).unwrap();
    let cache = temp.path().join("cache");
    let error = unpack(&fmu, &cache).unwrap_err();
    assert!(
        matches!(error, ArchiveError::SizeMismatch { declared: 1000, .. }),
        "{error:?}"
    );
    assert!(
        error.to_string().contains("\"resources/big.bin\""),
        "{error}"
    );
    assert!(entries_of(&cache).is_empty(), "{:?}", entries_of(&cache));
}

#[test]
fn refuses_what_is_not_an_fmu() {
    let temp = tempfile::tempdir().unwrap();
    let cache = temp.path().join("cache");
    let missing = temp.path().join("missing.fmu");
    let error = unpack(&missing, &cache).unwrap_err();
    assert!(matches!(error, ArchiveError::NotFound { .. }), "{error:?}");

    let text = temp.path().join("text.fmu");
    fs::write(&text, b"this is not a zip file").unwrap();
    let error = unpack(&text, &cache).unwrap_err();
    assert!(matches!(error, ArchiveError::NotZip { .. }), "{error:?}");
    assert!(
        error.to_string().contains("not a valid zip archive"),
        "{error}"
    );

    let (error, message) = refused(&[("documentation/index.html", b"<html/>")]);
    assert!(
        matches!(
            error,
            ArchiveError::MissingModelDescription { nested: None, .. }
        ),
        "{error:?}"
    );
    assert!(
        message.contains("no modelDescription.xml at its root"),
        "{message}"
    );

    let description = description();
    let (_, message) = refused(&[("model/modelDescription.xml", &description)]);
    assert!(
        message.contains("\"model/modelDescription.xml\"") && message.contains("enclosing folder"),
        "{message}"
    );
}

#[test]
fn corrupt_entry_data() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = temp.path().join("corrupt.fmu");
    let payload = b"0123456789abcdef".repeat(64);
    let mut zip = ZipWriter::new(fs::File::create(&fmu).unwrap());
    zip.start_file("modelDescription.xml", options()).unwrap();
    zip.write_all(&description()).unwrap();
    zip.start_file(
        "resources/data.bin",
        options().compression_method(CompressionMethod::Stored),
    )
    .unwrap();
    zip.write_all(&payload).unwrap();
    zip.finish().unwrap();
    let mut bytes = fs::read(&fmu).unwrap();
    let at = bytes
        .windows(payload.len())
        .position(|w| w == payload.as_slice())
        .unwrap();
    bytes[at + 10] ^= 0xff;
    fs::write(&fmu, &bytes).unwrap();
    let cache = temp.path().join("cache");
    let error = unpack(&fmu, &cache).unwrap_err();
    assert!(
        matches!(error, ArchiveError::CorruptEntry { .. }),
        "{error:?}"
    );
    assert!(
        error.to_string().contains("\"resources/data.bin\""),
        "{error}"
    );
    assert!(entries_of(&cache).is_empty());
}

#[test]
#[cfg(target_os = "linux")]
fn binary_path_lists_the_platforms_present() {
    let temp = tempfile::tempdir().unwrap();
    let dir = temp.path();
    fs::create_dir_all(dir.join("binaries/win64")).unwrap();
    fs::create_dir_all(dir.join("binaries/darwin64")).unwrap();
    fs::write(dir.join("binaries/win64/x.dll"), b"").unwrap();
    fs::write(dir.join("binaries/darwin64/x.dylib"), b"").unwrap();
    let error = binary_path(dir, "x").unwrap_err();
    assert!(
        matches!(error, ArchiveError::NoPlatformBinary { .. }),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(message.contains("no linux64 binary"), "{message}");
    assert!(message.contains("darwin64, win64"), "{message}");

    fs::create_dir_all(dir.join("binaries/linux64")).unwrap();
    fs::write(dir.join("binaries/linux64/other.so"), b"").unwrap();
    fs::write(dir.join("binaries/linux64/readme.txt"), b"").unwrap();
    let error = binary_path(dir, "x").unwrap_err();
    assert!(
        matches!(error, ArchiveError::BinaryNameMismatch { .. }),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(
        message.contains("binaries/linux64/x.so") && message.contains("other.so"),
        "{message}"
    );
    assert!(!message.contains("readme.txt"), "{message}");

    fs::write(dir.join("binaries/linux64/x.so"), b"").unwrap();
    assert_eq!(
        binary_path(dir, "x").unwrap(),
        dir.join("binaries/linux64/x.so")
    );

    let empty = tempfile::tempdir().unwrap();
    let message = binary_path(empty.path(), "x").unwrap_err().to_string();
    assert!(message.contains("no binaries at all"), "{message}");
}

#[test]
fn removes_abandoned_temporary_directories() {
    let temp = tempfile::tempdir().unwrap();
    let fmu = minimal_fmu(temp.path());
    let cache = temp.path().join("cache");
    let dir = unpack(&fmu, &cache).unwrap();
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    fs::remove_dir_all(&dir).unwrap();
    // As a crashed unpacking leaves them: one old, one recent (maybe still running).
    let stale = cache.join(format!(".{name}.partial-1-0"));
    let recent = cache.join(format!(".{name}.partial-1-1"));
    fs::create_dir_all(stale.join("binaries")).unwrap();
    fs::create_dir_all(&recent).unwrap();
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(2 * 3600);
    fs::File::open(&stale).unwrap().set_modified(old).unwrap();
    assert_eq!(unpack(&fmu, &cache).unwrap(), dir);
    assert!(!stale.exists());
    assert!(recent.exists());
}
