//! Motions named on the command line, read into clips and retargeted in parallel: one rayon
//! task per clip (frames within a clip stay sequential, each warm-started from the one before),
//! results in the order given, so the output does not depend on the number of threads.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::fit::Weights;
use super::sites::{self, SiteTargets};
use super::{Reference, RetargetError, recorded, source, walk_reference};
use crate::io::gaitdata::SpeedBin;
use crate::sim::Model;

/// What to retarget, and how.
pub struct Request<'a> {
    /// Each an OpenSim IK `.mot`/`.sto`, a trajectory `.npz`, a marker `.trc`, or a data set
    /// and speed bin (`schwartz2008:Free`).
    pub motions: &'a [String],
    /// The model `.mot` and data-set motion is posed on.
    pub source: &'a Model,
    pub target: &'a Model,
    /// The target's MJCF file (marker sites are added to it for `.trc` motion).
    pub target_path: &'a Path,
    pub weights: &'a BTreeMap<String, Weights>,
    /// `.mot` coordinate map TOML; default: the gait2392 family's.
    pub coordinates: Option<&'a Path>,
    pub ignore_missing: bool,
    /// The `.osim` the IK files were solved on: its coordinate ranges decide the knee's sign.
    pub osim: Option<&'a Path>,
    /// `.trc` marker map (an .osim MarkerSet or a TOML).
    pub markers: Option<&'a Path>,
    /// Periodic walks: gait cycles and frames per cycle.
    pub cycles: usize,
    pub frames: usize,
}

enum Job {
    Poses {
        label: String,
        poses: Vec<Vec<f64>>,
        fps: f64,
    },
    Walk(Box<SpeedBin>),
    Sites {
        model: Model,
        clip: SiteTargets,
    },
}

impl Job {
    fn label(&self) -> String {
        match self {
            Job::Poses { label, .. } => label.clone(),
            Job::Walk(bin) => format!("walk {}", bin.name),
            Job::Sites { clip, .. } => clip.label.clone(),
        }
    }
}

fn has_ext(motion: &str, ext: &[&str]) -> bool {
    Path::new(motion)
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| ext.iter().any(|x| e.eq_ignore_ascii_case(x)))
}

/// True when `motion` is a recorded file (one clip or more), not a periodic data-set walk.
pub fn is_recorded(motion: &str) -> bool {
    has_ext(motion, &["mot", "sto", "npz", "trc"])
}

fn jobs(req: &Request, notes: &mut Vec<String>) -> Result<Vec<Job>, RetargetError> {
    let mut jobs = Vec::new();
    // The coordinate and marker maps are read once, for every motion that needs them.
    let (mut coordinate_map, mut marker_map) = (None, None);
    let ranges = req.osim.map(source::osim_ranges).transpose()?;
    for motion in req.motions {
        let path = PathBuf::from(motion);
        if has_ext(motion, &["mot", "sto"]) {
            let storage = opensim_convert::Storage::read_finite(&path)?;
            if coordinate_map.is_none() {
                coordinate_map = Some(match req.coordinates {
                    Some(p) => {
                        let text = std::fs::read_to_string(p)
                            .map_err(|e| RetargetError::Data(format!("{}: {e}", p.display())))?;
                        source::read_map(&text, &p.display().to_string())?
                    }
                    // A model converted from OpenSim has the .mot's own coordinates.
                    None if req.source.index().joint("root").is_none() => BTreeMap::new(),
                    None => source::read_map(source::OPENSIM_COORDINATES, "built-in OpenSim map")?,
                });
            }
            let map = coordinate_map.as_ref().expect("read above");
            let options = source::MotOptions {
                map,
                ignore_missing: req.ignore_missing,
                osim_ranges: ranges.as_ref(),
            };
            let read = source::mot_poses(req.source, &storage, motion, &options)?;
            notes.extend(read.notes);
            jobs.push(Job::Poses {
                label: motion.clone(),
                poses: read.poses,
                fps: read.fps,
            });
        } else if has_ext(motion, &["npz"]) {
            for clip in sites::npz_clips(&path, req.weights)? {
                jobs.push(Job::Sites {
                    model: req.target.clone(),
                    clip,
                });
            }
        } else if has_ext(motion, &["trc"]) {
            let map_path = req.markers.ok_or_else(|| {
                RetargetError::Data(format!(
                    "{motion}: a .trc needs a marker map (--markers MODEL.osim or MAP.toml)"
                ))
            })?;
            if marker_map.is_none() {
                marker_map = Some(sites::read_marker_map(map_path)?);
            }
            let map = marker_map.as_ref().expect("read above");
            let trc = opensim_convert::Trc::read(&path)
                .map_err(|e| RetargetError::Data(e.to_string()))?;
            let doc = crate::mjcf::Document::load(req.target_path)
                .map_err(|e| RetargetError::Data(e.to_string()))?;
            let (model, clip, skipped) = sites::trc_targets(&trc, &path, map, doc)?;
            if !skipped.is_empty() {
                notes.push(format!(
                    "{motion}: {} markers not used: {}",
                    skipped.len(),
                    skipped.join(", ")
                ));
            }
            jobs.push(Job::Sites { model, clip });
        } else {
            jobs.push(Job::Walk(Box::new(super::dataset_bin(motion)?)));
        }
    }
    Ok(jobs)
}

/// The motions read into clips, ready to fit.
pub struct Clips {
    jobs: Vec<Job>,
    /// For the user: markers left out, and why.
    pub notes: Vec<String>,
}

impl Clips {
    /// Reads every motion of `req` (an `.npz` gives one clip per split).
    pub fn read(req: &Request) -> Result<Clips, RetargetError> {
        let mut notes = Vec::new();
        let jobs = jobs(req, &mut notes)?;
        Ok(Clips { jobs, notes })
    }

    /// One label per clip (file, clip number, or walk and bin), in order.
    pub fn labels(&self) -> Vec<String> {
        self.jobs.iter().map(Job::label).collect()
    }

    pub fn len(&self) -> usize {
        self.jobs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.jobs.is_empty()
    }

    /// Fits the clips in parallel; `progress` is told each finished clip. The references
    /// come in input order.
    pub fn fit(
        &self,
        req: &Request,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<Reference>, RetargetError> {
        self.jobs
            .par_iter()
            .map(|job| {
                let r = match job {
                    Job::Poses { poses, fps, .. } => recorded::recorded_reference(
                        req.source,
                        req.target,
                        poses,
                        *fps,
                        req.weights,
                    ),
                    Job::Walk(bin) => walk_reference(
                        req.source,
                        req.target,
                        bin,
                        req.cycles,
                        req.frames,
                        req.weights,
                    ),
                    Job::Sites { model, clip } => {
                        recorded::sites_reference(model, req.target, clip)
                            .map_err(|e| RetargetError::Data(format!("{}: {e}", clip.label)))
                    }
                };
                progress();
                r
            })
            .collect()
    }
}
