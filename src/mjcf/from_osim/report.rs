//! The `mjcf from-osim` job: conversion, validation when asked, and the report (Markdown
//! table, CSV, figure), every file written atomically.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use opensim_convert::convert;

use super::{
    Converted, PathError, from_osim_with, muscles_json, per_muscle, run_opensim, sidecar_path,
    tune_wraps, validate,
};
use crate::mjcf::MjcfError;

/// The report's Markdown: conversion notes, fits, and the validation table.
pub fn report_markdown(c: &Converted, errors: Option<&[PathError]>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# {} converted to MJCF\n", c.osim.path.display());
    let _ = writeln!(
        s,
        "{} bodies, {} joints, {} muscles; MuJoCo: nq {}, nu {}, {} joint equalities.\n",
        c.osim.bodies.len(),
        c.osim.joints.len(),
        c.osim.muscles.len(),
        c.model.nq(),
        c.model.nu(),
        c.model.joint_couplings().len()
    );
    s.push_str("## Approximations and elements not carried\n\n");
    for n in &c.conversion.notes {
        let _ = writeln!(s, "- {n}");
    }
    s.push_str("\n## Polynomial fits (MuJoCo joint equalities)\n\nA quartic of the driver, or degree 8: the quartic plus two twin joints on the same axis driven through helper joints (where the quartic misses by more than 0.05 mm or 0.5 mrad and the body has room):\n\n| joint | driven by | degree | max error |\n|---|---|---|---|\n");
    for f in &c.conversion.fits {
        let (v, unit) = if f.slide {
            (f.max_error * 1e3, "mm")
        } else {
            (f.max_error.to_degrees(), "deg")
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {v:.3} {unit} |",
            f.joint, f.driver, f.degree
        );
    }
    s.push_str(
        "\n## MuJoCo muscles\n\nlengthrange from sweeping the free coordinates; range = (lengthrange - tendon_slack_length) / optimal_fiber_length; lmin, lmax, fpmax fitted to the Millard curves (osim_gains), with the RMS misfit in normalised force:\n\n| muscle | lengthrange (m) | range | lmin | lmax | fpmax | fvmax | active RMS | passive RMS |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for ((m, lr, r), (_, g)) in c.ranges.iter().zip(&c.gains) {
        let _ = writeln!(
            s,
            "| {m} | {:.4}-{:.4} | {:.3}-{:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} |",
            lr[0], lr[1], r[0], r[1], g.lmin, g.lmax, g.fpmax, g.fvmax, g.active_rms, g.passive_rms
        );
    }
    if let Some(errors) = errors {
        s.push_str("\n## Against OpenSim 4.6\n\nRMS over each free coordinate's range (others at default), per muscle:\n\n| muscle | MTU length RMS (mm) | moment arm RMS (mm) |\n|---|---|---|\n");
        for (m, l, r) in per_muscle(errors) {
            let _ = writeln!(s, "| {m} | {:.3} | {:.3} |", l * 1e3, r * 1e3);
        }
        let mut gaps: BTreeMap<&str, f64> = BTreeMap::new();
        for e in errors.iter().filter(|e| e.opensim_gap_max > 1e-6) {
            let g = gaps.entry(e.muscle.as_str()).or_default();
            *g = g.max(e.opensim_gap_max);
        }
        if !gaps.is_empty() {
            s.push_str("\nLengths are compared with the length of OpenSim's own path. Where a path wraps over more than one object, OpenSim's `getLength` is not that length (it moves the tangent points after measuring the wraps; opensim_paths.py). Largest |getLength - path length|:\n\n");
            for (m, g) in gaps {
                let _ = writeln!(s, "- {m}: {:.3} mm", g * 1e3);
            }
        }
    }
    s
}

