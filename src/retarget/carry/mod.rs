//! A walk the ground can carry. The joint angles of a walked stride are kept; the root's
//! vertical and fore-aft translation over the periodic cycle are chosen, together with a ground
//! reaction at the feet, so that the reaction produces the motion: the root rows of inverse
//! dynamics (Newton-Euler on the whole body) balance, with
//! - normal forces that never pull (so no centre-of-mass acceleration below -g),
//! - each contact force inside its friction pyramid,
//! - forces only at foot points near the lowest one, so the centre of pressure lies under the
//!   feet in contact, and
//! - no foot point more than [`CarryOptions::tolerance`] into the ground.
//!
//! A root translation changes neither the mass matrix, the bias forces, nor the contact points
//! relative to the body, so every row is affine in the offsets' second differences (the central
//! differences the benchmark differentiates with) and in the contact forces: one convex QP over
//! the cycle, solved by Clarabel ([`qp`]). Penalised targets: the lowest foot point on the ground,
//! small root residuals, and, where the data set has one, each leg's ground reaction on the data
//! set's (the ipsilateral curve, and itself half a cycle later for the other leg). The data's
//! vertical reaction is scaled so that both legs average one body weight and the fore-aft one
//! shifted to average zero, as a periodic walk requires (Falisse 2019's averages 0.92).

mod qp;

use crate::io::gaitdata::{Band, GRF_FORE_AFT, GRF_VERTICAL, SpeedBin};
use crate::sim::{JointKind, Model};

use super::RetargetError;
use super::ground::{self, FootForce, FootGeom};

pub const G: f64 = 9.81;

/// What the walk must satisfy, and how hard each target pulls.
#[derive(Debug, Clone, Copy)]
pub struct CarryOptions {
    /// Largest penetration of a foot point (m); also the scale of the foot-height target.
    pub tolerance: f64,
    /// A foot point at most this far (m) above the frame's lowest may carry force.
    pub contact_band: f64,
    /// Coefficient of friction (MuJoCo's default sliding friction); the QP uses the inscribed
    /// pyramid, mu / sqrt 2 per tangent.
    pub friction: f64,
    /// Scale of the ground-reaction target (body weights): a deviation this large costs as much
    /// as the lowest foot point `tolerance` off the ground.
    pub grf_scale: f64,
    /// Scale of the root residuals (body weights; N m per body weight and metre for moments).
    pub residual_scale: f64,
    /// Scale of the fore-aft offset (m) in its small regularisation (the offsets' mean is free).
    pub fore_aft_scale: f64,
}

impl Default for CarryOptions {
    fn default() -> CarryOptions {
        CarryOptions {
            tolerance: 0.002,
            contact_band: ground::CONTACT_BAND,
            friction: 1.0,
            grf_scale: 0.3,
            residual_scale: 0.002,
            fore_aft_scale: 0.05,
        }
    }
}

/// How the chosen walk stands against the targets.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct CarryReport {
    /// Largest penetration and float of the lowest foot point (m).
    pub penetration_m: f64,
    pub float_m: f64,
    /// Lowest vertical centre-of-mass acceleration (m/s^2; -g is free fall).
    pub min_com_acceleration: f64,
    /// RMS over frames of the root residual force (N) and moment (N m) the QP left.
    pub residual_force_rms_n: f64,
    pub residual_moment_rms_nm: f64,
    /// RMS over frames of each leg's reaction against the data set's (body weights), where it
    /// has one: vertical, fore-aft.
    pub grf_rmse_bw: Option<(f64, f64)>,
    /// Largest fore-aft offset of the root from steady progression (m).
    pub fore_aft_offset_m: f64,
    /// Where the data set loads a leg (vertical reaction over [`LOADED_BW`]) whose foot the
    /// angles hold above the contact band, so that no force there can follow the data: the
    /// number of such frames (of either leg) and the foot's largest height over the lowest
    /// foot point (m). This is the kinematics' disagreement with the data set's kinetics
    /// (mean angles that land the leading heel late), which no choice of root path removes.
    pub loaded_foot_off_ground: Option<(usize, f64)>,
}

/// A leg's vertical reaction (body weights) over which the data set has that foot loaded.
pub const LOADED_BW: f64 = 0.1;

