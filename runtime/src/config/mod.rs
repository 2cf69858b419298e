//! Loading TOML files (schedules, robot configs) with errors that say where.
//!
//! Unknown keys are rejected everywhere; an error names the file, the line, the column and the
//! key, so a typo stops the daemon before anything starts.

pub mod check;
mod robot;
mod section;

pub use check::{Invalid, Validate};
pub use robot::{ConfigSource, GeometryConfig, MotorCalibration, RobotConfig, WheelCalibration};
pub use section::{parse_toml_at, RobotSection};

use std::path::{Path, PathBuf};

/// A configuration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}:{column}: {}{message}", key.as_deref().map(|k| format!("key '{k}': ")).unwrap_or_default())]
    Parse {
        path: PathBuf,
        line: usize,
        column: usize,
        key: Option<String>,
        message: String,
    },
    #[error("{path}:{line}: key '{key}': {message}")]
    Invalid {
        path: PathBuf,
        line: usize,
        key: String,
        message: String,
    },
}

impl ConfigError {
    /// The key the error is about, if one could be named.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Io { .. } => None,
            ConfigError::Parse { key, .. } => key.as_deref(),
            ConfigError::Invalid { key, .. } => Some(key),
        }
    }

    /// A refusal found after parsing, at the line of its key in `[table]` of `text` (the
    /// top level when `table` is empty).
    pub fn invalid_at(path: &Path, text: &str, table: &str, e: Invalid) -> Self {
        let key = if table.is_empty() {
            e.key
        } else {
            format!("{table}.{}", e.key)
        };
        ConfigError::Invalid {
            path: path.to_path_buf(),
            line: locate_key(text, "", &key).unwrap_or(1),
            key,
            message: e.message,
        }
    }

    /// The 1-based line the error is on, if any.
    pub fn line(&self) -> Option<usize> {
        match self {
            ConfigError::Io { .. } => None,
            ConfigError::Parse { line, .. } | ConfigError::Invalid { line, .. } => Some(*line),
        }
    }
}

/// Reads and deserializes a TOML file.
pub fn load_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<(T, String), ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let value = parse_toml(path, &text)?;
    Ok((value, text))
}

/// Deserializes TOML text that came from `path`.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| parse_error(path, text, &e))
}

/// A TOML error as a [`ConfigError`] naming the file, line, column and key.
pub(crate) fn parse_error(path: &Path, text: &str, e: &toml::de::Error) -> ConfigError {
    let offset = e.span().map_or(0, |s| s.start);
    let (line, column) = line_column(text, offset);
    let message = e.message().to_string();
    let key = unknown_field(&message).or_else(|| key_on_line(text, line));
    ConfigError::Parse {
        path: path.to_path_buf(),
        line,
        column,
        key,
        message,
    }
}

/// 1-based line and column of a byte offset.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The key a serde "unknown field" message names.
pub fn unknown_field(message: &str) -> Option<String> {
    let rest = message.strip_prefix("unknown field `")?;
    Some(rest[..rest.find('`')?].to_string())
}

fn key_on_line(text: &str, line: usize) -> Option<String> {
    let l = text.lines().nth(line.checked_sub(1)?)?;
    let (key, _) = l.split_once('=')?;
    let key = key.trim();
    (!key.is_empty() && !key.starts_with('#')).then(|| key.to_string())
}

/// The line where `key` (dotted within `[table]`: `filter.particles`) is set, or where the
/// table starts; `None` when the text has no such table (a value set in code).
pub fn locate_key(text: &str, table: &str, key: &str) -> Option<usize> {
    let (table, key) = match key.rsplit_once('.') {
        Some((inner, leaf)) if table.is_empty() => (inner.to_string(), leaf),
        Some((inner, leaf)) => (format!("{table}.{inner}"), leaf),
        None => (table.to_string(), key),
    };
    if table.is_empty() {
        return Some(find_key_line(text, "", key));
    }
    let header = format!("[{table}]");
    text.lines()
        .any(|l| l.trim() == header)
        .then(|| find_key_line(text, &table, key))
}

/// The 1-based line where `key` is set inside table `[table]` (or at top level when `table` is
/// empty), for errors found after parsing. Falls back to the table header, then to line 1.
pub fn find_key_line(text: &str, table: &str, key: &str) -> usize {
    let mut in_table = table.is_empty();
    let mut header_line = None;
    for (i, raw) in text.lines().enumerate() {
        let l = raw.trim();
        if l.starts_with('[') {
            let name = l.trim_matches(|c| c == '[' || c == ']').trim();
            in_table = name == table;
            if in_table && header_line.is_none() {
                header_line = Some(i + 1);
            }
            continue;
        }
        if in_table {
            if let Some((k, _)) = l.split_once('=') {
                if k.trim() == key {
                    return i + 1;
                }
            }
        }
    }
    header_line.unwrap_or(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Sample {
        name: String,
        rate_hz: f64,
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let text = "name = \"a\"\nrate_hz = 50.0\nrat_hz = 3\n";
        let err = parse_toml::<Sample>(Path::new("x.toml"), text).unwrap_err();
        assert_eq!(err.key(), Some("rat_hz"));
        assert_eq!(err.line(), Some(3));
        let shown = err.to_string();
        assert!(shown.starts_with("x.toml:3:"), "{shown}");
    }

    #[test]
    fn wrong_type_names_the_key_on_that_line() {
        let text = "name = \"a\"\nrate_hz = \"fast\"\n";
        let err = parse_toml::<Sample>(Path::new("x.toml"), text).unwrap_err();
        assert_eq!(err.key(), Some("rate_hz"));
        assert_eq!(err.line(), Some(2));
    }

    #[test]
    fn syntax_error_gives_line_and_column() {
        let err =
            parse_toml::<Sample>(Path::new("x.toml"), "name = \"a\"\nrate_hz = = 2\n").unwrap_err();
        assert_eq!(err.line(), Some(2));
    }

    #[test]
    fn key_lines_are_found_inside_their_table() {
        let text = "a = 1\n[t]\nb = 2\n[u]\nb = 3\n";
        assert_eq!(find_key_line(text, "u", "b"), 5);
        assert_eq!(find_key_line(text, "t", "b"), 3);
        assert_eq!(find_key_line(text, "", "a"), 1);
        assert_eq!(find_key_line(text, "t", "missing"), 2);
    }

    #[test]
    fn dotted_keys_are_located_in_their_own_table() {
        let text = "a = 1\n[params.x]\nb = 2\n[params.x.inner]\nc = 3\n";
        assert_eq!(locate_key(text, "params.x", "inner.c"), Some(5));
        assert_eq!(locate_key(text, "params.x", "b"), Some(3));
        assert_eq!(locate_key(text, "params.y", "b"), None);
        assert_eq!(locate_key("[t]\nk = 1\n", "", "t.k"), Some(2));
        assert_eq!(locate_key(text, "", "a"), Some(1));
    }
}