/// A bar figure of the per-muscle RMS errors (mm), with the 1 mm and 2 mm targets.
pub fn report_svg(errors: &[PathError]) -> String {
    let rows = per_muscle(errors);
    let (w, bar, left) = (800.0, 14.0, 150.0);
    let h = 60.0 + bar * rows.len() as f64;
    let xmax = rows
        .iter()
        .map(|r| (r.1 * 1e3).max(r.2 * 1e3))
        .fold(3.0, f64::max);
    let panel = (w - left - 90.0) / 2.0;
    let x = |p: usize, v: f64| left + p as f64 * (panel + 45.0) + panel * (v / xmax).min(1.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"10\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    for (p, (title, target)) in [
        ("MTU length RMS error (mm)", 1.0),
        ("moment arm RMS error (mm)", 2.0),
    ]
    .iter()
    .enumerate()
    {
        let _ = writeln!(s, "<text x=\"{}\" y=\"20\">{title}</text>", x(p, 0.0));
        let _ = writeln!(
            s,
            "<line x1=\"{0}\" y1=\"28\" x2=\"{0}\" y2=\"{1}\" stroke=\"red\" stroke-dasharray=\"3,2\"/>",
            x(p, *target),
            h - 20.0
        );
    }
    for p in 0..2 {
        for t in [0.0, 0.5 * xmax, xmax] {
            let _ = writeln!(
                s,
                "<text x=\"{:.2}\" y=\"{}\" text-anchor=\"middle\">{t:.1}</text>",
                x(p, t),
                h - 6.0
            );
        }
    }
    for (i, (m, l, r)) in rows.iter().enumerate() {
        let y = 30.0 + bar * i as f64;
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{m}</text>",
            left - 6.0,
            y + bar - 4.0
        );
        for (p, v) in [l * 1e3, r * 1e3].iter().enumerate() {
            let _ = writeln!(
                s,
                "<rect x=\"{}\" y=\"{y}\" width=\"{:.2}\" height=\"{}\" fill=\"#4a7ab7\"/>",
                x(p, 0.0),
                x(p, *v) - x(p, 0.0),
                bar - 3.0
            );
            let _ = writeln!(
                s,
                "<text x=\"{:.2}\" y=\"{}\" font-size=\"8\">{v:.2}</text>",
                x(p, *v) + 3.0,
                y + bar - 5.0
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// What `mjcf from-osim` is asked to do (also its command-line arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct Job {
    /// The OpenSim model (.osim, OpenSim 3 or 4 format).
    pub osim: PathBuf,
    /// The MJCF to write; the muscle sidecar goes next to it (`NAME.muscles.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// Folder for the report: conversion.md, validation.csv, validation.svg/.png.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// OpenSim's sweep (opensim_convert/peer/opensim_paths.py's CSV) to validate against,
    /// instead of running OpenSim.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// The Python that has OpenSim (`python3 -m pip install opensim==4.6`).
    #[arg(long, default_value = "python3")]
    pub python: String,
    /// Points per coordinate in the validation sweep.
    #[arg(long, default_value_t = 21)]
    pub points: usize,
    /// Enforce OpenSim's wrap quadrants (MuJoCo side sites) where that brings the muscles
    /// closer to OpenSim's sweep, wrap by wrap (see `tune_wraps`; needs --report).
    #[arg(long)]
    pub tune_wraps: bool,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
}

/// What the job wrote and the validation's per-muscle errors (when a report was asked for).
pub struct Outcome {
    pub written: Vec<PathBuf>,
    pub converted: Converted,
    pub errors: Option<Vec<PathError>>,
}

/// Converts, validates when asked, and writes everything (each file atomically; nothing is
/// written when any step fails, and nothing is replaced without `force`).
pub fn execute(job: &Job) -> Result<Outcome, MjcfError> {
    let sidecar = sidecar_path(&job.out);
    let mut targets = vec![job.out.clone(), sidecar.clone()];
    if let Some(dir) = &job.report {
        for f in REPORT_FILES {
            targets.push(dir.join(f));
        }
    } else if job.tune_wraps {
        return Err(MjcfError::Invalid(
            "--tune-wraps compares with OpenSim: it needs --report".into(),
        ));
    }
    if !job.force
        && let Some(t) = targets.iter().find(|t| t.exists())
    {
        return Err(crate::io::IoError::Exists(t.clone()).into());
    }
    // OpenSim's sweep, when a report is asked for (run now, removed after).
    let reference = match (&job.report, &job.reference) {
        (None, _) => None,
        (Some(_), Some(r)) => Some(r.clone()),
        (Some(_), None) => {
            let r = std::env::temp_dir()
                .join(format!("musclebench-opensim-{}.csv", std::process::id()));
            run_opensim(&job.python, &job.osim, &r, job.points)?;
            Some(r)
        }
    };
    let result = convert_and_validate(job, reference.as_deref());
    if job.reference.is_none()
        && let Some(r) = &reference
    {
        let _ = std::fs::remove_file(r);
    }
    let (converted, errors) = result?;
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![
        (job.out.clone(), converted.doc.to_xml().into_bytes()),
        (sidecar, muscles_json(&converted.osim).into_bytes()),
    ];
    if let (Some(dir), Some(e)) = (&job.report, &errors) {
        let svg = report_svg(e);
        let png =
            crate::score::figures::png(&svg, 2.0).map_err(|x| MjcfError::Invalid(x.to_string()))?;
        let mut csv = String::from(
            "muscle,coordinate,samples,length_rms_m,length_max_m,moment_arm_rms_m,moment_arm_max_m\n",
        );
        for r in e {
            let _ = writeln!(
                csv,
                "{},{},{},{:?},{:?},{:?},{:?}",
                r.muscle,
                r.coordinate,
                r.samples,
                r.length_rms,
                r.length_max,
                r.moment_arm_rms,
                r.moment_arm_max
            );
        }
        std::fs::create_dir_all(dir)
            .map_err(|x| MjcfError::Invalid(format!("{}: {x}", dir.display())))?;
        files.push((
            dir.join(REPORT_FILES[0]),
            report_markdown(&converted, Some(e)).into_bytes(),
        ));
        files.push((dir.join(REPORT_FILES[1]), csv.into_bytes()));
        files.push((dir.join(REPORT_FILES[2]), svg.into_bytes()));
        files.push((dir.join(REPORT_FILES[3]), png));
    }
    let mut written = Vec::new();
    for (path, bytes) in &files {
        crate::io::write_atomic(path, bytes, job.force)?;
        written.push(path.clone());
    }
    Ok(Outcome {
        written,
        converted,
        errors,
    })
}

/// The conversion (tuned when asked) and its errors against `reference`.
fn convert_and_validate(
    job: &Job,
    reference: Option<&Path>,
) -> Result<(Converted, Option<Vec<PathError>>), MjcfError> {
    let options = match reference {
        Some(r) if job.tune_wraps => convert::Options {
            side_sites: tune_wraps(&job.osim, r)?,
            ..Default::default()
        },
        _ => convert::Options::default(),
    };
    let converted = from_osim_with(&job.osim, &options)?;
    let errors = reference.map(|r| validate(&converted, r)).transpose()?;
    Ok((converted, errors))
}

/// The report's files, in the order [`execute`] writes them.
pub const REPORT_FILES: [&str; 4] = [
    "conversion.md",
    "validation.csv",
    "validation.svg",
    "validation.png",
];
