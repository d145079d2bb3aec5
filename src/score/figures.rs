//! Figures as SVG (text is drawn by the viewer, so no fonts are needed to build them) and a
//! self-contained HTML report that embeds them, after the paper's Figs. 3 and 4: one column per
//! channel, a human row first and one row per model, one line per speed bin from dark (slowest)
//! to light (fastest).

use std::fmt::Write as _;

use super::map::ChannelMap;
use super::table::{Kind, Rollout, ScoreTable};
use crate::io::gaitdata::SpeedBin;

const PANEL_W: f64 = 170.0;
const PANEL_H: f64 = 110.0;
const MARGIN: f64 = 36.0;

/// One speed bin's line in a panel: the bin index and its (percent of cycle, value) points.
type BinLine = (usize, Vec<(f64, f64)>);

/// Bin colour from dark to light blue.
fn colour(i: usize, n: usize) -> String {
    let t = if n > 1 {
        i as f64 / (n - 1) as f64
    } else {
        0.0
    };
    let (r, g, b) = (8.0 + t * 150.0, 48.0 + t * 150.0, 107.0 + t * 130.0);
    format!("rgb({:.0},{:.0},{:.0})", r, g, b)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// One figure: channels of `kind` as columns; rows: human, then each model.
pub fn svg(human: &[SpeedBin], rollouts: &[Rollout], map: &ChannelMap, kind: Kind) -> String {
    let channels: Vec<(String, Vec<(String, f64)>)> = match kind {
        Kind::Joint => map
            .joints
            .iter()
            .map(|(c, j)| (c.clone(), vec![(j.coordinate.clone(), j.sign)]))
            .collect(),
        Kind::Muscle => map
            .emg
            .iter()
            .filter(|(c, _)| human.iter().any(|b| b.emg.contains_key(*c)))
            .map(|(c, ms)| (c.clone(), ms.iter().map(|m| (m.clone(), 1.0)).collect()))
            .collect(),
        // Moments are tabled, not drawn.
        Kind::Moment => Vec::new(),
    };
    let to_unit = if kind == Kind::Joint {
        180.0 / std::f64::consts::PI
    } else {
        1.0
    };
    let rows = 1 + rollouts.len();
    let (w, h) = (
        MARGIN + channels.len() as f64 * (PANEL_W + MARGIN),
        MARGIN + rows as f64 * (PANEL_H + MARGIN),
    );
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    for (c, (channel, members)) in channels.iter().enumerate() {
        // Every row's series for this channel, to share one y range per column.
        let mut series: Vec<Vec<BinLine>> = vec![Vec::new(); rows];
        for (b, bin) in human.iter().enumerate() {
            let band = if kind == Kind::Joint {
                bin.angles.get(channel)
            } else {
                bin.emg.get(channel)
            };
            if let Some(band) = band {
                // Human EMG as the tables see it: divided by its peak over the bins.
                let scale = if kind == Kind::Muscle {
                    1.0 / human
                        .iter()
                        .filter_map(|x| x.emg.get(channel))
                        .flat_map(|x| x.mean.iter().copied())
                        .fold(f64::MIN, f64::max)
                } else {
                    to_unit
                };
                series[0].push((
                    b,
                    band.pct_gait
                        .iter()
                        .zip(&band.mean)
                        .map(|(p, v)| (*p, v * scale))
                        .collect(),
                ));
            }
            for (m, r) in rollouts.iter().enumerate() {
                let Some(wf) = r.bins.get(&bin.name) else {
                    continue;
                };
                let ys: Option<Vec<Vec<f64>>> = members
                    .iter()
                    .map(|(n, s)| wf.series.get(n).map(|y| y.iter().map(|v| v * s).collect()))
                    .collect();
                if let Some(ys) = ys {
                    let k = ys.len() as f64;
                    let pts = (0..wf.pct_gait.len())
                        .map(|i| {
                            (
                                wf.pct_gait[i],
                                ys.iter().map(|y| y[i]).sum::<f64>() / k * to_unit,
                            )
                        })
                        .collect();
                    series[m + 1].push((b, pts));
                }
            }
        }
        let (lo, hi) = series
            .iter()
            .flatten()
            .flat_map(|(_, p)| p.iter().map(|q| q.1))
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let (lo, hi) = if lo < hi {
            (lo, hi)
        } else {
            (lo - 1.0, lo + 1.0)
        };
        for (r, row) in series.iter().enumerate() {
            let (x0, y0) = (
                MARGIN + c as f64 * (PANEL_W + MARGIN),
                MARGIN + r as f64 * (PANEL_H + MARGIN),
            );
            // Column titles on the human row; model rows are labelled by model, shortened so
            // neighbouring panels' labels do not overlap.
            let short = |x: &str| {
                if x.chars().count() > 26 {
                    format!("{}…", x.chars().take(25).collect::<String>())
                } else {
                    x.to_owned()
                }
            };
            let title = if r == 0 {
                format!("{} (human)", esc(&short(channel)))
            } else {
                esc(&short(&rollouts[r - 1].label))
            };
            let _ = writeln!(
                out,
                "<g class=\"panel\"><rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{PANEL_W}\" height=\"{PANEL_H}\" fill=\"none\" stroke=\"#999\"/>"
            );
            let _ = writeln!(
                out,
                "<text x=\"{x0:.1}\" y=\"{:.1}\">{title}</text>",
                y0 - 6.0
            );
            let _ = writeln!(
                out,
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"9\" text-anchor=\"end\">{hi:.2}</text><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"9\" text-anchor=\"end\">{lo:.2}</text>",
                x0 - 3.0,
                y0 + 9.0,
                x0 - 3.0,
                y0 + PANEL_H
            );
            for (b, pts) in row {
                let path: Vec<String> = pts
                    .iter()
                    .map(|(p, v)| {
                        format!(
                            "{:.1},{:.1}",
                            x0 + p / 100.0 * PANEL_W,
                            y0 + PANEL_H - (v - lo) / (hi - lo) * PANEL_H
                        )
                    })
                    .collect();
                let _ = writeln!(
                    out,
                    "<polyline data-bin=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\" points=\"{}\"/>",
                    esc(&human[*b].name),
                    colour(*b, human.len()),
                    path.join(" ")
                );
            }
            out.push_str("</g>\n");
        }
    }
    // Legend: bins, dark to light.
    for (b, bin) in human.iter().enumerate() {
        let x = MARGIN + b as f64 * 90.0;
        let _ = writeln!(
            out,
            "<text x=\"{x:.1}\" y=\"{:.1}\" fill=\"{}\">{}</text>",
            h - 8.0,
            colour(b, human.len()),
            esc(&bin.name)
        );
    }
    out.push_str("</svg>\n");
    out
}

/// A self-contained HTML page: the table (HTML, from [`super::render::html`]) and both
/// figures inline.
pub fn report_html(t: &ScoreTable, table: &str, kinematics: &str, activations: &str) -> String {
    let mut html = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>musclebench report</title>\n<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{padding:2px 8px;text-align:right}td:first-child{text-align:left}th.section{text-align:left;font-style:italic;background:#f3f3f3}thead th{border-bottom:1px solid #999}.figure{overflow-x:auto}</style></head><body>\n<h1>musclebench: scores against human data</h1>\n",
    );
    let _ = writeln!(
        html,
        "<p>Models: {}. Speed bins: {}.</p>",
        esc(&t.models.join(", ")),
        esc(&t.bins.join(", "))
    );
    let _ = writeln!(html, "<h2>RMSE and Pearson r</h2>\n{table}");
    if !t.warnings.is_empty() {
        html.push_str("<h2>Warnings</h2><ul>\n");
        for w in &t.warnings {
            let _ = writeln!(html, "<li>{}</li>", esc(w));
        }
        html.push_str("</ul>\n");
    }
    let _ = writeln!(
        html,
        "<h2>Joint kinematics (deg)</h2>\n<div class=\"figure\">{kinematics}</div>\n<h2>Muscle activations and EMG</h2>\n<div class=\"figure\">{activations}</div>\n</body></html>"
    );
    html
}

/// Errors rasterising a figure.
#[derive(Debug, thiserror::Error)]
pub enum RasterError {
    #[error("figure SVG: {0}")]
    Svg(String),
    #[error("figure PNG: {0}")]
    Png(String),
}

/// Rasterises one of these SVGs to PNG with the font the crate ships (Ubuntu Light, from
/// epaint_default_fonts), so it works on machines without system fonts or fontconfig.
pub fn png(svg: &str, scale: f32) -> Result<Vec<u8>, RasterError> {
    use resvg::{tiny_skia, usvg};
    let mut opt = usvg::Options::default();
    let db = std::sync::Arc::make_mut(&mut opt.fontdb);
    db.load_font_data(epaint_default_fonts::UBUNTU_LIGHT.to_vec());
    db.set_sans_serif_family("Ubuntu");
    opt.font_family = "Ubuntu".into();
    let tree = usvg::Tree::from_str(svg, &opt).map_err(|e| RasterError::Svg(e.to_string()))?;
    let size = tree
        .size()
        .to_int_size()
        .scale_by(scale)
        .ok_or_else(|| RasterError::Png("empty figure".into()))?;
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| RasterError::Png("size".into()))?;
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| RasterError::Png(e.to_string()))
}
