//! Tracking (`track`): a computed-muscle-control loop (Thelen & Anderson 2006, as OpenSim's
//! CMC tool, without its look-ahead) that drives a forward MuJoCo simulation along the
//! reference. At every MuJoCo step (the model's timestep; the reference is interpolated between
//! its frames) the desired accelerations are the reference's plus PD feedback on the simulated
//! state,
//!
//!   qacc* = qacc_ref + kp (q_ref - q) + kv (qdot_ref - qdot)   (q_ref - q by mj_differentiatePos),
//!
//! with the coupled joints' accelerations replaced by what their couplings imply. Inverse
//! dynamics is `mj_inverse` at the simulated state, so the ground reaction is what MuJoCo's soft
//! contacts give for those accelerations; the root's accelerations are first moved to trade
//! root residual against root tracking (`frame::Redundancy::root`). The frame's redundancy QP
//! (the same as kinematic replay's, without contact variables) then gives the activations and
//! the reserve and residual forces; the excitation that reaches those activations in one step
//! drives the step, and the reserves and residuals act as generalised forces (`qfrc_applied`),
//! as CMC's reserve and residual actuators.
//!
//! `rigid`: MuJoCo's muscles, their activation dynamics integrated by MuJoCo. `elastic`: the
//! model's actuation is switched off and each Millard muscle's tendon force acts along the same
//! tendon, -L_q' F, through `qfrc_applied`, its activation and fiber state integrated over every
//! step along the simulated path. A model whose root falls below `fall_fraction` of the
//! reference's root height, whose state stops being finite, or that MuJoCo resets for
//! instability is stopped; the report says how many seconds it completed.

use nalgebra::DMatrix;

use super::SolveError;
use super::fiber::{Fibers, equilibrium_fiber};
use super::frame::{FrameInput, Redundancy};
use super::loads::MeasuredLoads;
use super::problem::{ElasticMuscles, InverseOptions, InverseResult, Pipeline, step_excitation};
use crate::muscle::millard::{MuscleState, Tolerance, drive::Sampled};
use crate::retarget::Reference;
use crate::sim::JointKind;

/// Feedback gains and the fall criterion.
#[derive(Debug, Clone, Copy)]
pub struct TrackOptions {
    /// Position gain (1/s^2) and velocity gain (1/s): CMC's defaults, critically damped.
    pub kp: f64,
    pub kv: f64,
    /// The model has fallen when its root height is below this fraction of the reference's.
    pub fall_fraction: f64,
    /// Price of a root acceleration away from the PD one, per kg of model mass: the root
    /// accelerations minimise |root residual|^2 + (price m)^2 |change|^2 (see `frame`).
    pub root_price: f64,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions {
            kp: 100.0,
            kv: 20.0,
            fall_fraction: 0.6,
            root_price: 1.0,
        }
    }
}

/// What the forward simulation did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrackReport {
    /// Simulated seconds completed, and whether the model fell (or went non-finite) first.
    pub completed_s: f64,
    pub fell: bool,
    /// Simulated qpos at each completed frame.
    #[serde(skip)]
    pub qpos: Vec<Vec<f64>>,
    /// RMS over completed frames of the joint coordinates' tracking error (rad for hinges, m
    /// for the few non-root slides), and of the root's position error (m).
    pub joint_rms: f64,
    pub root_position_rms_m: f64,
    /// The joint coordinate tracked worst, with its RMS error (rad, or m for a slide).
    pub worst_joint: Option<(String, f64)>,
}

/// Runs the tracking loop over the whole reference (or until the model falls).
pub fn track(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
    track: &TrackOptions,
) -> Result<InverseResult, SolveError> {
    track_with_loads(reference, pipeline, elastic, options, track, None)
}

