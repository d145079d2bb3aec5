//! Actuator length ranges after edits. MuJoCo's muscle normalises length by its `lengthrange`
//! (L0 = (lr1 - lr0) / (range1 - range0)), so the range is part of the muscle's identity and is
//! kept wherever the path is unchanged. Where an edit changes a path (a fuse removes joints it
//! crossed), the part of the range that those joints produced is re-measured on the edited
//! model; where scaling changes a path's size, the range follows the path's length.

use std::collections::BTreeSet;

use super::doc::{Document, format_numbers, set_attr};
use super::{EditLog, MjcfError};
use crate::sim::Model;

/// Muscle actuators of `model` whose tendon path crosses any joint in `joints`.
pub fn crossing(model: &Model, joints: &BTreeSet<String>) -> BTreeSet<String> {
    let index = model.index();
    let ids: BTreeSet<usize> = joints.iter().filter_map(|j| index.joint(j)).collect();
    index
        .actuators
        .iter()
        .filter(|a| a.is_muscle)
        .filter(|a| {
            a.tendon.is_some_and(|t| {
                model.tendon_path_bodies(t).windows(2).any(|w| {
                    model
                        .joints_between(w[0], w[1])
                        .iter()
                        .any(|j| ids.contains(j))
                })
            })
        })
        .map(|a| a.name.clone())
        .collect()
}

/// Lengths of the actuators (one row per pose) over a grid of `points` values across each
/// joint of `over` (their ranges), the other joints at qpos0 and joint couplings applied.
fn grid_lengths(
    model: &Model,
    actuators: &[String],
    over: &[String],
    points: usize,
) -> Result<Vec<Vec<f64>>, MjcfError> {
    let index = model.index();
    let mut joints = Vec::new();
    for j in over {
        let id = model.joint_id(j)?;
        let info = &index.joints[id];
        let range = info.range.ok_or_else(|| {
            MjcfError::Invalid(format!(
                "{}: joint `{j}` has no range to measure over",
                model.label()
            ))
        })?;
        joints.push((info.qpos_adr, range));
    }
    let rows: Vec<usize> = actuators
        .iter()
        .map(|a| model.actuator_id(a).map(|i| index.actuators[i].output))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    let mut data = model.make_data();
    let zeros = vec![0.0; model.nv()];
    let total = points.pow(joints.len() as u32);
    for k in 0..total {
        let mut qpos = model.qpos0().to_vec();
        let mut rest = k;
        for (adr, [lo, hi]) in &joints {
            let f = (rest % points) as f64 / (points - 1) as f64;
            rest /= points;
            qpos[*adr] = lo + f * (hi - lo);
        }
        model.apply_couplings(&mut qpos);
        data.set_kinematics(&qpos, &zeros)?;
        out.push(rows.iter().map(|&r| data.mtu_lengths()[r]).collect());
    }
    Ok(out)
}

/// After a fuse: for the muscles whose paths crossed `removed` joints, each end of the length
/// range is re-measured at the pose that produced it. Over a grid of the `over` joints, the pose
/// whose length in `before` is nearest that end is found; the end becomes the edited model's
/// length there plus the residual. An unchanged path keeps its range exactly. Writes explicit
/// `lengthrange`s into `doc`.
pub fn remeasure(
    before: &Model,
    doc: &mut Document,
    removed: &BTreeSet<String>,
    over: &[String],
    points: usize,
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let after = doc.compile()?;
    let present: BTreeSet<String> = after
        .index()
        .muscles()
        .iter()
        .map(|&a| after.index().actuators[a].name.clone())
        .collect();
    let affected: Vec<String> = crossing(before, removed)
        .intersection(&present)
        .cloned()
        .collect();
    if affected.is_empty() {
        return Ok(());
    }
    let points = points.max(2);
    let old = grid_lengths(before, &affected, over, points)?;
    let new = grid_lengths(&after, &affected, over, points)?;
    let mut worst: f64 = 0.0;
    let mut ranges = Vec::new();
    let mut inert = Vec::new();
    for (i, name) in affected.iter().enumerate() {
        let a = before.actuator_id(name)?;
        let lr = before
            .muscle_params(a)
            .map(|p| p.lengthrange)
            .unwrap_or([0.0, 0.0]);
        let at = |end: f64| {
            // First nearest pose in grid order, so the result is deterministic.
            let k = (0..old.len()).fold(0, |best, k| {
                if (old[k][i] - end).abs() < (old[best][i] - end).abs() {
                    k
                } else {
                    best
                }
            });
            new[k][i] + (end - old[k][i])
        };
        let lr_new = [at(lr[0]), at(lr[1])];
        let (lo, hi) = new
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
                (a.min(r[i]), b.max(r[i]))
            });
        if hi - lo < 1e-9 {
            // Both ends now on one rigid body: constant length, no moment arm; keep the range.
            inert.push(name.clone());
            continue;
        }
        if !(lr_new[0] > 0.0 && lr_new[1] > lr_new[0]) {
            return Err(MjcfError::Invalid(format!(
                "{}: actuator `{name}`: re-measured length range {lr_new:?} is empty",
                doc.label
            )));
        }
        let span = |r: [f64; 2]| r[1] - r[0];
        worst = worst.max((span(lr_new) / span(lr) - 1.0).abs());
        ranges.push((name.clone(), lr_new));
    }
    set_lengthranges(doc, &ranges);
    log.note(format!(
        "re-measured the length range of {} muscles whose paths crossed removed joints, over {} ({}^{} poses); largest change of span {:.1}%",
        ranges.len(),
        over.join(", "),
        points,
        over.len(),
        100.0 * worst
    ));
    if !inert.is_empty() {
        log.note(format!(
            "{} muscles now have both ends on one rigid body (constant length, no moment arm) and keep their ranges: {}",
            inert.len(),
            super::edit::join(&inert.iter().cloned().collect())
        ));
    }
    Ok(())
}

/// Writes `lengthrange` attributes on the named actuators.
pub fn set_lengthranges(doc: &mut Document, ranges: &[(String, [f64; 2])]) {
    let map: std::collections::HashMap<&str, [f64; 2]> =
        ranges.iter().map(|(n, r)| (n.as_str(), *r)).collect();
    for s in doc
        .root
        .children
        .iter_mut()
        .filter(|s| s.name == "actuator")
    {
        for a in s.children.iter_mut() {
            if let Some(r) = a.attr("name").and_then(|n| map.get(n)) {
                set_attr(a, "lengthrange", &format_numbers(r));
            }
        }
    }
}
