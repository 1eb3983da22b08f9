//! Text put into the dashboard's HTML: every piece that comes from the database (job
//! descriptions, parameters, SQL, error messages) goes through [`escape`].

use std::fmt::Write as _;

/// `text` with the five characters that HTML gives a meaning replaced by their entities, so
/// that it shows as text in an element or a quoted attribute, never as markup.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// `text` as a URL query value (RFC 3986 unreserved characters kept, every other byte
/// percent-encoded).
pub fn url_value(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for b in text.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.' | b'~') {
            out.push(b as char);
        } else {
            let _ = write!(out, "%{b:02X}");
        }
    }
    out
}

/// A whole page: the shared head and navigation around `body`.
pub fn page(title: &str, body: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>{} · polydem</title><style>{STYLE}</style></head><body>\
         <nav><a href=\"/\">jobs</a> · <a href=\"/catalogue\">catalogue</a></nav>\n{body}\n</body></html>\n",
        escape(title)
    )
}

const STYLE: &str = "body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}\
table{border-collapse:collapse;margin:0.5em 0 1.5em}\
td,th{border-bottom:1px solid #ddd;padding:0.2em 0.6em;text-align:left;font-size:0.9em}\
td.n{text-align:right;font-variant-numeric:tabular-nums}\
pre{background:#f6f6f6;padding:0.6em;overflow:auto}\
textarea{width:100%;font-family:monospace}\
.bar{background:#eee;width:8em;height:0.8em;display:inline-block}\
.bar span{background:#4a7;height:100%;display:block}\
.error{color:#a00}nav{margin-bottom:1em}img{max-width:100%}";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markup_in_database_text_stays_text() {
        assert_eq!(
            escape("<script>alert(\"x\")</script> & 'q'"),
            "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt; &amp; &#39;q&#39;"
        );
        assert_eq!(escape("γ = 0.2"), "γ = 0.2");
        assert_eq!(url_value("a b&c=γ"), "a%20b%26c%3D%CE%B3");
    }
}