/// [`track`] with measured external loads: as OpenSim's CMC, the simulation has no contact;
/// the loads act on it as applied forces at every step, and inverse dynamics subtracts them.
pub fn track_with_loads(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
    track: &TrackOptions,
    loads: Option<&MeasuredLoads>,
) -> Result<InverseResult, SolveError> {
    let started = std::time::Instant::now();
    let model = &reference.model;
    if pipeline == Pipeline::OpenSimSo {
        return Err(SolveError::Invalid(
            "the opensim-so pipeline is static optimization, frame by frame: it has no \
             activation or tendon dynamics to drive a forward simulation (use --mode inverse)"
                .into(),
        ));
    }
    let mut red = Redundancy::new(model, reference.fps, pipeline, elastic, options)?;
    red.simulated_ground = loads.is_none();
    // MuJoCo integrates its muscles' activations by forward Euler over the step; the elastic
    // pipeline's Millard states are integrated to tolerance, i.e. exactly.
    red.exact_activation = pipeline == Pipeline::Elastic;
    red.loads = loads;
    let (nm, dt) = (red.muscles.len(), red.dt);
    let index = model.index();
    // Whole MuJoCo steps per frame, no longer than the model's timestep, so the simulation
    // keeps time with the reference (a rounded count of the model's own steps drifts by up to
    // half a step per frame).
    let substeps = (dt / model.timestep() - 1e-9).ceil().max(1.0) as usize;
    let h = dt / substeps as f64;
    // The simulation runs on its own mjData; the QP's inverse dynamics on a scratch one.
    // MuJoCo's muscles act on the step their control is applied in (`actearly`): the QP plans
    // each step's force from the activation it reaches, and a force one step late is a
    // mismatch that a light segment (the swinging foot) turns into degrees of error.
    let sim_model = match pipeline {
        Pipeline::Elastic => model.with_timestep(h).with_actuation_disabled(),
        _ => model.with_timestep(h).with_early_activation(),
    };
    let sim_model = match loads {
        Some(_) => sim_model.with_contacts_disabled(),
        None => sim_model,
    };
    let mut sim = sim_model.make_data();
    let mut scratch = model.make_data();
    // The fall criterion compares the root body's world height (z up) with the reference's.
    let root_body = index
        .joints
        .iter()
        .find(|j| model.body_frame(j.body).parent == 0)
        .map(|j| j.body)
        .ok_or_else(|| SolveError::Invalid(format!("{}: no root joint", model.label())))?;
    let nv = model.nv();
    let couplings = model.joint_couplings();
    let root_dofs: Vec<usize> = index
        .joints
        .iter()
        .filter(|j| model.body_frame(j.body).parent == 0)
        .flat_map(|j| j.dof_adr..j.dof_adr + j.kind.nv())
        .collect();
    if loads.is_none() {
        red.root = Some((root_dofs, track.root_price * model.total_mass()));
    }
    let millard = elastic.map(|e| &e.0);
    let act_tau: Vec<[f64; 2]> = match (pipeline, millard) {
        (Pipeline::Elastic, Some(ms)) => ms
            .iter()
            .map(|m| {
                [
                    m.params.activation_time_constant,
                    m.params.deactivation_time_constant,
                ]
            })
            .collect(),
        _ => red.tau.clone(),
    };

    let mut out = InverseResult::empty(pipeline, &red);
    let mut report = TrackReport {
        completed_s: 0.0,
        fell: false,
        qpos: Vec::new(),
        joint_rms: 0.0,
        root_position_rms_m: 0.0,
        worst_joint: None,
    };
    let mut per_joint = vec![0.0; index.joints.len()];
    sim.set_kinematics(&reference.qpos[0], &reference.qvel[0])?;
    // Activation and fiber states; set from the first step's solution.
    let mut act: Vec<f64> = Vec::new();
    let mut fibers: Vec<f64> = Vec::new();
    let mut lq = DMatrix::zeros(0, 0);
    let (mut joint_sq, mut joint_n, mut root_sq) = (0.0, 0usize, 0.0);
    let frames = reference.qpos.len();
    sim.forward();
    let mut grf = sim.contact_normal_force().1;
    // Control runs at every MuJoCo step (a frame's 10 ms is longer than the stance foot's
    // contact dynamics, and held controls over it go unstable); results are kept per frame.
    red.dt = h;
    let steps = (frames - 1) * substeps + 1;
    for k in 0..steps {
        let (f, into) = (k / substeps, (k % substeps) as f64 * h);
        let at_frame = k % substeps == 0;
        let (q, v) = (sim.qpos().to_vec(), sim.qvel().to_vec());
        if at_frame {
            let finite = q.iter().chain(&v).all(|x| x.is_finite());
            scratch.set_pose(&reference.qpos[f])?;
            let reference_height = scratch.body_pos(root_body)[2];
            if !finite || sim.body_pos(root_body)[2] < track.fall_fraction * reference_height {
                report.fell = true;
                break;
            }
        }
        // The reference between frames: constant jerk in the accelerations, positions and
        // velocities integrated from the frame's.
        let (q_ref, v_ref, a_ref) = {
            let (v0, a0) = (&reference.qvel[f], &reference.qacc[f]);
            let a1 = &reference.qacc[(f + 1).min(frames - 1)];
            let s = into / dt;
            let a: Vec<f64> = (0..nv).map(|i| a0[i] + s * (a1[i] - a0[i])).collect();
            let vel: Vec<f64> = (0..nv).map(|i| v0[i] + into * a0[i]).collect();
            let mid: Vec<f64> = (0..nv).map(|i| v0[i] + 0.5 * into * a0[i]).collect();
            (sim.integrate_pos(&reference.qpos[f], &mid, into)?, vel, a)
        };
        let err = sim.differentiate_pos(&q, &q_ref)?;
        let mut acc: Vec<f64> = (0..nv)
            .map(|i| a_ref[i] + track.kp * err[i] + track.kv * (v_ref[i] - v[i]))
            .collect();
        couple_accelerations(model, &couplings, &q, &v, &mut acc);
        if at_frame {
            let (j, n, r) = frame_tracking_error(model, &err);
            (joint_sq, joint_n, root_sq) = (joint_sq + j, joint_n + n, root_sq + r);
            for (sq, j) in per_joint.iter_mut().zip(&index.joints) {
                if matches!(j.kind, JointKind::Hinge | JointKind::Slide)
                    && model.body_frame(j.body).parent != 0
                {
                    *sq += err[j.dof_adr] * err[j.dof_adr];
                }
            }
        }
        let prev = (k > 0).then_some(&act[..]);
        let state = if k > 0 && pipeline == Pipeline::Elastic {
            Fibers::Now(&fibers)
        } else {
            Fibers::Equilibrium
        };
        let frame = FrameInput {
            q: &q,
            v: &v,
            acc: &acc,
            time: reference.start + f as f64 * dt + into,
        };
        let s = red.solve(&mut scratch, frame, prev, state)?;
        if k == 0 {
            act = s.activations.clone();
            if let (Pipeline::Elastic, Some(ms)) = (pipeline, millard) {
                fibers = (0..nm)
                    .map(|m| equilibrium_fiber(&ms[m], &red.stiff[m], act[m], s.lengths[m]))
                    .collect::<Result<_, _>>()?;
            } else {
                let mut a = sim.act().to_vec();
                for (m, &id) in red.muscles.iter().enumerate() {
                    if let Some(i) = index.actuators[id].act {
                        a[i] = act[m];
                    }
                }
                sim.set_act(&a)?;
            }
        }
        if !s.converged && out.failures.last() != Some(&f) {
            out.failures.push(f);
        }
        if s.reserve > options.reserve_report && out.needs_reserves.last() != Some(&f) {
            out.needs_reserves.push(f);
        }
        let u: Vec<f64> = (0..nm)
            .map(|m| {
                step_excitation(
                    red.exact_activation,
                    act[m],
                    s.activations[m],
                    h,
                    act_tau[m],
                )
            })
            .collect();
        // Reserves and residuals act on the independent coordinates, as CMC's reserve and
        // residual actuators.
        let mut reserve = vec![0.0; nv];
        for (i, &dof) in red.independent.iter().enumerate() {
            reserve[dof] = s.residual[i];
        }
        if at_frame {
            out.activations.push(act.clone());
            out.excitations.push(u.clone());
            out.forces.push(s.forces.clone());
            // The measured loads' vertical force, or MuJoCo's own reaction from the contacts
            // of the last step.
            out.vertical_grf
                .push(if loads.is_some() { s.vertical_grf } else { grf });
            out.residuals.push(s.residual);
            out.demand.push(s.demand);
            out.net.push(s.net);
            report.qpos.push(q);
            report.completed_s = f as f64 * dt;
        }
        if k + 1 == steps {
            break;
        }
        // The step's applied forces: reserves, and for `elastic` the tendon forces of the
        // fiber states along the tendons.
        let applied = match (pipeline, millard) {
            (Pipeline::Elastic, Some(_)) => {
                // Lengths and moments are current: `forward` before the loop, `kinematics`
                // after each step.
                sim.length_jacobian(&mut lq);
                let mut qfrc = reserve;
                for m in 0..nm {
                    // The tension the QP planned for the step's end (its line is the fiber's
                    // tension one step ahead), as `actearly` for MuJoCo's muscles: the state's
                    // own tension now would lag the plan by a step.
                    let tension = s.forces[m];
                    let row = lq.row(index.actuators[red.muscles[m]].output);
                    for (x, g) in qfrc.iter_mut().zip(row.iter()) {
                        *x -= g * tension;
                    }
                }
                qfrc
            }
            _ => {
                let mut ctrl = vec![0.0; model.nu()];
                for (m, &id) in red.muscles.iter().enumerate() {
                    ctrl[id] = u[m];
                }
                sim.set_ctrl(&ctrl)?;
                reserve
            }
        };
        let mut applied = applied;
        if let Some(loads) = loads {
            // The plates' loads at the simulated pose, as CMC applies them.
            let t = reference.start + f as f64 * dt + into;
            sim.kinematics();
            loads.add_generalised(&mut sim, t, &mut applied)?;
        }
        sim.set_qfrc_applied(&applied)?;
        sim.step();
        grf = sim.contact_normal_force().1;
        if sim.instability_resets() > 0 {
            // MuJoCo reset the state after a non-finite or huge acceleration.
            report.fell = true;
            break;
        }
        // The muscle states after the step.
        match (pipeline, millard) {
            (Pipeline::Elastic, Some(ms)) => {
                // The fiber states follow the path the step took.
                sim.kinematics();
                for m in 0..nm {
                    let o = index.actuators[red.muscles[m]].output;
                    let next = (sim.mtu_lengths()[o], sim.mtu_velocities()[o]);
                    let drive = Sampled {
                        t0: 0.0,
                        dt: h,
                        mtu_length: vec![s.lengths[m].0, next.0],
                        mtu_speed: vec![s.lengths[m].1, next.1],
                        excitation: vec![u[m], u[m]],
                    };
                    let mut st = MuscleState::new(0.0, act[m], fibers[m]);
                    ms[m].integrate_to(&mut st, h, &drive, &Tolerance::default())?;
                    let [a, l] = st.at(h);
                    (act[m], fibers[m]) = (a.clamp(ms[m].min_activation, 1.0), l);
                }
            }
            _ => {
                for (m, &id) in red.muscles.iter().enumerate() {
                    if let Some(i) = index.actuators[id].act {
                        act[m] = sim.act()[i];
                    }
                }
            }
        }
    }
    let n = report.qpos.len().max(1) as f64;
    report.joint_rms = (joint_sq / joint_n.max(1) as f64).sqrt();
    report.root_position_rms_m = (root_sq / n).sqrt();
    report.worst_joint = per_joint
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .filter(|(_, sq)| **sq > 0.0)
        .map(|(i, &sq)| (index.joints[i].name.clone(), (sq / n).sqrt()));
    if !report.fell {
        report.completed_s = frames as f64 * dt;
    }
    out.equilibrium_fallbacks = red.fallbacks;
    out.seconds = started.elapsed().as_secs_f64();
    out.track = Some(report);
    Ok(out)
}

