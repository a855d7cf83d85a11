//! `file:` URIs for `fmi2Instantiate`'s `fmuResourceLocation`.

use std::fmt::Write;
use std::path::Path;

/// The `file:///...` URI of directory `dir`, made absolute, with every byte
/// outside the RFC 3986 unreserved set (`A-Z a-z 0-9 - . _ ~`) and the path
/// separator percent-encoded (non-ASCII as its UTF-8 bytes), ending in `/` so
/// that an FMU appending a file name gets a valid path either way.
pub fn directory_uri(dir: &Path) -> std::io::Result<String> {
    let absolute = std::path::absolute(dir)?;
    Ok(encode_absolute(&absolute))
}

#[cfg(unix)]
fn encode_absolute(path: &Path) -> String {
    use std::os::unix::ffi::OsStrExt;
    encode_path_bytes(path.as_os_str().as_bytes(), false)
}

#[cfg(not(unix))]
fn encode_absolute(path: &Path) -> String {
    let text = path.to_string_lossy();
    let text = text
        .strip_prefix(r"\\?\")
        .unwrap_or(&text)
        .replace('\\', "/");
    encode_path_bytes(text.as_bytes(), true)
}

/// Encodes an absolute path given as bytes with `/` separators. With
/// `drive_letter`, a leading `C:` is kept as is (`file:///C:/...`).
fn encode_path_bytes(path: &[u8], drive_letter: bool) -> String {
    let mut uri = String::with_capacity(path.len() + 16);
    uri.push_str("file://");
    let keep_colon_at = match path {
        [letter, b':', ..] if drive_letter && letter.is_ascii_alphabetic() => Some(1),
        _ => None,
    };
    if !path.starts_with(b"/") {
        uri.push('/');
    }
    for (index, &byte) in path.iter().enumerate() {
        let keep = byte.is_ascii_alphanumeric()
            || matches!(byte, b'-' | b'.' | b'_' | b'~' | b'/')
            || keep_colon_at == Some(index);
        if keep {
            uri.push(char::from(byte));
        } else {
            // Writing to a String cannot fail.
            let _ = write!(uri, "%{byte:02X}");
        }
    }
    if !uri.ends_with('/') {
        uri.push('/');
    }
    uri
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_path() {
        assert_eq!(
            encode_path_bytes(b"/tmp/fmu/resources", false),
            "file:///tmp/fmu/resources/"
        );
        assert_eq!(
            encode_path_bytes(b"/tmp/fmu/resources/", false),
            "file:///tmp/fmu/resources/"
        );
    }

    #[test]
    fn unreserved_characters_are_kept() {
        assert_eq!(
            encode_path_bytes(b"/a-b.c_d~e/Z9", false),
            "file:///a-b.c_d~e/Z9/"
        );
    }

    #[test]
    fn spaces_percent_and_reserved_are_encoded() {
        assert_eq!(
            encode_path_bytes(b"/my models/100%/a#b?c:d", false),
            "file:///my%20models/100%25/a%23b%3Fc%3Ad/"
        );
    }

    #[test]
    fn non_ascii_is_encoded_as_utf8() {
        assert_eq!(
            encode_path_bytes("/tmp/Müller/模型".as_bytes(), false),
            "file:///tmp/M%C3%BCller/%E6%A8%A1%E5%9E%8B/"
        );
    }

    #[test]
    fn windows_drive_letter() {
        assert_eq!(
            encode_path_bytes(b"C:/FMUs/a b", true),
            "file:///C:/FMUs/a%20b/"
        );
        // Only the drive colon is kept.
        assert_eq!(encode_path_bytes(b"C:/x:y", true), "file:///C:/x%3Ay/");
    }

    #[cfg(unix)]
    #[test]
    fn relative_directory_is_made_absolute() {
        let uri = directory_uri(Path::new("some dir")).unwrap();
        assert!(uri.starts_with("file:///"), "{uri}");
        assert!(uri.ends_with("/some%20dir/"), "{uri}");
    }
}