/// One foot point that may carry force at one frame.
#[derive(Debug, Clone)]
pub struct ContactPoint {
    /// 0 right, 1 left.
    pub side: usize,
    /// The foot geom (index in [`ground::foot_geoms`]), its body, and the point in the body's
    /// frame (m).
    pub foot: usize,
    pub body: usize,
    pub local: [f64; 3],
    /// Generalised force on each root row per newton of world force along x, y, z.
    pub columns: Vec<[f64; 3]>,
}

/// The per-frame inputs of [`carry`], on the root's rows.
#[derive(Debug, Clone)]
pub struct CarryProblem {
    pub label: String,
    /// Seconds between frames.
    pub h: f64,
    /// Body weight (N).
    pub weight: f64,
    /// Whether each root row is a force (else a moment).
    pub translational: Vec<bool>,
    /// Which root rows are the up and the forward translations.
    pub up_row: usize,
    pub forward_row: usize,
    /// What inverse dynamics asks of the root rows at the nominal stride, per frame.
    pub demand: Vec<Vec<f64>>,
    /// Per frame and root row: its change per unit second difference of the (up, forward)
    /// offsets (m/s^2).
    pub response: Vec<Vec<[f64; 2]>>,
    /// World height of the lowest foot point per frame (m).
    pub lowest_foot: Vec<f64>,
    /// Per frame, each foot's (right, left) lowest point over the frame's lowest (m).
    pub foot_height: Vec<[f64; 2]>,
    /// A foot point at most this far over the lowest carries force (m).
    pub contact_band: f64,
    pub contacts: Vec<Vec<ContactPoint>>,
    /// Per frame and leg (right, left): the data set's (vertical, along-forward) reaction in
    /// body weights.
    pub target: Option<Vec<[[f64; 2]; 2]>>,
}

/// A carried stride: per frame, the root's (up, forward) offsets and the ground reaction at
/// the feet; and how it stands against the targets.
#[derive(Debug, Clone)]
pub struct Carried {
    pub offsets: Vec<[f64; 2]>,
    pub forces: Vec<Vec<FootForce>>,
    pub report: CarryReport,
}

/// Offsets (up, forward) per frame that let the ground carry the stride, with the ground
/// reaction that carries it and the report.
pub fn carry(p: &CarryProblem, options: &CarryOptions) -> Result<Carried, RetargetError> {
    let m = p.lowest_foot.len();
    if m < 3 || p.demand.len() != m || p.response.len() != m || p.contacts.len() != m {
        return Err(RetargetError::Data(format!(
            "{}: a carried walk needs at least 3 frames, with root forces and contacts for each",
            p.label
        )));
    }
    let solution = qp::solve(p, options).ok_or_else(|| {
        RetargetError::Data(format!(
            "{}: no root trajectory and ground reaction carry this walk (the QP is infeasible)",
            p.label
        ))
    })?;
    let report = qp::report(p, &solution);
    let forces = p
        .contacts
        .iter()
        .zip(&solution.forces)
        .map(|(points, forces)| {
            points
                .iter()
                .zip(forces)
                .map(|(c, &force)| FootForce {
                    foot: c.foot,
                    body: c.body,
                    point: c.local,
                    force,
                })
                .collect()
        })
        .collect();
    Ok(Carried {
        offsets: solution.offsets,
        forces,
        report,
    })
}

/// Each leg's data-set reaction at each of `frames` cycle points (body weights, both legs' vertical
/// averaging 1 and fore-aft 0): [right, left] of (vertical, anterior); None without one.
pub fn grf_target(bin: &SpeedBin, frames: usize) -> Option<Vec<[[f64; 2]; 2]>> {
    let (vertical, fore_aft) = (bin.grf.get(GRF_VERTICAL)?, bin.grf.get(GRF_FORE_AFT)?);
    let at = |band: &Band, k: usize, shift: f64| {
        periodic_at(band, 100.0 * k as f64 / frames as f64 + shift)
    };
    let total = |band: &Band| (0..frames).map(|k| at(band, k, 0.0)).sum::<f64>() * 2.0;
    let mean_v = total(vertical) / frames as f64;
    let mean_f = total(fore_aft) / frames as f64;
    if mean_v.is_nan() || mean_v <= 0.0 {
        return None;
    }
    Some(
        (0..frames)
            .map(|k| {
                [0.0, 50.0].map(|s| {
                    [
                        at(vertical, k, s) / mean_v,
                        at(fore_aft, k, s) - 0.5 * mean_f,
                    ]
                })
            })
            .collect(),
    )
}

