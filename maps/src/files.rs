//! What goes wrong reading or writing map files, and writing them atomically.

use std::io::Write;
use std::path::{Path, PathBuf};

/// A map file that could not be read or written, naming the file and where in it.
#[derive(Debug, thiserror::Error)]
pub enum MapFileError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A course `.map` file: 1-based line and byte offset.
    #[error("{}:{line}: byte {offset}: {message}", path.display())]
    CourseMap {
        path: PathBuf,
        line: usize,
        offset: usize,
        message: String,
    },
    /// A map_server YAML file: 1-based line (if one is to blame) and key.
    #[error("{}{}: {message}", path.display(), yaml_place(*line, key.as_deref()))]
    Yaml {
        path: PathBuf,
        line: Option<usize>,
        key: Option<String>,
        message: String,
    },
    /// A PGM image: byte offset.
    #[error("{}: byte {offset}: {message}", path.display())]
    Pgm {
        path: PathBuf,
        offset: usize,
        message: String,
    },
}

fn yaml_place(line: Option<usize>, key: Option<&str>) -> String {
    let mut s = String::new();
    if let Some(line) = line {
        s.push_str(&format!(":{line}"));
    }
    if let Some(key) = key {
        s.push_str(&format!(": key '{key}'"));
    }
    s
}

pub(crate) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> MapFileError + '_ {
    move |source| MapFileError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// How much of a PGM file is read to find its header: comments and all, a header is far
/// shorter.
const PGM_HEADER_READ_BYTES: u64 = 64 * 1024;

/// A PGM file's bytes, its header checked before the rest is read: an image too large,
/// or a file larger than its header allows, is refused without reading it.
pub(crate) fn read_pgm(path: &Path) -> Result<Vec<u8>, MapFileError> {
    use std::io::Read;
    let pgm_error = |e: crate::pgm::PgmError| MapFileError::Pgm {
        path: path.to_path_buf(),
        offset: e.offset,
        message: e.message,
    };
    let file = std::fs::File::open(path).map_err(io_error(path))?;
    let len = file.metadata().map_err(io_error(path))?.len();
    let mut head = Vec::new();
    (&file)
        .take(PGM_HEADER_READ_BYTES)
        .read_to_end(&mut head)
        .map_err(io_error(path))?;
    let header = crate::pgm::parse_header(&head).map_err(pgm_error)?;
    let most = header.max_file_bytes() as u64;
    if len > most {
        return Err(pgm_error(crate::pgm::PgmError {
            offset: most as usize,
            message: format!(
                "the file is {len} bytes, but a {} x {} image ends by byte {most}",
                header.width, header.height
            ),
        }));
    }
    let mut bytes = head;
    (&file).read_to_end(&mut bytes).map_err(io_error(path))?;
    Ok(bytes)
}

pub(crate) fn read(path: &Path) -> Result<Vec<u8>, MapFileError> {
    std::fs::read(path).map_err(io_error(path))
}

/// A data path with a leading `$MBOT_DATA/` replaced by that variable (default
/// `../shared/data`): schedules name recorded logs and maps that way.
pub fn resolve_data_path(path: &Path) -> std::path::PathBuf {
    match path.strip_prefix("$MBOT_DATA") {
        Ok(rest) => {
            let data = std::env::var_os("MBOT_DATA").unwrap_or_else(|| "../shared/data".into());
            std::path::PathBuf::from(data).join(rest)
        }
        Err(_) => path.to_path_buf(),
    }
}

/// Writes `bytes` to a temporary file beside `path`, flushes it to disk and renames it over
/// `path`: readers see the old file or the whole new one, never a part. On failure the
/// temporary file is removed and `path` is untouched.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), MapFileError> {
    let name = path.file_name().ok_or_else(|| MapFileError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"),
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        MapFileError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_nothing_behind() {
        let dir = std::env::temp_dir().join(format!("mbot-mapfiles-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.map");
        write_atomically(&path, b"one").unwrap();
        write_atomically(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        // Renaming over a directory fails: the directory stays, and no temporary is left.
        let blocked = dir.join("blocked");
        std::fs::create_dir_all(blocked.join("inner")).unwrap();
        let e = write_atomically(&blocked, b"x").unwrap_err();
        assert!(e.to_string().contains("blocked"), "{e}");
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        assert_eq!(names, ["blocked", "m.map"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
