//! `report.html`: one self-contained page of a run for a report or an e-mail.
//!
//! The page holds the scenario's description, its headline metrics, every figure, the event log,
//! the integrator's statistics, the signals' extremes and the scenario as run. It loads nothing:
//! the figures are the run's own SVGs embedded as `data:` URIs, the style sheet is inline and there
//! is no script, so the page opens the same from a result folder, an e-mail attachment or a
//! machine without network. The run layer decides what goes in ([`Page`]); this module only
//! writes it, escaping every text it is given.

use std::fmt::Write as _;

use base64::Engine as _;

/// One row of a table: its cells, as text.
pub type Row = Vec<String>;

/// A table with a caption and column headings.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub caption: String,
    pub columns: Vec<String>,
    pub rows: Vec<Row>,
}

/// A figure: its caption and its SVG text.
#[derive(Clone, Debug)]
pub struct FigureEntry {
    pub caption: String,
    pub svg: String,
}

/// Everything the page shows, in its order.
#[derive(Clone, Debug, Default)]
pub struct Page {
    /// The scenario's name, the page's title.
    pub title: String,
    pub description: String,
    /// The headline metrics, first: the table `afc run` prints first.
    pub metrics: Table,
    /// Sentences the run warned of.
    pub warnings: Vec<String>,
    pub figures: Vec<FigureEntry>,
    pub events: Table,
    pub integrator: Table,
    pub signals: Table,
    /// The scenario file as run.
    pub scenario: String,
}

/// Escapes `text` for HTML element content and attribute values.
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

const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;max-width:1100px;margin:2em auto;\
padding:0 1em;color:#222;line-height:1.4}h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.25em;\
margin-top:1.8em;border-bottom:1px solid #ccc}table{border-collapse:collapse;margin:.5em 0}\
caption{text-align:left;font-weight:bold;padding:.3em 0}th,td{border:1px solid #ccc;padding:.2em .6em;\
text-align:left;vertical-align:top}td.num{text-align:right;font-variant-numeric:tabular-nums}\
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}\
figcaption{font-size:.9em;color:#555}pre{background:#f6f6f6;padding:.8em;overflow-x:auto;font-size:.85em}\
.warn{color:#8a4b00}p.none{color:#777}";

/// Whether a cell reads as a number (right-aligned): it starts with a digit, a sign or a point.
fn numeric(cell: &str) -> bool {
    cell.trim_start_matches(['-', '+']).starts_with(|c: char| c.is_ascii_digit() || c == '.')
}

fn table(out: &mut String, t: &Table, empty: &str) {
    if t.rows.is_empty() {
        let _ = writeln!(out, "<p class=\"none\">{}</p>", escape(empty));
        return;
    }
    out.push_str("<table>");
    if !t.caption.is_empty() {
        let _ = write!(out, "<caption>{}</caption>", escape(&t.caption));
    }
    out.push_str("<thead><tr>");
    for c in &t.columns {
        let _ = write!(out, "<th>{}</th>", escape(c));
    }
    out.push_str("</tr></thead><tbody>\n");
    for row in &t.rows {
        out.push_str("<tr>");
        for cell in row {
            let class = if numeric(cell) { " class=\"num\"" } else { "" };
            let _ = write!(out, "<td{class}>{}</td>", escape(cell));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table>\n");
}

/// The page as HTML.
pub fn html(page: &Page) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{title}: afc report</title>\n<style>{STYLE}</style>\n</head>\n<body>\n\
         <h1>{title}</h1>\n",
        title = escape(&page.title)
    );
    if !page.description.is_empty() {
        let _ = writeln!(out, "<p>{}</p>", escape(&page.description));
    }
    out.push_str("<h2 id=\"metrics\">Metrics</h2>\n");
    table(&mut out, &page.metrics, "The scenario declares no [[metric]].");
    if !page.warnings.is_empty() {
        out.push_str("<h2 id=\"warnings\">Warnings</h2>\n<ul>\n");
        for w in &page.warnings {
            let _ = writeln!(out, "<li class=\"warn\">{}</li>", escape(w));
        }
        out.push_str("</ul>\n");
    }
    out.push_str("<h2 id=\"figures\">Figures</h2>\n");
    if page.figures.is_empty() {
        out.push_str("<p class=\"none\">The scenario plots nothing.</p>\n");
    }
    for (k, f) in page.figures.iter().enumerate() {
        let data = base64::engine::general_purpose::STANDARD.encode(f.svg.as_bytes());
        let _ = writeln!(
            out,
            "<figure id=\"figure-{n}\"><img alt=\"{caption}\" src=\"data:image/svg+xml;base64,{data}\">\
             <figcaption>Figure {n}: {caption}</figcaption></figure>",
            n = k + 1,
            caption = escape(&f.caption)
        );
    }
    out.push_str("<h2 id=\"events\">Events</h2>\n");
    table(&mut out, &page.events, "No event happened.");
    out.push_str("<h2 id=\"integrator\">Integrator</h2>\n");
    table(&mut out, &page.integrator, "");
    out.push_str("<h2 id=\"signals\">Signals</h2>\n");
    table(&mut out, &page.signals, "No signal was recorded.");
    out.push_str("<h2 id=\"scenario\">Scenario as run</h2>\n");
    let _ = writeln!(out, "<pre>{}</pre>", escape(&page.scenario));
    let _ = writeln!(
        out,
        "<p class=\"none\">Written by afc {}.</p>\n</body>\n</html>",
        escape(env!("CARGO_PKG_VERSION"))
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texts_are_escaped_and_figures_embedded() {
        let page = Page {
            title: "a<b".into(),
            description: "x & y".into(),
            metrics: Table {
                caption: String::new(),
                columns: vec!["metric".into(), "value".into()],
                rows: vec![vec!["P\"mean".into(), "1.698 MW".into()]],
            },
            figures: vec![FigureEntry { caption: "T<sub>".into(), svg: "<svg/>".into() }],
            scenario: "[run]\nt_end = 1 # <end>".into(),
            ..Default::default()
        };
        let h = html(&page);
        assert!(h.contains("<h1>a&lt;b</h1>") && h.contains("<p>x &amp; y</p>"));
        assert!(h.contains("<td>P&quot;mean</td><td class=\"num\">1.698 MW</td>"), "{h}");
        assert!(h.contains("src=\"data:image/svg+xml;base64,PHN2Zy8+\""), "{h}");
        assert!(h.contains("alt=\"T&lt;sub&gt;\""));
        assert!(h.contains("t_end = 1 # &lt;end&gt;"));
        assert!(h.contains("No event happened."));
        assert!(!h.contains("<script") && !h.contains("http://") && !h.contains("https://"));
    }
}