/// One frame's squared tracking errors from `err` (simulated to reference, `mj_differentiatePos`):
/// summed over the hinges and non-root slides, their count, and the root's position error.
pub fn frame_tracking_error(model: &crate::sim::Model, err: &[f64]) -> (f64, usize, f64) {
    let (mut joint_sq, mut joint_n, mut root_sq) = (0.0, 0usize, 0.0);
    for j in &model.index().joints {
        let root = model.body_frame(j.body).parent == 0;
        let e = err[j.dof_adr];
        match j.kind {
            JointKind::Free => {
                root_sq += err[j.dof_adr..j.dof_adr + 3]
                    .iter()
                    .map(|x| x * x)
                    .sum::<f64>()
            }
            JointKind::Slide if root => root_sq += e * e,
            JointKind::Slide | JointKind::Hinge => {
                joint_sq += e * e;
                joint_n += 1;
            }
            JointKind::Ball => {}
        }
    }
    (joint_sq, joint_n, root_sq)
}

/// Replaces the accelerations of coupled joints by what their couplings imply at the simulated
/// state: y = p(x) gives y'' = p'(x) x'' + p''(x) x'^2. Feedback on a dependent coordinate of
/// its own would fight the equality constraint, whose soft-constraint force inverse dynamics
/// then asks the reserves to cancel; the constraint's own stabilisation corrects its drift.
fn couple_accelerations(
    model: &crate::sim::Model,
    couplings: &[crate::sim::JointCoupling],
    q: &[f64],
    v: &[f64],
    acc: &mut [f64],
) {
    let joints = &model.index().joints;
    let q0 = model.qpos0();
    // `couplings` come drivers first (Model::joint_couplings), so a chain is followed.
    for c in couplings {
        let dep = joints[c.dependent].dof_adr;
        acc[dep] = match c.driver {
            None => 0.0,
            Some(d) => {
                let (jd, p) = (&joints[d], &c.polycoef);
                let x = q[jd.qpos_adr] - q0[jd.qpos_adr];
                let slope = p[1] + x * (2.0 * p[2] + x * (3.0 * p[3] + x * 4.0 * p[4]));
                let curvature = 2.0 * p[2] + x * (6.0 * p[3] + x * 12.0 * p[4]);
                let (xd, xdd) = (v[jd.dof_adr], acc[jd.dof_adr]);
                slope * xdd + curvature * xd * xd
            }
        };
    }
}
