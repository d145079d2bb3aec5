//! The score table as the paper prints it (Markdown and LaTeX, best per row in bold), as a
//! long CSV, and the output folder, written atomically.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::table::{Cell, Kind, Row, ScoreTable};
use crate::io::{IoError, with_staging_lock, write_atomic_held};

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(
        || "-".to_owned(),
        |x| {
            let s = format!("{x:.digits$}");
            // No "-0.00": a value that rounds to zero prints unsigned.
            if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
                s[1..].to_owned()
            } else {
                s
            }
        },
    )
}

/// Index of the best model per row: lowest RMSE, highest r (only with two or more models).
fn best(cells: &[Cell]) -> (Option<usize>, Option<usize>) {
    if cells.len() < 2 {
        return (None, None);
    }
    let pick = |key: &dyn Fn(&Cell) -> Option<f64>, lower: bool| {
        cells
            .iter()
            .enumerate()
            .filter_map(|(i, c)| key(c).map(|v| (i, v)))
            .min_by(|a, b| {
                if lower {
                    a.1.total_cmp(&b.1)
                } else {
                    b.1.total_cmp(&a.1)
                }
            })
            .map(|(i, _)| i)
    };
    (pick(&|c| c.rmse, true), pick(&|c| c.r, false))
}

struct Style {
    sep: &'static str,
    end: &'static str,
    bold: fn(&str) -> String,
    /// Makes a label (model, channel) literal text in the format.
    escape: fn(&str) -> String,
}

/// Markdown: the characters that would end a cell or start emphasis, code or HTML (an
/// underscore inside a word is literal in GitHub's Markdown, and model names are full of them).
fn escape_markdown(s: &str) -> String {
    s.chars().fold(String::new(), |mut o, c| {
        if matches!(c, '\\' | '|' | '*' | '`' | '<' | '>') {
            o.push('\\');
        }
        o.push(c);
        o
    })
}

/// LaTeX: its ten special characters.
fn escape_latex(s: &str) -> String {
    s.chars().fold(String::new(), |mut o, c| {
        match c {
            '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                o.push('\\');
                o.push(c);
            }
            '\\' => o.push_str("\\textbackslash{}"),
            '~' => o.push_str("\\textasciitilde{}"),
            '^' => o.push_str("\\textasciicircum{}"),
            _ => o.push(c),
        }
        o
    })
}

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn line(out: &mut String, label: &str, cells: &[Cell], digits: usize, st: &Style) {
    let (br, bc) = best(cells);
    let _ = write!(out, "{}", (st.escape)(label));
    for (i, c) in cells.iter().enumerate() {
        let (r, p) = (fmt(c.rmse, digits), fmt(c.r, 2));
        let r = if br == Some(i) { (st.bold)(&r) } else { r };
        let p = if bc == Some(i) { (st.bold)(&p) } else { p };
        let _ = write!(out, "{}{r}{}{p}", st.sep, st.sep);
    }
    let _ = writeln!(out, "{}", st.end);
}

fn body(t: &ScoreTable, out: &mut String, st: &Style, section: &dyn Fn(&mut String, &str)) {
    for (kind, title, digits, pooled) in [
        (
            Kind::Joint,
            "Joint kinematics (RMSE in deg)",
            2,
            &t.pooled_joints,
        ),
        (Kind::Muscle, "Muscle activations", 3, &t.pooled_muscles),
        (
            Kind::Moment,
            "Joint kinetics (net moments, RMSE in N m/kg)",
            2,
            &t.pooled_moments,
        ),
    ] {
        let rows: Vec<&Row> = t.rows.iter().filter(|r| r.kind == kind).collect();
        if rows.is_empty() && kind == Kind::Moment {
            continue;
        }
        section(out, title);
        for r in &rows {
            line(out, &r.channel, &r.pooled, digits, st);
        }
        line(out, "Pooled", pooled, digits, st);
    }
}

