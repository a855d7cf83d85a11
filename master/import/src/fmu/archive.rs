//! FMU archives: unpacking a `.fmu` (a zip file) safely into a cache directory,
//! finding its binary, and loading it with its model description.
//!
//! Unpacking refuses archives that could write outside their directory (absolute
//! paths, `..`, backslashes, symbolic links) and zip bombs (a total size limit and
//! a per-entry compression ratio limit, checked against the declared sizes and
//! again while the bytes are written, as declared sizes can lie). An archive is
//! unpacked into a temporary directory that is renamed into place once complete,
//! with a marker file written last, so a crash never leaves a half-unpacked cache
//! entry that looks complete.

use std::fs::{self, File};
use std::io::{self, Read, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::UNIX_EPOCH;

use zip::ZipArchive;
use zip::result::ZipError;

use super::binary::Fmi2Binary;
use super::error::LoadError;
use crate::description::{self, ModelDescription, ParseError, Problem};

/// The file written last into a complete cache entry.
const MARKER: &str = ".cosim-unpacked";

/// The FMI 2.0 platform folder and shared-library extension of this platform.
#[cfg(target_os = "macos")]
const PLATFORM: (&str, &str) = ("darwin64", "dylib");
#[cfg(target_os = "windows")]
const PLATFORM: (&str, &str) = ("win64", "dll");
#[cfg(not(any(target_os = "macos", target_os = "windows")))]
const PLATFORM: (&str, &str) = ("linux64", "so");

/// This platform's folder under `binaries/` (`linux64` on Linux).
pub fn platform_folder() -> &'static str {
    PLATFORM.0
}

/// Limits against zip bombs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// The largest total uncompressed size of all entries, in bytes.
    pub max_total: u64,
    /// The largest uncompressed/compressed size ratio of one entry...
    pub max_ratio: u64,
    /// ...for entries larger than this many bytes (small files compress well legitimately).
    pub ratio_min_size: u64,
    /// The largest total uncompressed size over the archive file's size (a bomb
    /// of many entries each under `max_ratio`)...
    pub max_archive_ratio: u64,
    /// ...for totals larger than this many bytes.
    pub archive_ratio_min_size: u64,
}

impl Default for Limits {
    /// 4 GiB in total; a ratio of at most 1000 for entries above 1 MiB; at most
    /// 100 times the archive's size in all, above 256 MiB (a 2 MB archive may
    /// unpack to 256 MiB, not to 1.8 GB).
    fn default() -> Self {
        Limits {
            max_total: 4 << 30,
            max_ratio: 1000,
            ratio_min_size: 1 << 20,
            max_archive_ratio: 100,
            archive_ratio_min_size: 256 << 20,
        }
    }
}

