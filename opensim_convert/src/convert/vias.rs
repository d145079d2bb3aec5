//! Conditional path points as one-sided via points: a thin MuJoCo wrap cylinder at the point,
//! with a side site, so that MuJoCo bends the path over the point where OpenSim's point would
//! bend it. MuJoCo's rule is `wrap_circle` (engine_util_misc.c): it wraps when the straight
//! segment's point nearest the axis lies inside the circle or opposite the side site.
//! OpenSim's rule is `ConditionalPathPoint::isActive`: the coordinate within the point's range.

use std::collections::BTreeMap;

use super::emit::{BodyExtras, num, nums, pose_attrs, y_up_to_z_up};
use super::frame::{self, Transform, Vec3};
use super::kinematics::{self, Drive, MjJoint};
use super::model::{Joint, MusclePath, OsimModel, PathPoint, PointKind};

/// The joint holding `coordinate`'s own hinge, and that hinge.
fn own_hinge<'a>(
    model: &'a OsimModel,
    mj: &'a [Vec<MjJoint>],
    coordinate: &str,
) -> Option<(&'a Joint, &'a MjJoint)> {
    model.joints.iter().zip(mj).find_map(|(j, ms)| {
        ms.iter()
            .find(|m| !m.slide && matches!(&m.drive, Drive::Primary(c) if c == coordinate))
            .map(|m| (j, m))
    })
}

/// The axis (a point on it, unit direction) of `coordinate`'s own hinge in the ground frame at
/// the default pose.
pub(super) fn hinge_axis_world(
    model: &OsimModel,
    mj: &[Vec<MjJoint>],
    poses: &BTreeMap<String, Transform>,
    coordinate: &str,
) -> Option<(Vec3, Vec3)> {
    let (joint, hinge) = own_hinge(model, mj, coordinate)?;
    let child = poses.get(&joint.child)?;
    Some((
        child.apply(hinge.pos),
        frame::mat_vec(&child.rot, hinge.axis),
    ))
}

/// What placing a muscle's one-sided via points needs: its path, its sites so far (name, world
/// position at the default pose, 1-based OpenSim point index) and the coordinates' ranges.
pub(super) struct Vias<'a> {
    pub(super) model: &'a OsimModel,
    pub(super) mj: &'a [Vec<MjJoint>],
    pub(super) path: &'a MusclePath,
    pub(super) sites: &'a [(String, Vec3, usize)],
    pub(super) range: &'a dyn Fn(&str) -> [f64; 2],
}

