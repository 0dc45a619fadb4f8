//! The page around the sections: one HTML file, its style inline, no scripts, nothing fetched.

use std::fmt::Write as _;

/// Escapes text for HTML element content and attribute values.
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

const STYLE: &str = "\
body{font:14px/1.4 system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1200px;padding:8px 16px;color:#222}\
h1{font-size:22px;margin:10px 0 4px}h2{font-size:18px;margin:26px 0 8px;border-bottom:1px solid #ddd;padding-bottom:4px}\
h3{font-size:15px;margin:16px 0 6px}nav a{margin-right:12px}\
figure.plot{margin:6px 0 14px}figure.plot svg{width:100%;height:auto;display:block}\
figcaption{font-size:13px;margin-bottom:2px}\
.key{margin-left:14px;white-space:nowrap}.key::before{content:'';display:inline-block;width:14px;height:10px;margin-right:5px;background:var(--c);vertical-align:baseline}\
p.note{font-size:12px;color:#555;margin:2px 0 0}\
table{border-collapse:collapse;font-size:13px;margin:6px 0 12px}th,td{border:1px solid #ddd;padding:3px 8px;text-align:right}\
th:first-child,td:first-child{text-align:left}thead th{background:#f4f4f4}td.better{color:#1a7f37}td.worse{color:#b3261e}\
code{font-size:12px}";

/// One section of the page.
pub struct PageSection {
    pub id: String,
    pub title: String,
    pub body: String,
}

/// The whole document.
pub fn page(title: &str, subtitle: &str, sections: &[PageSection]) -> String {
    let mut out = String::with_capacity(sections.iter().map(|s| s.body.len()).sum::<usize>() + 4096);
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">\
         <title>{}</title><style>{STYLE}</style></head>\n<body>\n<h1>{}</h1><p>{}</p>\n<nav>",
        escape(title),
        escape(title),
        escape(subtitle)
    );
    for s in sections {
        let _ = write!(out, "<a href=\"#{}\">{}</a>", escape(&s.id), escape(&s.title));
    }
    out.push_str("</nav>\n");
    for s in sections {
        let _ = write!(out, "<section id=\"{}\"><h2>{}</h2>\n{}</section>\n", escape(&s.id), escape(&s.title), s.body);
    }
    out.push_str("</body></html>\n");
    out
}

/// A table: header cells, then rows of (cell, css class) pairs; all text escaped.
pub fn table(header: &[String], rows: &[Vec<(String, &'static str)>]) -> String {
    let mut out = String::from("<table><thead><tr>");
    for h in header {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr></thead><tbody>\n");
    for row in rows {
        out.push_str("<tr>");
        for (cell, class) in row {
            if class.is_empty() {
                let _ = write!(out, "<td>{}</td>", escape(cell));
            } else {
                let _ = write!(out, "<td class=\"{class}\">{}</td>", escape(cell));
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table>\n");
    out
}
