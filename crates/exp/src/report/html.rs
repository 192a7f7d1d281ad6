//! `index.html`: the Markdown's text as HTML with the figures inlined.

use super::*;

/// The Markdown's text as HTML, and the figures inlined in a grid with their captions.
pub(super) fn html(s: &ReportSummary, opts: &ReportOptions, out: &Path) -> String {
    let md = markdown(s, opts);
    let mut body = String::new();
    let mut in_table = false;
    for line in md.lines() {
        if line.starts_with("|---") {
            continue;
        }
        if let Some(row) = line.strip_prefix('|') {
            if !in_table {
                body.push_str("<table>\n");
                in_table = true;
            }
            let cells: Vec<&str> = row
                .trim_end_matches('|')
                .split('|')
                .map(str::trim)
                .collect();
            let _ = writeln!(
                body,
                "<tr>{}</tr>",
                cells
                    .iter()
                    .map(|c| format!("<td>{}</td>", inline(c)))
                    .collect::<String>()
            );
            continue;
        }
        if in_table {
            body.push_str("</table>\n");
            in_table = false;
        }
        if line == "## Figures" {
            break;
        }
        if let Some(h) = line.strip_prefix("## ") {
            let _ = writeln!(body, "<h2>{}</h2>", inline(h));
        } else if let Some(h) = line.strip_prefix("# ") {
            let _ = writeln!(body, "<h1>{}</h1>", inline(h));
        } else if let Some(item) = line.strip_prefix("- ") {
            let _ = writeln!(body, "<p>• {}</p>", inline(item));
        } else if !line.is_empty() {
            let _ = writeln!(body, "<p>{}</p>", inline(line));
        }
    }
    if in_table {
        body.push_str("</table>\n");
    }
    body.push_str("<h2>Figures</h2>\n<p>Each figure is also in the report folder as PNG (2×) and PDF; <code>runs.csv</code> holds every evaluation point.</p>\n<div class=\"grid\">\n");
    for (i, (file, caption)) in figures(s).iter().enumerate() {
        let svg = std::fs::read_to_string(out.join(file))
            .unwrap_or_else(|e| format!("<p>missing {file}: {}</p>", escape(&e.to_string())));
        let stem = file.trim_end_matches(".svg");
        let _ = writeln!(
            body,
            "<figure>{svg}<figcaption><b>Figure {}.</b> {} <a href=\"{stem}.png\">PNG</a> · <a href=\"{stem}.pdf\">PDF</a></figcaption></figure>",
            i + 1,
            escape(caption)
        );
    }
    body.push_str("</div>\n");
    format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{}</title><style>\
         body{{font-family:DejaVu Sans,sans-serif;max-width:1500px;margin:2em auto;padding:0 1em}}\
         table{{border-collapse:collapse;margin:1em 0}}td{{border:1px solid #bbb;padding:4px 8px}}\
         tr:first-child td{{font-weight:bold;background:#f0f0f0}}\
         .grid{{display:grid;grid-template-columns:repeat(auto-fill,minmax(560px,1fr));gap:1.5em}}\
         figure{{margin:0}}figure svg{{width:100%;height:auto}}\
         figcaption{{font-size:0.9em;color:#333;margin-top:0.3em}}\
         </style></head><body>\n{body}</body></html>\n",
        escape(&opts.title)
    )
}

pub(super) fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `**bold**` to `<b>` after escaping.
pub(super) fn inline(s: &str) -> String {
    let escaped = escape(s);
    let mut out = String::new();
    for (i, part) in escaped.split("**").enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<b>{part}</b>");
        } else {
            out.push_str(part);
        }
    }
    out
}