/// Linear interpolation of a cycle waveform at `pct` (wrapped into 0..100).
fn periodic_at(band: &Band, pct: f64) -> f64 {
    let p = pct.rem_euclid(100.0);
    let x = &band.pct_gait;
    let i = x.partition_point(|&v| v <= p).clamp(1, x.len() - 1);
    let (x0, x1) = (x[i - 1], x[i]);
    let t = if x1 > x0 { (p - x0) / (x1 - x0) } else { 0.0 };
    band.mean[i - 1] + t * (band.mean[i] - band.mean[i - 1])
}

/// The qpos and dof addresses of the root's forward and up translations.
#[derive(Debug, Clone, Copy)]
pub struct RootAxes {
    pub forward_qpos: usize,
    pub forward_dof: usize,
    /// +1 or -1: which way along the forward coordinate is anterior.
    pub forward_sign: f64,
    pub up_qpos: usize,
    pub up_dof: usize,
}

/// The carry problem of the periodic `stride` (h seconds between frames) on `model`.
pub fn problem(
    model: &Model,
    stride: &[Vec<f64>],
    h: f64,
    axes: &RootAxes,
    bin: &SpeedBin,
    options: &CarryOptions,
) -> Result<CarryProblem, RetargetError> {
    let index = model.index();
    let root_joints: Vec<_> = index
        .joints
        .iter()
        .filter(|j| model.body_frame(j.body).parent == 0)
        .collect();
    let mut dofs = Vec::new();
    let mut translational = Vec::new();
    for j in &root_joints {
        for i in 0..j.kind.nv() {
            dofs.push(j.dof_adr + i);
            translational.push(match j.kind {
                JointKind::Free => i < 3,
                JointKind::Slide => true,
                _ => false,
            });
        }
    }
    let row = |dof: usize| {
        dofs.iter().position(|&d| d == dof).ok_or_else(|| {
            RetargetError::Data(format!(
                "{}: the root's translation is not a root joint's dof",
                model.label()
            ))
        })
    };
    let (up_row, forward_row) = (row(axes.up_dof)?, row(axes.forward_dof)?);
    let feet = ground::foot_geoms(model);
    let m = stride.len();
    let mut d = model.make_data();
    let nv = model.nv();
    let mut tau = vec![0.0; nv];
    let mut jac = vec![0.0; 3 * nv];
    let mut p = CarryProblem {
        label: model.label().to_owned(),
        h,
        weight: model.total_mass() * G,
        translational,
        up_row,
        forward_row,
        demand: Vec::with_capacity(m),
        response: Vec::with_capacity(m),
        lowest_foot: Vec::with_capacity(m),
        foot_height: Vec::with_capacity(m),
        contact_band: options.contact_band,
        contacts: Vec::with_capacity(m),
        target: grf_target(bin, m).map(|t| {
            t.iter()
                .map(|legs| legs.map(|[v, a]| [v, axes.forward_sign * a]))
                .collect()
        }),
    };
    for k in 0..m {
        let (v, mut a) = super::central(
            model,
            &stride[(k + m - 1) % m],
            &stride[k],
            &stride[(k + 1) % m],
            h,
        );
        d.inverse_unconstrained(&stride[k], &v, &a, &mut tau)?;
        let demand: Vec<f64> = dofs.iter().map(|&i| tau[i]).collect();
        // tau is affine in qacc: the response to a unit acceleration is exact.
        let mut response = vec![[0.0; 2]; dofs.len()];
        for (c, dof) in [axes.up_dof, axes.forward_dof].into_iter().enumerate() {
            a[dof] += 1.0;
            d.inverse_unconstrained(&stride[k], &v, &a, &mut tau)?;
            for (r, &i) in dofs.iter().enumerate() {
                response[r][c] = tau[i] - demand[r];
            }
            a[dof] -= 1.0;
        }
        d.set_pose(&stride[k])?;
        let points = foot_points(&d, &feet);
        let lowest = points.iter().map(|p| p.2[2]).fold(f64::INFINITY, f64::min);
        let contacts = points
            .iter()
            .enumerate()
            .filter(|(_, (_, _, x))| x[2] <= lowest + options.contact_band)
            .map(|(foot, &(side, body, x))| {
                d.point_jacobian(body, x, &mut jac);
                ContactPoint {
                    side,
                    foot,
                    body,
                    local: d.body_point(body, x),
                    columns: dofs
                        .iter()
                        .map(|&i| [0, 1, 2].map(|axis| jac[axis * nv + i]))
                        .collect(),
                }
            })
            .collect();
        p.demand.push(demand);
        p.response.push(response);
        p.lowest_foot.push(lowest);
        p.foot_height.push([0, 1].map(|side| {
            points
                .iter()
                .filter(|x| x.0 == side)
                .map(|x| x.2[2] - lowest)
                .fold(f64::INFINITY, f64::min)
        }));
        p.contacts.push(contacts);
    }
    Ok(p)
}