/// Unpacking or loading an FMU failed.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    /// The FMU path does not exist.
    #[error("FMU {} does not exist; check the path", path.display())]
    NotFound {
        /// The path given.
        path: PathBuf,
    },
    /// A file system operation failed.
    #[error("{action} {}: {source}", path.display())]
    Io {
        /// What was being done, e.g. "cannot create the cache directory".
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// What the operating system said.
        source: io::Error,
    },
    /// The file is not a zip archive, or its directory is corrupt.
    #[error(
        "FMU {} is not a valid zip archive: {source}; an FMU must be a zip file (re-export or \
         re-download it), or pass the directory of an unpacked FMU",
        path.display()
    )]
    NotZip {
        /// The FMU.
        path: PathBuf,
        /// The zip reader's error.
        source: ZipError,
    },
    /// An entry could not be read (corrupt data, CRC mismatch, encryption, unsupported compression).
    #[error(
        "FMU {}: entry \"{entry}\" cannot be extracted: {source}; the archive is corrupt or uses \
         an unsupported feature (only stored and deflated, unencrypted entries are supported): \
         re-export the FMU",
        path.display()
    )]
    CorruptEntry {
        /// The FMU.
        path: PathBuf,
        /// The entry's name.
        entry: String,
        /// The zip reader's error.
        source: ZipError,
    },
    /// An entry's name would place it outside the unpack directory (zip slip).
    #[error(
        "FMU {}: entry \"{entry}\" is refused: {reason}; an FMU's entries must be relative \
         paths with '/' separators inside the archive; re-create the archive from the FMU's \
         directory",
        path.display()
    )]
    UnsafePath {
        /// The FMU.
        path: PathBuf,
        /// The entry's name.
        entry: String,
        /// Why it is unsafe.
        reason: &'static str,
    },
    /// An entry is a symbolic link.
    #[error(
        "FMU {}: entry \"{entry}\" is a symbolic link, which is refused (it could point outside \
         the unpack directory); re-create the archive with the link replaced by the file it \
         points to",
        path.display()
    )]
    Symlink {
        /// The FMU.
        path: PathBuf,
        /// The entry's name.
        entry: String,
    },
    /// The entries' total uncompressed size exceeds the limit.
    #[error(
        "FMU {}: the archive unpacks to more than {limit} bytes ({what}), which is refused as a \
         possible zip bomb; if the FMU is genuine, unpack it yourself (e.g. `unzip`) and give \
         the folder instead of the .fmu (library users: raise Limits::max_total)",
        path.display()
    )]
    TooLarge {
        /// The FMU.
        path: PathBuf,
        /// The limit.
        limit: u64,
        /// The declared total, or the entry whose extraction passed the limit.
        what: String,
    },
    /// The entries' total over the archive's size exceeds the limit.
    #[error(
        "FMU {}: the archive of {archive} bytes unpacks to {total} bytes or more (more than \
         {limit} times its size), which is refused as a possible zip bomb; if the FMU is \
         genuine, unpack it yourself (e.g. `unzip`) and give the folder instead of the .fmu \
         (library users: raise Limits::max_archive_ratio)",
        path.display()
    )]
    ArchiveRatio {
        /// The FMU.
        path: PathBuf,
        /// The archive file's size.
        archive: u64,
        /// The declared total so far, or the bytes extracted so far.
        total: u64,
        /// The limit.
        limit: u64,
    },
    /// An entry's compression ratio exceeds the limit.
    #[error(
        "FMU {}: entry \"{entry}\" unpacks {size} bytes from {compressed} (ratio above {limit}), \
         which is refused as a possible zip bomb; if the FMU is genuine, unpack it yourself \
         (e.g. `unzip`) and give the folder instead of the .fmu (library users: raise \
         Limits::max_ratio)",
        path.display()
    )]
    CompressionRatio {
        /// The FMU.
        path: PathBuf,
        /// The entry's name.
        entry: String,
        /// The uncompressed size (declared, or as many bytes as were extracted).
        size: u64,
        /// The compressed size.
        compressed: u64,
        /// The limit.
        limit: u64,
    },
    /// An entry holds more data than its header declares.
    #[error(
        "FMU {}: entry \"{entry}\" holds more data than the {declared} bytes its header \
         declares; the archive is corrupt or crafted (a zip bomb): re-export the FMU",
        path.display()
    )]
    SizeMismatch {
        /// The FMU.
        path: PathBuf,
        /// The entry's name.
        entry: String,
        /// The declared uncompressed size.
        declared: u64,
    },
    /// There is no `modelDescription.xml` at the archive's root.
    #[error(
        "FMU {} has no modelDescription.xml at its root{}; every FMU must have one",
        path.display(),
        nested_note(nested)
    )]
    MissingModelDescription {
        /// The FMU.
        path: PathBuf,
        /// A `modelDescription.xml` found deeper, if any.
        nested: Option<String>,
    },
    /// The model description cannot be parsed.
    #[error("{0}")]
    Description(#[from] ParseError),
    /// The model description breaks rules of the standard.
    #[error(
        "the model description {} has {} problem{}:\n{}",
        file.display(),
        problems.len(),
        if problems.len() == 1 { "" } else { "s" },
        problem_lines(problems)
    )]
    InvalidDescription {
        /// The modelDescription.xml.
        file: PathBuf,
        /// Every problem found.
        problems: Vec<Problem>,
    },
    /// The FMU has no binary for this platform.
    #[error(
        "FMU {} has no {platform} binary (binaries/{platform}/{file}), so it cannot run on this \
         platform; {}",
        dir.display(),
        platforms_note(platforms)
    )]
    NoPlatformBinary {
        /// The unpacked FMU.
        dir: PathBuf,
        /// This platform's folder name (`linux64`).
        platform: &'static str,
        /// The expected file name (`<modelIdentifier>.so`).
        file: String,
        /// The platform folders the FMU has.
        platforms: Vec<String>,
    },
    /// The platform folder exists but the binary has another name.
    #[error(
        "FMU {} has no binary {}: {platform} has {}; the binary must be named after the \
         modelIdentifier in modelDescription.xml",
        dir.display(),
        expected.display(),
        found_note(found)
    )]
    BinaryNameMismatch {
        /// The unpacked FMU.
        dir: PathBuf,
        /// The path expected.
        expected: PathBuf,
        /// This platform's folder name.
        platform: &'static str,
        /// The shared libraries found in that folder.
        found: Vec<String>,
    },
    /// The binary could not be loaded.
    #[error("{0}")]
    Binary(#[from] LoadError),
}

