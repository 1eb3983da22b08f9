//! Where a key stands in the job file, for error messages.

use toml_edit::{ImDocument, Item};

/// 1-based line of byte offset `at`.
pub fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// Line of the dotted key `path` (e.g. `material.kn`), or 0 when it is not written in the file.
pub fn key_line(text: &str, path: &str) -> usize {
    let Ok(doc) = ImDocument::parse(text) else {
        return 0;
    };
    let mut item: &Item = doc.as_item();
    let mut span = None;
    for part in path.split('.') {
        let Some(t) = item.as_table_like() else {
            return span.map_or(0, |s: std::ops::Range<usize>| line_of(text, s.start));
        };
        let Some((k, v)) = t.get_key_value(part) else {
            return span.map_or(0, |s| line_of(text, s.start));
        };
        span = k.span().or_else(|| v.span()).or(span);
        item = v;
    }
    span.map_or(0, |s| line_of(text, s.start))
}

/// Line of a swept path: under `[sweep]` or in one of the `[[sweep.zip]]` tables.
pub fn sweep_line(text: &str, path: &str) -> usize {
    let direct = key_line(text, &format!("sweep.{path}"));
    if direct != 0 && direct != key_line(text, "sweep") {
        return direct;
    }
    let Ok(doc) = ImDocument::parse(text) else {
        return direct;
    };
    let zips = doc
        .get("sweep")
        .and_then(|s| s.get("zip"))
        .and_then(|z| z.as_array_of_tables());
    for t in zips.into_iter().flat_map(|a| a.iter()) {
        let mut item = t.get(path.split('.').next().unwrap_or(path));
        for part in path.split('.').skip(1) {
            item = item.and_then(|i| i.get(part));
        }
        if let Some(s) = item.and_then(|i| i.span()) {
            return line_of(text, s.start);
        }
    }
    direct
}

/// Dotted path of the key written on 1-based `line` (`[section]` header above it + the key before
/// `=`), for messages of parse errors that carry only a place.
pub fn key_at(text: &str, line: usize) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    let here = lines.get(line.checked_sub(1)?)?;
    let key = here.split_once('=')?.0.trim().trim_matches('"');
    if key.is_empty() || key.starts_with('[') {
        return None;
    }
    let section = lines[..line - 1]
        .iter()
        .rev()
        .map(|l| l.trim())
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match section {
        Some(s) if !s.is_empty() => format!("{s}.{key}"),
        _ => key.to_string(),
    })
}

/// The value a serde message quotes: the first `` `…` `` or `"…"` in it (`invalid type:
/// floating point `16.5`, expected usize`, `unknown variant `X`, expected …`, `invalid value:
/// integer `-1`, expected u64`, `invalid type: string "sixteen", …`).
fn quoted_value(message: &str) -> Option<String> {
    let cut = |open: char, close: char| {
        let start = message.find(open)? + open.len_utf8();
        let len = message[start..].find(close)?;
        Some(message[start..start + len].to_string())
    };
    match (message.find('`'), message.find('"')) {
        (Some(b), Some(q)) if q < b => cut('"', '"'),
        (Some(_), _) => cut('`', '`'),
        (None, Some(_)) => cut('"', '"'),
        (None, None) => None,
    }
}

/// Sharpen a parse error that points at a whole `[section]` (as errors inside the `kind`-tagged
/// scene table do): find the key whose written value the message quotes, and name the key or the
/// section. Returns the line and the message to report.
pub fn refine(text: &str, line: usize, message: &str) -> (usize, String) {
    if let Some(key) = key_at(text, line) {
        if message.contains("unknown field") {
            return (line, message.to_string());
        }
        return (line, format!("{key}: {message}"));
    }
    let lines: Vec<&str> = text.lines().collect();
    let Some(header) = line
        .checked_sub(1)
        .and_then(|k| lines.get(k))
        .map(|l| l.trim())
    else {
        return (line, message.to_string());
    };
    if !header.starts_with('[') {
        return (line, message.to_string());
    }
    let section = header.trim_matches(|c| c == '[' || c == ']').trim();
    if let Some(value) = quoted_value(message) {
        for (k, l) in lines.iter().enumerate().skip(line) {
            if l.trim_start().starts_with('[') {
                break;
            }
            let written = l.split_once('=').map(|(_, v)| {
                let v = v.split_once(" #").map_or(v, |(v, _)| v).trim();
                v.trim_matches('"').to_string()
            });
            if written.as_deref() == Some(value.as_str()) {
                let key = key_at(text, k + 1).unwrap_or_else(|| section.to_string());
                return (k + 1, format!("{key}: {message}"));
            }
        }
    }
    (line, format!("[{section}]: {message}"))
}