/// Each foot geom's lowest point (side, body, world point), as the per-frame solve places its
/// contacts: the geom's centre above its lowest point.
fn foot_points(d: &crate::sim::Data, feet: &[FootGeom]) -> Vec<(usize, usize, [f64; 3])> {
    feet.iter()
        .map(|f| {
            let low = ground::lowest_point(d, f.geom, &f.shape);
            let (pos, _) = d.geom_pose(f.geom);
            (f.side, f.body, [pos[0], pos[1], low])
        })
        .collect()
}

/// The vertical centre-of-mass acceleration (m/s^2) at each frame of `reference`, from inverse
/// dynamics' force on the root's up translation (m (a_z + g) for the whole body).
pub fn com_vertical_acceleration(reference: &super::Reference) -> Result<Vec<f64>, RetargetError> {
    let model = &reference.model;
    let up = super::dof_of(model, super::progression(model)?.2);
    let mass = model.total_mass();
    let mut d = model.make_data();
    let mut tau = vec![0.0; model.nv()];
    (0..reference.qpos.len())
        .map(|k| {
            d.inverse_unconstrained(
                &reference.qpos[k],
                &reference.qvel[k],
                &reference.qacc[k],
                &mut tau,
            )?;
            Ok(tau[up] / mass - G)
        })
        .collect()
}

/// The largest root residual (RMS, body weights) a carried walk may keep: beyond it no ground
/// reaction under the feet produces the motion, and the muscles would be scored on a walk that
/// external forces hold up.
pub const MAX_RESIDUAL_BW: f64 = 0.10;

/// Refuses a stride the ground cannot carry: a foot that never comes within the contact band of
/// the ground, or a root residual above [`MAX_RESIDUAL_BW`].
fn walkable(
    p: &CarryProblem,
    report: &CarryReport,
    options: &CarryOptions,
) -> Result<(), RetargetError> {
    for (side, name) in ["right", "left"].iter().enumerate() {
        if !p.contacts.iter().flatten().any(|c| c.side == side) {
            return Err(RetargetError::Data(format!(
                "{}: the {name} foot never comes within {:.0} mm of the ground, so these angles \
                 cannot be walked",
                p.label,
                1e3 * options.contact_band
            )));
        }
    }
    let residual = report.residual_force_rms_n / p.weight;
    if residual > MAX_RESIDUAL_BW {
        return Err(RetargetError::Data(format!(
            "{}: no ground reaction under the feet carries these angles (the root residual stays \
             at {:.0}% of body weight RMS, more than {:.0}%)",
            p.label,
            100.0 * residual,
            100.0 * MAX_RESIDUAL_BW
        )));
    }
    Ok(())
}

/// Makes the periodic `stride` (h seconds between frames) carriable: the offsets from [`carry`]
/// added in place; `bin`'s ground reaction the target where it has one.
pub fn carry_stride(
    model: &Model,
    stride: &mut [Vec<f64>],
    h: f64,
    axes: &RootAxes,
    bin: &SpeedBin,
    options: &CarryOptions,
) -> Result<Carried, RetargetError> {
    let p = problem(model, stride, h, axes, bin, options)?;
    let named = |e: RetargetError| RetargetError::Data(format!("speed bin `{}`: {e}", bin.name));
    let carried = carry(&p, options).map_err(named)?;
    walkable(&p, &carried.report, options).map_err(named)?;
    for (q, o) in stride.iter_mut().zip(&carried.offsets) {
        q[axes.up_qpos] += o[0];
        q[axes.forward_qpos] += o[1];
    }
    Ok(carried)
}