fn nested_note(nested: &Option<String>) -> String {
    match nested {
        Some(entry) => format!(
            " (there is one at \"{entry}\": the FMU was probably zipped together with its \
             enclosing folder; zip the folder's contents instead)"
        ),
        None => String::new(),
    }
}

fn problem_lines(problems: &[Problem]) -> String {
    problems
        .iter()
        .map(|problem| format!("  {problem}"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn platforms_note(platforms: &[String]) -> String {
    if platforms.is_empty() {
        "it has no binaries at all (it may be a source-code-only FMU; compile it for this \
         platform)"
            .to_owned()
    } else {
        format!(
            "it has binaries only for {}; export the FMU for this platform",
            platforms.join(", ")
        )
    }
}

fn found_note(found: &[String]) -> String {
    if found.is_empty() {
        "no shared libraries".to_owned()
    } else {
        found.join(", ")
    }
}

/// Unpacks `fmu` into `cache_dir` with the default [`Limits`]; see [`unpack_with_limits`].
pub fn unpack(fmu: &Path, cache_dir: &Path) -> Result<PathBuf, ArchiveError> {
    unpack_with_limits(fmu, cache_dir, Limits::default())
}

/// Unpacks the `.fmu` at `fmu` into `cache_dir/<stem>-<hash>/` and returns that
/// directory; the hash covers the FMU's absolute path, size and modification time,
/// so a complete earlier unpacking of the same file is reused. A directory (an
/// already unpacked FMU) is returned unchanged.
pub fn unpack_with_limits(
    fmu: &Path,
    cache_dir: &Path,
    limits: Limits,
) -> Result<PathBuf, ArchiveError> {
    unpack_package(fmu, cache_dir, limits, "modelDescription.xml")
}

/// [`unpack_with_limits`] for any ZIP package whose root must hold `root_file`
/// (an FMU's `modelDescription.xml`, an SSP's `SystemStructure.ssd`): the same
/// checks (zip slip, links, bombs) and the same cache. A missing `root_file` is
/// [`ArchiveError::MissingModelDescription`], with a `root_file` found deeper as
/// `nested`; callers for other packages say so in their own words.
pub fn unpack_package(
    fmu: &Path,
    cache_dir: &Path,
    limits: Limits,
    root_file: &str,
) -> Result<PathBuf, ArchiveError> {
    let metadata = match fs::metadata(fmu) {
        Ok(metadata) => metadata,
        Err(error) if error.kind() == io::ErrorKind::NotFound => {
            return Err(ArchiveError::NotFound {
                path: fmu.to_owned(),
            });
        }
        Err(source) => return Err(io_error("cannot read", fmu, source)),
    };
    if metadata.is_dir() {
        if !fmu.join(root_file).is_file() {
            return Err(ArchiveError::MissingModelDescription {
                path: fmu.to_owned(),
                nested: None,
            });
        }
        return Ok(fmu.to_owned());
    }

    let absolute = fs::canonicalize(fmu).map_err(|e| io_error("cannot resolve", fmu, e))?;
    let target = cache_dir.join(cache_key(&absolute, &metadata));
    if target.join(MARKER).is_file() {
        return Ok(target);
    }

    let file = File::open(fmu).map_err(|e| io_error("cannot open", fmu, e))?;
    let mut archive =
        ZipArchive::new(io::BufReader::new(file)).map_err(|source| ArchiveError::NotZip {
            path: fmu.to_owned(),
            source,
        })?;
    let entries = check_entries(&mut archive, fmu, metadata.len(), limits, root_file)?;

    fs::create_dir_all(cache_dir)
        .map_err(|e| io_error("cannot create the cache directory", cache_dir, e))?;
    remove_stale_partials(cache_dir, &target);
    let partial = partial_dir(cache_dir, &target);
    let result = extract(
        &mut archive,
        &entries,
        fmu,
        metadata.len(),
        &partial,
        limits,
    )
    .and_then(|()| finish(&partial, &target));
    if result.is_err() {
        let _ = fs::remove_dir_all(&partial);
    }
    result.map(|()| target)
}

/// One entry to extract.
struct Entry {
    index: usize,
    name: String,
    /// The relative path to write to (empty for the root directory itself).
    path: PathBuf,
    is_dir: bool,
    declared: u64,
    compressed: u64,
    mode: Option<u32>,
}

/// Checks every entry's name, type and declared sizes before anything is written.
fn check_entries<R: Read + io::Seek>(
    archive: &mut ZipArchive<R>,
    fmu: &Path,
    archive_size: u64,
    limits: Limits,
    root_file: &str,
) -> Result<Vec<Entry>, ArchiveError> {
    let mut entries = Vec::with_capacity(archive.len());
    let mut total: u64 = 0;
    let mut has_description = false;
    let mut nested = None;
    for index in 0..archive.len() {
        let file = archive
            .by_index_raw(index)
            .map_err(|source| ArchiveError::NotZip {
                path: fmu.to_owned(),
                source,
            })?;
        let name = file.name().to_owned();
        let path = safe_path(&name).map_err(|reason| ArchiveError::UnsafePath {
            path: fmu.to_owned(),
            entry: name.clone(),
            reason,
        })?;
        if path.as_os_str().is_empty() && !file.is_dir() {
            return Err(ArchiveError::UnsafePath {
                path: fmu.to_owned(),
                entry: name,
                reason: "its name is empty",
            });
        }
        let mode = file.unix_mode();
        if mode.is_some_and(|mode| mode & 0o170000 == 0o120000) {
            return Err(ArchiveError::Symlink {
                path: fmu.to_owned(),
                entry: name,
            });
        }
        let is_dir = file.is_dir();
        let (declared, compressed) = (file.size(), file.compressed_size());
        if !is_dir {
            if path == Path::new(root_file) {
                has_description = true;
            } else if path.file_name() == Some(root_file.as_ref()) && nested.is_none() {
                nested = Some(name.clone());
            }
            total = total.saturating_add(declared);
            if total > limits.max_total {
                return Err(ArchiveError::TooLarge {
                    path: fmu.to_owned(),
                    limit: limits.max_total,
                    what: format!("the entries declare at least {total} bytes"),
                });
            }
            check_archive_ratio(fmu, total, archive_size, limits)?;
            if ratio_exceeded(declared, compressed, limits) {
                return Err(ArchiveError::CompressionRatio {
                    path: fmu.to_owned(),
                    entry: name,
                    size: declared,
                    compressed,
                    limit: limits.max_ratio,
                });
            }
        }
        entries.push(Entry {
            index,
            name,
            path,
            is_dir,
            declared,
            compressed,
            mode,
        });
    }
    if !has_description {
        return Err(ArchiveError::MissingModelDescription {
            path: fmu.to_owned(),
            nested,
        });
    }
    Ok(entries)
}

fn ratio_exceeded(size: u64, compressed: u64, limits: Limits) -> bool {
    size > limits.ratio_min_size && size > compressed.saturating_mul(limits.max_ratio)
}

/// The archive-wide limit: `Err` when `total` is too much for an archive of
/// `archive` bytes.
fn check_archive_ratio(
    fmu: &Path,
    total: u64,
    archive: u64,
    limits: Limits,
) -> Result<(), ArchiveError> {
    if total > limits.archive_ratio_min_size
        && total > archive.saturating_mul(limits.max_archive_ratio)
    {
        return Err(ArchiveError::ArchiveRatio {
            path: fmu.to_owned(),
            archive,
            total,
            limit: limits.max_archive_ratio,
        });
    }
    Ok(())
}

/// The entry name as a relative path, or why it is refused.
fn safe_path(name: &str) -> Result<PathBuf, &'static str> {
    if name.contains('\0') {
        return Err("its name contains a NUL byte");
    }
    if name.contains('\\') {
        return Err(
            "its name contains a backslash, which some systems read as a path \
                    separator (possibly hiding '..' or an absolute path)",
        );
    }
    if name.starts_with('/') {
        return Err("it has an absolute path");
    }
    let mut path = PathBuf::new();
    for (i, part) in name.split('/').enumerate() {
        match part {
            "" | "." => {}
            ".." => return Err("its path contains a '..' component (zip slip)"),
            _ if i == 0 && part.len() >= 2 && part.as_bytes()[1] == b':' => {
                return Err("it starts with a drive letter (an absolute Windows path)");
            }
            _ => path.push(part),
        }
    }
    // Belt and braces: only normal components remain.
    if !path.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err("its path is not a plain relative path");
    }
    Ok(path)
}

/// Extracts every entry into `dir`, counting the bytes written.
fn extract<R: Read + io::Seek>(
    archive: &mut ZipArchive<R>,
    entries: &[Entry],
    fmu: &Path,
    archive_size: u64,
    dir: &Path,
    limits: Limits,
) -> Result<(), ArchiveError> {
    fs::create_dir(dir).map_err(|e| io_error("cannot create the unpack directory", dir, e))?;
    let mut total: u64 = 0;
    let mut buffer = vec![0u8; 64 * 1024];
    for entry in entries {
        let destination = dir.join(&entry.path);
        if entry.is_dir {
            fs::create_dir_all(&destination)
                .map_err(|e| io_error("cannot create directory", &destination, e))?;
            continue;
        }
        if let Some(parent) = destination.parent() {
            fs::create_dir_all(parent)
                .map_err(|e| io_error("cannot create directory", parent, e))?;
        }
        let corrupt = |source| ArchiveError::CorruptEntry {
            path: fmu.to_owned(),
            entry: entry.name.clone(),
            source,
        };
        let mut reader = archive.by_index(entry.index).map_err(corrupt)?;
        let mut out =
            File::create(&destination).map_err(|e| io_error("cannot create", &destination, e))?;
        let mut written: u64 = 0;
        loop {
            let n = match reader.read(&mut buffer) {
                Ok(0) => break,
                Ok(n) => n,
                Err(error) if error.kind() == io::ErrorKind::Interrupted => continue,
                Err(error) => return Err(corrupt(ZipError::Io(error))),
            };
            written += n as u64;
            total += n as u64;
            if written > entry.declared {
                return Err(ArchiveError::SizeMismatch {
                    path: fmu.to_owned(),
                    entry: entry.name.clone(),
                    declared: entry.declared,
                });
            }
            if total > limits.max_total {
                return Err(ArchiveError::TooLarge {
                    path: fmu.to_owned(),
                    limit: limits.max_total,
                    what: format!("reached while extracting \"{}\"", entry.name),
                });
            }
            check_archive_ratio(fmu, total, archive_size, limits)?;
            if ratio_exceeded(written, entry.compressed, limits) {
                return Err(ArchiveError::CompressionRatio {
                    path: fmu.to_owned(),
                    entry: entry.name.clone(),
                    size: written,
                    compressed: entry.compressed,
                    limit: limits.max_ratio,
                });
            }
            out.write_all(&buffer[..n])
                .map_err(|e| io_error("cannot write", &destination, e))?;
        }
        drop(reader);
        out.sync_all()
            .map_err(|e| io_error("cannot write", &destination, e))?;
        set_mode(&destination, entry.mode)?;
    }
    Ok(())
}

#[cfg(unix)]
fn set_mode(path: &Path, mode: Option<u32>) -> Result<(), ArchiveError> {
    use std::os::unix::fs::PermissionsExt;
    if let Some(mode) = mode {
        // Keep the permission bits (no setuid/setgid/sticky); always owner-readable.
        let mode = (mode & 0o777) | 0o600;
        fs::set_permissions(path, fs::Permissions::from_mode(mode))
            .map_err(|e| io_error("cannot set the permissions of", path, e))?;
    }
    Ok(())
}

#[cfg(not(unix))]
fn set_mode(_path: &Path, _mode: Option<u32>) -> Result<(), ArchiveError> {
    Ok(())
}

/// Writes the marker into the complete `partial` directory and renames it to `target`.
fn finish(partial: &Path, target: &Path) -> Result<(), ArchiveError> {
    // An empty resources folder where the archive has none: fmi2Instantiate gets its
    // URI either way, and an FMU that looks inside finds a folder.
    let resources = partial.join("resources");
    fs::create_dir_all(&resources).map_err(|e| io_error("cannot create", &resources, e))?;
    let marker = partial.join(MARKER);
    let mut file = File::create(&marker).map_err(|e| io_error("cannot create", &marker, e))?;
    file.write_all(b"complete\n")
        .and_then(|()| file.sync_all())
        .map_err(|e| io_error("cannot write", &marker, e))?;
    drop(file);
    if target.exists() && !target.join(MARKER).is_file() {
        // An incomplete entry left by an older or interrupted version: replace it.
        fs::remove_dir_all(target)
            .map_err(|e| io_error("cannot remove the incomplete cache entry", target, e))?;
    }
    match fs::rename(partial, target) {
        Ok(()) => Ok(()),
        // Another process finished the same entry first: use it.
        Err(_) if target.join(MARKER).is_file() => {
            let _ = fs::remove_dir_all(partial);
            Ok(())
        }
        Err(error) => Err(io_error(
            "cannot move the unpacked FMU into place at",
            target,
            error,
        )),
    }
}

/// Removes temporary directories of `target` left by crashed unpackings (older
/// than an hour, so that a concurrent unpacking of the same FMU is left alone).
fn remove_stale_partials(cache_dir: &Path, target: &Path) {
    let Some(name) = target.file_name() else {
        return;
    };
    let prefix = format!(".{}.partial-", name.to_string_lossy());
    for entry in fs::read_dir(cache_dir).into_iter().flatten().flatten() {
        let stale = entry.file_name().to_string_lossy().starts_with(&prefix)
            && entry
                .metadata()
                .and_then(|metadata| metadata.modified())
                .ok()
                .and_then(|modified| modified.elapsed().ok())
                .is_some_and(|age| age > STALE_AFTER);
        if stale {
            let _ = fs::remove_dir_all(entry.path());
        }
    }
}

/// When a temporary unpack directory counts as abandoned.
const STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(3600);

/// A fresh temporary directory name next to `target`.
fn partial_dir(cache_dir: &Path, target: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = target
        .file_name()
        .map(|name| name.to_string_lossy().into_owned())
        .unwrap_or_default();
    cache_dir.join(format!(
        ".{name}.partial-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ))
}

/// `<stem>-<16 hex digits>` of the FMU's path, size and modification time.
fn cache_key(absolute: &Path, metadata: &fs::Metadata) -> String {
    let mtime = metadata
        .modified()
        .ok()
        .and_then(|time| time.duration_since(UNIX_EPOCH).ok())
        .map(|duration| duration.as_nanos())
        .unwrap_or(0);
    let mut hash = Fnv::new();
    hash.write(absolute.as_os_str().as_encoded_bytes());
    hash.write(&[0]);
    hash.write(&metadata.len().to_le_bytes());
    hash.write(&mtime.to_le_bytes());
    let stem: String = absolute
        .file_stem()
        .map(|stem| stem.to_string_lossy().into_owned())
        .unwrap_or_default()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let stem = if stem.is_empty() || stem.starts_with('.') {
        format!("fmu{stem}")
    } else {
        stem
    };
    format!("{stem}-{:016x}", hash.0)
}

/// 64-bit FNV-1a: stable across Rust versions, unlike `DefaultHasher`.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

fn io_error(action: &'static str, path: &Path, source: io::Error) -> ArchiveError {
    ArchiveError::Io {
        action,
        path: path.to_owned(),
        source,
    }
}

/// The binary of an unpacked FMU for this platform:
/// `binaries/linux64/<model_identifier>.so` on Linux.
pub fn binary_path(unpacked: &Path, model_identifier: &str) -> Result<PathBuf, ArchiveError> {
    let (platform, extension) = PLATFORM;
    let file = format!("{model_identifier}.{extension}");
    let folder = unpacked.join("binaries").join(platform);
    let path = folder.join(&file);
    if path.is_file() {
        return Ok(path);
    }
    if folder.is_dir() {
        let found = sorted_names(&folder, |path| {
            path.is_file()
                && path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case(extension))
        });
        return Err(ArchiveError::BinaryNameMismatch {
            dir: unpacked.to_owned(),
            expected: Path::new("binaries").join(platform).join(&file),
            platform,
            found,
        });
    }
    Err(ArchiveError::NoPlatformBinary {
        dir: unpacked.to_owned(),
        platform,
        file,
        platforms: sorted_names(&unpacked.join("binaries"), Path::is_dir),
    })
}

/// The sorted file names in `dir` whose paths pass `keep` (empty if unreadable).
fn sorted_names(dir: &Path, keep: impl Fn(&Path) -> bool) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|entry| keep(&entry.path()))
        .map(|entry| entry.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// An unpacked FMU with its parsed, valid model description and loaded binary.
#[derive(Debug)]
pub struct LoadedFmu {
    /// The unpacked FMU's root directory.
    pub dir: PathBuf,
    /// Its model description.
    pub description: ModelDescription,
    /// Its binary for this platform.
    pub binary: Arc<Fmi2Binary>,
}

impl LoadedFmu {
    /// The FMU's `resources` directory (where it would be if it has none).
    pub fn resources_dir(&self) -> PathBuf {
        // Also when the FMU has none: FMI 2.0 defines fmuResourceLocation as the URI
        // of the resources directory, and FMUs that take it as a string without a
        // NULL check crash on NULL (fmpy passes it always, too).
        self.dir.join("resources")
    }
}

/// Unpacks `fmu` (see [`unpack`]), parses and validates its model description and
/// loads its binary for this platform.
pub fn load(fmu: &Path, cache_dir: &Path) -> Result<LoadedFmu, ArchiveError> {
    // The platform first: an FMU with binaries for other platforms only cannot run
    // here whatever its description says (a win64-only FMU is told so, not its
    // XML's problems).
    let dir = unpack(fmu, cache_dir)?;
    if let Ok(description) = description::parse_file(&dir.join("modelDescription.xml"))
        && let Some(id) = description.model_identifier()
        && let Err(e @ ArchiveError::NoPlatformBinary { .. }) = binary_path(&dir, id)
        && matches!(&e, ArchiveError::NoPlatformBinary { platforms, .. } if !platforms.is_empty())
    {
        return Err(e);
    }
    let (dir, description) = load_description(fmu, cache_dir)?;
    let model_identifier = description
        .model_identifier()
        .expect("load_description checks <CoSimulation>");
    let binary = Fmi2Binary::load(&binary_path(&dir, model_identifier)?)?;
    Ok(LoadedFmu {
        dir,
        description,
        binary,
    })
}

/// The warnings of a loaded FMU's model description: incompleteness the master
/// does not rely on ([`description::Severity::Warning`]); [`load`] and
/// [`load_description`] refuse only errors.
pub fn description_warnings(description: &ModelDescription) -> Vec<Problem> {
    description::validate(description)
        .into_iter()
        .filter(|p| !p.is_error())
        .collect()
}

/// [`load`] without the binary: unpacks `fmu`, parses and validates its model
/// description (a replayed instance needs its variables, not its code). Returns the
/// unpacked directory and the description.
pub fn load_description(
    fmu: &Path,
    cache_dir: &Path,
) -> Result<(PathBuf, ModelDescription), ArchiveError> {
    let dir = unpack(fmu, cache_dir)?;
    let file = dir.join("modelDescription.xml");
    let description = description::parse_file(&file)?;
    // Warnings do not refuse the FMU: the caller prints them ([`description_warnings`]).
    let problems: Vec<Problem> = description::validate(&description)
        .into_iter()
        .filter(Problem::is_error)
        .collect();
    if !problems.is_empty() {
        return Err(ArchiveError::InvalidDescription { file, problems });
    }
    if description.model_identifier().is_none() {
        // validate() reports a missing <CoSimulation>; this is only a fallback.
        return Err(ArchiveError::InvalidDescription {
            file: file.clone(),
            problems: vec![Problem {
                location: crate::description::Location {
                    file,
                    line: 1,
                    column: 1,
                },
                variable: None,
                message: "there is no <CoSimulation> element".to_owned(),
                severity: description::Severity::Error,
            }],
        });
    }
    Ok((dir, description))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entry_names() {
        assert_eq!(safe_path("a/b.txt").unwrap(), Path::new("a/b.txt"));
        assert_eq!(safe_path("./a//b").unwrap(), Path::new("a/b"));
        for bad in [
            "/etc/passwd",
            "../x",
            "a/../../x",
            "a/..",
            "..\\x",
            "C:/x",
            "c:x",
            "a\0b",
        ] {
            assert!(safe_path(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn fnv_is_stable() {
        let mut hash = Fnv::new();
        hash.write(b"a");
        assert_eq!(hash.0, 0xaf63_dc4c_8601_ec8c);
    }
}