/// Markdown, one column pair per model.
pub fn markdown(t: &ScoreTable) -> String {
    let mut out = String::from("| |");
    for m in &t.models {
        let m = escape_markdown(m);
        let _ = write!(out, " {m} RMSE | {m} r |");
    }
    out.push_str("\n|---|");
    out.push_str(&"---|---|".repeat(t.models.len()));
    out.push('\n');
    let st = Style {
        sep: " | ",
        end: " |",
        bold: |s| format!("**{s}**"),
        escape: escape_markdown,
    };
    let n = t.models.len();
    body(t, &mut out, &st, &|o: &mut String, title: &str| {
        let _ = writeln!(o, "| *{title}* |{}", " | |".repeat(n));
    });
    // Rows start with "| ".
    out.lines()
        .map(|l| {
            if l.starts_with('|') {
                l.to_owned()
            } else {
                format!("| {l}")
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// An HTML table in the paper's layout (for the report), best per row in bold.
pub fn html(t: &ScoreTable) -> String {
    let esc = escape_html;
    let mut out = String::from("<table>\n<thead><tr><th></th>");
    for m in &t.models {
        let _ = write!(out, "<th colspan=\"2\">{}</th>", esc(m));
    }
    out.push_str("</tr>\n<tr><th></th>");
    out.push_str(&"<th>RMSE</th><th>r</th>".repeat(t.models.len()));
    out.push_str("</tr></thead>\n<tbody>\n");
    let st = Style {
        sep: "</td><td>",
        end: "</td></tr>",
        bold: |s| format!("<b>{s}</b>"),
        escape: escape_html,
    };
    let n = t.models.len();
    let mut inner = String::new();
    body(t, &mut inner, &st, &|o: &mut String, title: &str| {
        let _ = writeln!(
            o,
            "<tr><th colspan=\"{}\" class=\"section\">{}</th></tr>",
            1 + 2 * n,
            esc(title)
        );
    });
    for l in inner.lines() {
        if l.starts_with("<tr>") {
            let _ = writeln!(out, "{l}");
        } else {
            let _ = writeln!(out, "<tr><td>{l}");
        }
    }
    out.push_str("</tbody>\n</table>\n");
    out
}

/// LaTeX tabular in the paper's layout.
pub fn latex(t: &ScoreTable) -> String {
    let esc = escape_latex;
    let mut out = format!(
        "\\begin{{tabular}}{{l{}}}\n\\hline\n",
        "cc".repeat(t.models.len())
    );
    for m in &t.models {
        let _ = write!(out, " & \\multicolumn{{2}}{{c}}{{{}}}", esc(m));
    }
    out.push_str(" \\\\\n");
    for _ in &t.models {
        out.push_str(" & RMSE & $r$");
    }
    out.push_str(" \\\\\n\\hline\n");
    let st = Style {
        sep: " & ",
        end: " \\\\",
        bold: |s| format!("\\textbf{{{s}}}"),
        escape: escape_latex,
    };
    let n = t.models.len();
    let mut inner = String::new();
    body(t, &mut inner, &st, &|o: &mut String, title: &str| {
        let _ = writeln!(
            o,
            "\\multicolumn{{{}}}{{l}}{{\\textit{{{title}}}}} \\\\",
            1 + 2 * n
        );
    });
    out.push_str(&inner);
    out.push_str("\\hline\n\\end{tabular}\n");
    out
}

/// Long CSV: one line per channel, model and bin (or "pooled"); the pooled lines also carry the
/// bootstrap 95% intervals and the paired p-values against the first model, where available.
pub fn csv(t: &ScoreTable) -> String {
    let mut out = String::from(
        "kind,channel,model,bin,rmse,r,n,rmse_lo,rmse_hi,r_lo,r_hi,rmse_p_vs_first,r_p_vs_first\n",
    );
    let kind = |k: Kind| match k {
        Kind::Joint => "joint",
        Kind::Muscle => "muscle",
        Kind::Moment => "moment",
    };
    let num = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:?}"));
    for row in &t.rows {
        for (m, model) in t.models.iter().enumerate() {
            let mut put = |bin: &str, c: &Cell, extra: [Option<f64>; 6]| {
                let extra: Vec<String> = extra.iter().map(|v| num(*v)).collect();
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{},{}",
                    kind(row.kind),
                    row.channel,
                    model,
                    bin,
                    num(c.rmse),
                    num(c.r),
                    c.n,
                    extra.join(",")
                );
            };
            let ci = row.intervals[m];
            let pt = row.paired[m];
            put(
                "pooled",
                &row.pooled[m],
                [
                    ci.map(|u| u.rmse.lo),
                    ci.map(|u| u.rmse.hi),
                    ci.and_then(|u| u.r.map(|r| r.lo)),
                    ci.and_then(|u| u.r.map(|r| r.hi)),
                    pt.map(|p| p.rmse_p),
                    pt.and_then(|p| p.r_p),
                ],
            );
            for (b, bin) in t.bins.iter().enumerate() {
                put(bin, &row.per_bin[b][m], [None; 6]);
            }
        }
    }
    out
}

/// Writes results.json, results.csv, table.md, table.tex and the `extra` files (relative paths,
/// subfolders made as needed) into `dir` as one
/// unit: everything goes to a temporary sibling folder that replaces `dir` only when complete.
/// An existing `dir` is replaced only with `force`. Returns the files written.
pub fn write_outputs(
    dir: &Path,
    t: &ScoreTable,
    extra: Vec<(String, Vec<u8>)>,
    force: bool,
) -> Result<Vec<PathBuf>, IoError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| IoError::Io { path, source }
    };
    if dir.exists() && !force {
        return Err(IoError::Exists(dir.to_path_buf()));
    }
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    // Every change to the staging folder is made under the staging lock, so an interrupt
    // removes the folder whole (`io::with_staging_lock`).
    with_staging_lock(|held| {
        held.push(tmp.clone());
        std::fs::create_dir_all(&tmp).map_err(io(&tmp))
    })?;
    let mut files: Vec<(String, Vec<u8>)> = vec![
        (
            "results.json".into(),
            serde_json::to_string_pretty(t)
                .expect("serialisable")
                .into_bytes(),
        ),
        ("results.csv".into(), csv(t).into_bytes()),
        ("table.md".into(), markdown(t).into_bytes()),
        ("table.tex".into(), latex(t).into_bytes()),
    ];
    files.extend(extra);
    let result = (|| {
        for (f, text) in &files {
            let path = tmp.join(f);
            with_staging_lock(|held| {
                if let Some(parent) = path.parent() {
                    std::fs::create_dir_all(parent).map_err(io(parent))?;
                }
                write_atomic_held(held, &path, text, false)
            })?;
        }
        with_staging_lock(|held| {
            if dir.exists() {
                std::fs::remove_dir_all(dir).map_err(io(dir))?;
            }
            std::fs::rename(&tmp, dir).map_err(io(dir))?;
            held.retain(|p| *p != tmp);
            Ok(())
        })
    })();
    if result.is_err() {
        with_staging_lock(|held| {
            let _ = std::fs::remove_dir_all(&tmp);
            held.retain(|p| *p != tmp);
        });
    }
    result.map(|()| files.iter().map(|(f, _)| dir.join(f)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_literal_text_in_each_format() {
        // LaTeX's ten special characters, each as LaTeX prints it literally.
        assert_eq!(
            escape_latex(r"a#b$c%d&e_f{g}h~i^j\k"),
            r"a\#b\$c\%d\&e\_f\{g\}h\textasciitilde{}i\textasciicircum{}j\textbackslash{}k"
        );
        // A pipe would split a Markdown cell, a star emphasise; underscores in names stay.
        assert_eq!(escape_markdown("A|B*C_D"), r"A\|B\*C_D");
        assert_eq!(escape_html("<b>&"), "&lt;b&gt;&amp;");
    }
}
