//! The map_server YAML, parsed by hand: the few keys map_server knows, one `key: value`
//! per line, which needs no YAML library, and every error names its line and key.

use super::{MapYaml, Mode, YamlError};

const KEYS: [&str; 7] = [
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
];

fn err(line: Option<usize>, key: &str, message: String) -> YamlError {
    YamlError {
        line,
        key: (!key.is_empty()).then(|| key.to_string()),
        message,
    }
}

fn unquote(s: &str) -> &str {
    let s = s.trim();
    for q in ['"', '\''] {
        if let Some(inner) = s.strip_prefix(q).and_then(|r| r.strip_suffix(q)) {
            return inner;
        }
    }
    s
}

/// The line without its `#` comment (a `#` at the start or after a blank, outside quotes).
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let mut prev_blank = true;
    for (i, ch) in line.char_indices() {
        match quote {
            Some(q) if ch == q => quote = None,
            Some(_) => {}
            None if ch == '"' || ch == '\'' => quote = Some(ch),
            None if ch == '#' && prev_blank => return &line[..i],
            None => {}
        }
        prev_blank = ch.is_whitespace();
    }
    line
}

/// A `key: value` line: key, value, line number, and the `- item` lines of a block list.
type Entry<'a> = (&'a str, &'a str, usize, Vec<(&'a str, usize)>);

/// Parses a map_server YAML file's text.
pub fn parse_yaml(text: &str) -> Result<MapYaml, YamlError> {
    let mut entries: Vec<Entry> = Vec::new();
    for (raw, line_no) in text.lines().zip(1..) {
        let body = strip_comment(raw).trim();
        if body.is_empty() || body == "---" {
            continue;
        }
        if let Some(item) = body.strip_prefix('-') {
            match entries.last_mut() {
                Some((_, "", _, items)) => items.push((item.trim(), line_no)),
                _ => {
                    return Err(err(
                        Some(line_no),
                        "",
                        "a list item must follow a key with no value".into(),
                    ))
                }
            }
            continue;
        }
        let Some((key, value)) = body.split_once(':') else {
            return Err(err(
                Some(line_no),
                "",
                format!("expected 'key: value', found '{body}'"),
            ));
        };
        let key = unquote(key);
        if !KEYS.contains(&key) {
            return Err(err(
                Some(line_no),
                key,
                format!("unknown key (known: {})", KEYS.join(", ")),
            ));
        }
        if entries.iter().any(|(k, ..)| *k == key) {
            return Err(err(Some(line_no), key, "set twice".into()));
        }
        entries.push((key, value.trim(), line_no, Vec::new()));
    }
    let find = |key: &str| entries.iter().find(|(k, ..)| *k == key);
    let required =
        |key: &str| find(key).ok_or_else(|| err(None, key, "missing (map_server needs it)".into()));
    let number = |key: &str, s: &str, line: usize| {
        unquote(s)
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| err(Some(line), key, format!("expected a number, found '{s}'")))
    };

    let (_, image, line, _) = required("image")?;
    let image = unquote(image).to_string();
    if image.is_empty() {
        return Err(err(Some(*line), "image", "must name an image file".into()));
    }
    let (_, v, line, _) = required("resolution")?;
    let resolution_m = number("resolution", v, *line)?;
    if let Some(message) = crate::grid::resolution_refusal(resolution_m) {
        return Err(err(Some(*line), "resolution", message));
    }
    let (_, v, line, items) = required("origin")?;
    let values: Vec<(&str, usize)> = if v.is_empty() {
        items.clone()
    } else {
        let inner = v
            .strip_prefix('[')
            .and_then(|s| s.strip_suffix(']'))
            .ok_or_else(|| {
                err(
                    Some(*line),
                    "origin",
                    format!("expected a list [x, y, yaw], found '{v}'"),
                )
            })?;
        inner
            .split(',')
            .map(|s| (s.trim(), *line))
            .filter(|(s, _)| !s.is_empty())
            .collect()
    };
    if values.len() != 3 {
        let found = values.len();
        return Err(err(
            Some(*line),
            "origin",
            format!("expected 3 values [x, y, yaw], found {found}"),
        ));
    }
    let mut origin = [0.0; 3];
    for (o, (s, l)) in origin.iter_mut().zip(&values) {
        *o = number("origin", s, *l)?;
    }
    if origin[2] != 0.0 {
        return Err(err(
            Some(*line),
            "origin",
            format!("a rotated map (yaw {}) is not supported", origin[2]),
        ));
    }
    let negate = match find("negate") {
        None => false,
        Some((_, v, line, _)) => match unquote(v) {
            "0" | "false" | "False" => false,
            "1" | "true" | "True" => true,
            other => {
                return Err(err(
                    Some(*line),
                    "negate",
                    format!("expected 0 or 1, found '{other}'"),
                ))
            }
        },
    };
    let thresh = |key: &str, default: f64| match find(key) {
        None => Ok((default, None)),
        Some((_, v, line, _)) => {
            let t = number(key, v, *line)?;
            if (0.0..=1.0).contains(&t) {
                Ok((t, Some(*line)))
            } else {
                Err(err(Some(*line), key, format!("must be in [0, 1], got {t}")))
            }
        }
    };
    let (occupied_thresh, _) = thresh("occupied_thresh", 0.65)?;
    let (free_thresh, free_line) = thresh("free_thresh", 0.196)?;
    if free_thresh > occupied_thresh {
        let message = format!("{free_thresh} is above occupied_thresh {occupied_thresh}");
        return Err(err(free_line, "free_thresh", message));
    }
    let mode = match find("mode") {
        None => Mode::Trinary,
        Some((_, v, line, _)) => match unquote(v) {
            "trinary" => Mode::Trinary,
            "scale" => Mode::Scale,
            "raw" => Mode::Raw,
            other => {
                let message = format!("expected trinary, scale or raw, found '{other}'");
                return Err(err(Some(*line), "mode", message));
            }
        },
    };
    Ok(MapYaml {
        image,
        resolution_m,
        origin,
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}