impl Vias<'_> {
    /// Puts each conditional point of `points` (where in `sites` it would be, the point, its
    /// coordinate) on its segment as a one-sided via point (`via_cylinder`), the bend's side
    /// taken mid-way through the point's active range; a point whose segment already has a wrap,
    /// or that cannot be one, is dropped with a note.
    pub(super) fn place(
        &self,
        points: &[(usize, &PathPoint, &str)],
        on_segment: &mut BTreeMap<usize, String>,
        extras: &mut BTreeMap<String, BodyExtras>,
        notes: &mut Vec<String>,
    ) {
        let sites = self.sites;
        for &(at, p, coordinate) in points {
            let Some(seg) = at.checked_sub(1).filter(|&s| s + 1 < sites.len()) else {
                continue;
            };
            let lost = |why: &str| {
                format!(
                    "conditional point `{}` of `{}`: {why}; dropped",
                    p.name, self.path.muscle.name
                )
            };
            if on_segment.contains_key(&seg) {
                notes.push(lost("its segment already has a wrap"));
                continue;
            }
            let PointKind::Conditional { range, .. } = &p.kind else {
                unreachable!("conditional points only")
            };
            let [lo, hi] = (self.range)(coordinate);
            let mid = 0.5 * (range[0].max(lo) + range[1].min(hi));
            let q = kinematics::coordinates_with(self.model, coordinate, mid);
            let poses = kinematics::body_poses(self.model, &q);
            let ends = self.ends(seg, &q, &poses);
            // Named like the point's site would be, unique across muscles.
            let m = &self.path.muscle.name;
            let base = if p.name.starts_with(m.as_str()) {
                p.name.clone()
            } else {
                format!("{m}-{}", p.name)
            };
            match via_cylinder(self, &poses, (p, seg), &base, coordinate, ends, extras) {
                Ok(via) => {
                    let (g, side) = (&via.geom, &via.side);
                    on_segment.insert(seg, format!("<geom geom=\"{g}\" sidesite=\"{side}\"/>"));
                    if let Some((body, at)) = &via.switch {
                        notes.push(format!(
                            "conditional point `{}` of `{m}`: its via point's side site rides on `{body}`, so MuJoCo leaves the point where OpenSim switches it off, at {coordinate} = {:.1} deg",
                            p.name,
                            at.to_degrees()
                        ));
                    }
                }
                Err(why) => notes.push(lost(&why)),
            }
        }
    }

    /// Where the ends of site segment `seg` lie (ground frame) at coordinates `q`, whose body
    /// poses are `poses`.
    fn ends(
        &self,
        seg: usize,
        q: &BTreeMap<String, f64>,
        poses: &BTreeMap<String, Transform>,
    ) -> [Vec3; 2] {
        [seg, seg + 1].map(|s| {
            let n = &self.path.points[self.sites[s].2 - 1];
            let x = kinematics::point_location(n, q);
            poses.get(&n.body).map_or(x, |b| b.apply(x))
        })
    }

    /// Whether MuJoCo wraps segment `seg` over the via cylinder of `p` (`axis` in p's body) at
    /// coordinates `q` when its side site is at `side` (body, location), by `wrap_circle`'s
    /// test; none when the side site comes within twice the radius of the axis, where MuJoCo
    /// would wrap inside the cylinder instead.
    fn wraps_at(
        &self,
        (p, seg): (&PathPoint, usize),
        axis: Vec3,
        side: (&str, Vec3),
        q: &BTreeMap<String, f64>,
    ) -> Option<bool> {
        let poses = kinematics::body_poses(self.model, q);
        let body = poses.get(&p.body)?;
        let across = across_axis(body.apply(p.location), frame::mat_vec(&body.rot, axis));
        let [a, b] = self.ends(seg, q, &poses).map(&across);
        let s = across(poses.get(side.0)?.apply(side.1));
        if frame::norm(s) < 2.0 * VIA_RADIUS {
            return None;
        }
        let near = nearest(a, b);
        Some(frame::norm(near) <= VIA_RADIUS || frame::dot(s, near) < 0.0)
    }

    /// How much longer segment `seg` is through `p` than straight at coordinates `q` (m): what
    /// wrapping over the via point, or not, changes.
    fn detour(&self, (p, seg): (&PathPoint, usize), q: &BTreeMap<String, f64>) -> f64 {
        let poses = kinematics::body_poses(self.model, q);
        let Some(body) = poses.get(&p.body) else {
            return 0.0;
        };
        let c = body.apply(p.location);
        let [a, b] = self.ends(seg, q, &poses);
        let dist = |x: Vec3, y: Vec3| frame::norm(frame::sub(x, y));
        dist(a, c) + dist(c, b) - dist(a, b)
    }

    /// The poses a side site is checked at: `coordinate` across its range, and with each other
    /// coordinate that moves the bodies in `bodies` relative to `fixed` across its range too.
    fn checks(&self, coordinate: &str, fixed: &str, bodies: &[&str]) -> Vec<BTreeMap<String, f64>> {
        let span = |c: &str, n: usize| {
            let [lo, hi] = (self.range)(c);
            (0..n).map(move |i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        };
        let moves =
            |c: &str| kinematics::moves_relative(self.model, c, (self.range)(c), fixed, bodies);
        let mut out: Vec<_> = span(coordinate, 121)
            .map(|v| kinematics::coordinates_with(self.model, coordinate, v))
            .collect();
        let others = self.model.joints.iter().flat_map(|j| &j.coordinates);
        for c in others.filter(|c| c.name != coordinate && moves(&c.name)) {
            for v in span(coordinate, 31) {
                for w in span(&c.name, 7) {
                    out.push(kinematics::coordinates_at(
                        self.model,
                        &[(coordinate, v), (&c.name, w)],
                    ));
                }
            }
        }
        out
    }

    /// The bodies on either side of `coordinate`'s joint other than the ground and p's own.
    fn hosts(&self, p: &PathPoint, coordinate: &str) -> Option<Vec<&str>> {
        let (joint, _) = own_hinge(self.model, self.mj, coordinate)?;
        let ground = &self.model.bodies[0].name;
        Some(
            [&joint.child, &joint.parent]
                .into_iter()
                .filter(|b| *b != ground && **b != p.body)
                .map(String::as_str)
                .collect(),
        )
    }

    /// The poses a via point on segment `seg` is judged at ([`Vias::checks`]), over the bodies
    /// that carry its side site candidates and the segment's ends.
    fn grid(
        &self,
        (p, seg): (&PathPoint, usize),
        coordinate: &str,
    ) -> Option<Vec<BTreeMap<String, f64>>> {
        let mut moved = self.hosts(p, coordinate)?;
        for s in [seg, seg + 1] {
            moved.push(&self.path.points[self.sites[s].2 - 1].body);
        }
        Some(self.checks(coordinate, &p.body, &moved))
    }

    /// How far MuJoCo's path departs from OpenSim's over `grid` with the via cylinder's side
    /// site at `side` (None: no via point at all): the sum of squared detours (m^2) at the poses
    /// where MuJoCo bends the path over the point and OpenSim's point is off, or the reverse.
    fn mismatch(
        &self,
        (p, seg): (&PathPoint, usize),
        axis: Vec3,
        side: Option<(&str, Vec3)>,
        grid: &[BTreeMap<String, f64>],
        coordinate: &str,
    ) -> f64 {
        let PointKind::Conditional { range, .. } = &p.kind else {
            return 0.0;
        };
        grid.iter()
            .map(|q| {
                let x = q.get(coordinate).copied().unwrap_or(0.0);
                let active = range[0] <= x && x <= range[1];
                let wraps = side
                    .and_then(|s| self.wraps_at((p, seg), axis, s, q))
                    .unwrap_or(false);
                if wraps == active {
                    0.0
                } else {
                    self.detour((p, seg), q).powi(2)
                }
            })
            .sum()
    }

    /// A side site for the via cylinder of `p` (`axis` in p's body) that switches the bend off
    /// where OpenSim switches the point off, when the side site `fixed` on p's own body would
    /// keep bending the path there: a site on the other side of `coordinate`'s joint, which turns
    /// with the joint, placed square to the straight path at the range's end, so that
    /// `wrap_circle`'s side test changes sign there. Checked across `coordinate`'s range and
    /// jointly with each coordinate that moves the path's bodies (`checks`): the candidate kept
    /// is nowhere worse than `fixed` and right at the most poses, if at more than `fixed`.
    /// Returns the body, the site's location in it, and the coordinate value where the bend
    /// switches off.
    fn switching_side(
        &self,
        (p, seg): (&PathPoint, usize),
        coordinate: &str,
        axis: Vec3,
        fixed: Vec3,
    ) -> Option<(String, Vec3, f64)> {
        let PointKind::Conditional { range, .. } = &p.kind else {
            return None;
        };
        let hosts = self.hosts(p, coordinate)?;
        let grid = self.grid((p, seg), coordinate)?;
        let active = |q: &BTreeMap<String, f64>| {
            let x = q.get(coordinate).copied().unwrap_or(0.0);
            range[0] <= x && x <= range[1]
        };
        let on_edge = |q: &BTreeMap<String, f64>| {
            let x = q.get(coordinate).copied().unwrap_or(0.0);
            range.iter().any(|r| (x - r).abs() < 1e-6)
        };
        // Poses where wrapping or not changes the length by less than this do not count.
        let matters: Vec<bool> = grid
            .iter()
            .map(|q| !on_edge(q) && self.detour((p, seg), q) > DETOUR_TOLERANCE)
            .collect();
        let fixed_wraps: Vec<Option<bool>> = grid
            .iter()
            .map(|q| self.wraps_at((p, seg), axis, (&p.body, fixed), q))
            .collect();
        let needed = (0..grid.len())
            .any(|i| matters[i] && fixed_wraps[i] == Some(true) && !active(&grid[i]));
        if !needed {
            return None;
        }
        let want: Vec<Option<bool>> = grid
            .iter()
            .zip(&fixed_wraps)
            .map(|(q, w)| w.map(|w| w && active(q)))
            .collect();
        let baseline = (0..grid.len())
            .filter(|&i| matters[i] && want[i].is_some() && fixed_wraps[i] != want[i])
            .count();
        let mut best: Option<(usize, String, Vec3, f64)> = None;
        let [lo, hi] = (self.range)(coordinate);
        let edges = range.iter().copied().filter(|&r| lo < r && r < hi);
        for edge in edges {
            let q = kinematics::coordinates_with(self.model, coordinate, edge);
            let poses = kinematics::body_poses(self.model, &q);
            let body = poses.get(&p.body)?;
            let centre = body.apply(p.location);
            let axis_w = frame::mat_vec(&body.rot, axis);
            let [a, b] = self.ends(seg, &q, &poses).map(across_axis(centre, axis_w));
            let square = frame::cross(axis_w, nearest(a, b));
            if frame::norm(square) < 1e-6 {
                continue;
            }
            let square = frame::scale(square, 1.0 / frame::norm(square));
            for &host in &hosts {
                let to_host = poses.get(host)?.inverse();
                for reach in [2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2] {
                    for sign in [1.0, -1.0] {
                        let at = frame::add(centre, frame::scale(square, sign * reach));
                        let local = to_host.apply(at);
                        // Never worse than `fixed`, and better at more poses than any other.
                        let mut misses = 0;
                        let agrees = (0..grid.len()).all(|i| {
                            let w = self.wraps_at((p, seg), axis, (host, local), &grid[i]);
                            let skip = !matters[i] || want[i].is_none();
                            misses += usize::from(!skip && w != want[i]);
                            w.is_some() && (skip || w == want[i] || w == fixed_wraps[i])
                        });
                        if agrees && misses < best.as_ref().map_or(baseline, |b| b.0) {
                            best = Some((misses, host.to_owned(), local, edge));
                        }
                    }
                }
            }
        }
        best.map(|(_, host, local, edge)| (host, local, edge))
    }
}

/// Positions relative to `centre`, across the unit `axis`: MuJoCo's 2D frame of a cylinder.
fn across_axis(centre: Vec3, axis: Vec3) -> impl Fn(Vec3) -> Vec3 {
    move |x| {
        let v = frame::sub(x, centre);
        frame::sub(v, frame::scale(axis, frame::dot(v, axis)))
    }
}

/// The point of segment `a`-`b` nearest the origin.
fn nearest(a: Vec3, b: Vec3) -> Vec3 {
    frame::add(
        a,
        frame::scale(frame::sub(b, a), frame::nearest_to_origin(a, b)),
    )
}

/// Below this detour (m) over a via point, whether MuJoCo bends the path there is immaterial.
const DETOUR_TOLERANCE: f64 = 2e-5;

/// Radius of the cylinder of a one-sided via point (m): small enough that the path passes
/// within it of the point, large enough for MuJoCo's wrapping to stay well conditioned.
pub(super) const VIA_RADIUS: f64 = 5e-4;

/// A one-sided via point standing for conditional point `p`, whose neighbours on the path lie
/// at `prev` and `next` (ground frame, default pose): a cylinder of [`VIA_RADIUS`] at the point
/// along `coordinate`'s hinge axis, with a side site 2 mm from it on the bend's outer side.
/// MuJoCo then bends the path over the point when the straight path would pass on the inner
/// side, and leaves it straight otherwise: the point acts while it bends the path, which is
/// where OpenSim's range puts it when that range follows the geometry.
///
/// The side site's direction: MuJoCo wraps when the point of the straight segment nearest the
/// axis lies opposite the side site (`wrap_circle`). Once the joint turns the segment past
/// square to the nearer neighbour Q, that nearest point is Q itself, on the chord's side of the
/// point whichever way the segment turned; a side site straight out from the chord would wrap
/// the path back over the point there. Outward but square to the point-Q line, tilted 3 deg
/// towards Q, it wraps only while the nearest point is inside the segment and on the inner side.
/// Where OpenSim's range ends while the point still bends the path, the side site moves across
/// the joint (`Vias::switching_side`). An error saying why when the coordinate has no hinge of
/// its own, the point lies on the chord, or the via point would depart from OpenSim's path more
/// than no via point (`Vias::mismatch`).
fn via_cylinder(
    vias: &Vias,
    poses: &BTreeMap<String, Transform>,
    (p, seg): (&PathPoint, usize),
    base: &str,
    coordinate: &str,
    [prev, next]: [Vec3; 2],
    extras: &mut BTreeMap<String, BodyExtras>,
) -> Result<Via, String> {
    const ON_CHORD: &str =
        "it lies on its neighbours' chord mid-way through its range, where it bends nothing";
    let none = || ON_CHORD.to_owned();
    let model = vias.model;
    let (_, axis_w) = hinge_axis_world(model, vias.mj, poses, coordinate).ok_or_else(none)?;
    let body = poses.get(&p.body).ok_or_else(none)?;
    let at = body.apply(p.location);
    // The bend's outward direction, across the hinge axis.
    let chord = frame::sub(next, prev);
    let t = frame::dot(frame::sub(at, prev), chord) / frame::dot(chord, chord).max(1e-18);
    let off = frame::sub(at, frame::add(prev, frame::scale(chord, t)));
    let off = frame::sub(off, frame::scale(axis_w, frame::dot(off, axis_w)));
    if frame::norm(off) < 1e-4 {
        return Err(none());
    }
    let across = |v: Vec3| frame::sub(v, frame::scale(axis_w, frame::dot(v, axis_w)));
    let unit = |v: Vec3| frame::scale(v, 1.0 / frame::norm(v).max(1e-18));
    let near = if frame::norm(frame::sub(prev, at)) <= frame::norm(frame::sub(next, at)) {
        prev
    } else {
        next
    };
    let e = unit(across(frame::sub(near, at)));
    let square = frame::sub(off, frame::scale(e, frame::dot(off, e)));
    if frame::norm(square) < 1e-6 {
        return Err(none());
    }
    let tilt = 3f64.to_radians();
    let out_w = frame::add(
        frame::scale(unit(square), tilt.cos()),
        frame::scale(e, tilt.sin()),
    );
    let to_body = body.inverse();
    let axis = frame::mat_vec(&to_body.rot, axis_w);
    let out = frame::mat_vec(&to_body.rot, out_w);
    let name = format!("{base}-via");
    let side = format!("{base}-via-side");
    let x = Transform {
        rot: z_along(axis),
        pos: p.location,
    };
    let ground = p.body == model.bodies[0].name;
    let x = if ground { y_up_to_z_up().then(&x) } else { x };
    let side_at = frame::add(p.location, frame::scale(out, 2e-3));
    let switch = vias.switching_side((p, seg), coordinate, axis, side_at);
    let (host, side_at, judged_at) = match &switch {
        Some((host, local, _)) => (host.clone(), *local, *local),
        None if ground => (p.body.clone(), y_up_to_z_up().apply(side_at), side_at),
        None => (p.body.clone(), side_at, side_at),
    };
    // A via point that bends the path where OpenSim's point is off, by more than leaving the
    // point out misses where it is on, is worse than none (the geometry of a scaled model can
    // put the straight path on the wrong side of it over most of the range).
    if let Some(grid) = vias.grid((p, seg), coordinate) {
        let with = vias.mismatch((p, seg), axis, Some((&host, judged_at)), &grid, coordinate);
        let without = vias.mismatch((p, seg), axis, None, &grid, coordinate);
        if without < with {
            return Err(format!(
                "as a one-sided via point it would bend the path where OpenSim's point is off \
                 ({:.1} mm RMS over the poses checked) more than leaving it out misses where it \
                 is on ({:.1} mm RMS)",
                1e3 * (with / grid.len() as f64).sqrt(),
                1e3 * (without / grid.len() as f64).sqrt()
            ));
        }
    }
    extras.entry(p.body.clone()).or_default().geoms.push(format!(
        "<geom name=\"{name}\" type=\"cylinder\" size=\"{} 0.01\"{} contype=\"0\" conaffinity=\"0\" group=\"4\" rgba=\".9 .6 .4 .3\"/>",
        num(VIA_RADIUS),
        pose_attrs(&x)
    ));
    extras.entry(host).or_default().geoms.push(format!(
        "<site name=\"{side}\" pos=\"{}\" group=\"4\"/>",
        nums(&side_at)
    ));
    Ok(Via {
        geom: name,
        side,
        switch: switch.map(|(host, _, at)| (host, at)),
    })
}

/// A one-sided via point as written: its cylinder geom, its side site, and when the side site
/// rides on another body to switch the bend off, that body and the coordinate value there.
struct Via {
    geom: String,
    side: String,
    switch: Option<(String, f64)>,
}

/// The rotation that takes z to the unit vector `axis`.
fn z_along(axis: Vec3) -> frame::Mat3 {
    let z = [0.0, 0.0, 1.0];
    let c = frame::cross(z, axis);
    if frame::norm(c) < 1e-12 {
        if axis[2] > 0.0 {
            frame::IDENTITY
        } else {
            frame::axis_angle([1.0, 0.0, 0.0], std::f64::consts::PI)
        }
    } else {
        frame::axis_angle(c, frame::dot(z, axis).clamp(-1.0, 1.0).acos())
    }
}
