//! One imitation environment: a MuJoCo model driven by muscle excitations along a reference
//! from `retarget`, observed and rewarded as MuscleMimic and HyFyDy-IL do (musclemimic.md).
//!
//! A step holds the policy's excitations (clamped to [0, 1]) over one reference frame, i.e.
//! 1 / fps seconds of MuJoCo steps. `rigid`: MuJoCo's own muscles, their activation dynamics
//! included. `elastic`: the model's actuation is off and each Millard muscle's tendon force acts
//! along the same tendon, -L_q' F, through `qfrc_applied`, its activation and fiber state
//! integrated over every MuJoCo step along the simulated path (as `solve::track`).
//!
//! Episodes start at a uniformly drawn reference frame, in the reference's state (reference
//! state initialisation), with zero activations; they end when the mean relative site
//! deviation, the pelvis distance or the pelvis orientation error passes its bound (1 m, 1 m,
//! 1 rad: MuscleMimic's training termination), when the physics goes non-finite or MuJoCo
//! resets it for instability (counted, never hidden), or, truncated, at the reference's end.

use std::sync::Arc;

use super::MirlError;
use super::elastic::ElasticState;
use super::reward::{Errors, RewardConfig};
use super::sites::{RelativeSite, SiteProbe, rotation_angle};
use crate::muscle::millard::Millard;
use crate::muscle::mujoco::RigidMuscle;
use crate::retarget::Reference;
use crate::sim::{Data, JointKind, Model};

/// What an environment does besides its reward.
#[derive(Debug, Clone)]
pub struct EnvOptions {
    pub reward: RewardConfig,
    /// Millard muscles (elastic tendons) instead of MuJoCo's rigid ones.
    pub elastic: bool,
    /// Frames ahead whose reference the observation carries as goals.
    pub goal_offsets: Vec<usize>,
    /// Termination bounds: mean relative site deviation (m), pelvis distance (m), pelvis
    /// orientation error (rad).
    pub max_site_deviation: f64,
    pub max_pelvis_distance: f64,
    pub max_pelvis_angle: f64,
}

impl EnvOptions {
    pub fn new(reward: RewardConfig) -> EnvOptions {
        EnvOptions {
            reward,
            elastic: false,
            goal_offsets: vec![1, 5],
            max_site_deviation: 1.0,
            max_pelvis_distance: 1.0,
            max_pelvis_angle: 1.0,
        }
    }
}

/// What the environments of one run share: the model, the reference and what is derived from
/// it once.
pub struct Shared {
    /// The model stepped (actuation off for `elastic`).
    pub model: Model,
    pub reference: Reference,
    pub options: EnvOptions,
    /// Muscle actuators, in the order of the action vector.
    pub muscles: Vec<usize>,
    act_index: Vec<Option<usize>>,
    outputs: Vec<usize>,
    /// Each muscle's peak isometric force (N), which scales its observed tension.
    fmax: Vec<f64>,
    millard: Option<Vec<Millard>>,
    probe: SiteProbe,
    /// Per reference frame: the relative sites, the pelvis site's position and orientation.
    ref_sites: Vec<Vec<RelativeSite>>,
    ref_pelvis: Vec<([f64; 3], [f64; 9])>,
    root_dofs: Vec<usize>,
    joint_dofs: Vec<usize>,
    /// qpos entries not observed (forward and lateral progression), and the rest.
    hidden_qpos: Vec<usize>,
    shown_qpos: Vec<usize>,
    /// Foot bodies whose contact forces are observed.
    pub feet: Vec<usize>,
    pub substeps: usize,
    pub obs_size: usize,
    weight: f64,
}

const FOOT_BODIES: [&str; 4] = ["calcn_l", "calcn_r", "toes_l", "toes_r"];

impl Shared {
    /// Prepares `reference` (on its own model) for imitation. `millard`: one muscle per muscle
    /// actuator, in actuator order, for `options.elastic`.
    pub fn new(
        reference: Reference,
        millard: Option<Vec<Millard>>,
        options: EnvOptions,
    ) -> Result<Arc<Shared>, MirlError> {
        let source = reference.model.clone();
        let label = source.label().to_owned();
        let idx = source.index();
        let muscles = idx.muscles();
        if muscles.is_empty() {
            return Err(MirlError::Invalid(format!("{label}: no muscle actuators")));
        }
        let frames = reference.qpos.len();
        if frames < 2 || reference.qvel.len() != frames {
            return Err(MirlError::Invalid(format!(
                "{label}: the reference needs at least two frames with qpos and qvel"
            )));
        }
        if let Some(bad) = reference.qpos.iter().position(|q| q.len() != source.nq()) {
            return Err(MirlError::Invalid(format!(
                "{label}: reference frame {bad} has {} coordinates, the model {}",
                reference.qpos[bad].len(),
                source.nq()
            )));
        }
        let millard = match (options.elastic, millard) {
            (false, _) => None,
            (true, Some(m)) if m.len() == muscles.len() => Some(m),
            (true, Some(m)) => {
                return Err(MirlError::Invalid(format!(
                    "{label}: {} Millard muscles for {} muscle actuators",
                    m.len(),
                    muscles.len()
                )));
            }
            (true, None) => {
                return Err(MirlError::Invalid(format!(
                    "{label}: `elastic` needs Millard muscles"
                )));
            }
        };
        // Whole MuJoCo steps per reference frame, no longer than the model's own timestep: the
        // simulation keeps time with the reference.
        let frame = 1.0 / reference.fps;
        let substeps = (frame / source.timestep() - 1e-9).ceil().max(1.0) as usize;
        let stepped = source.with_timestep(frame / substeps as f64);
        let model = if options.elastic {
            stepped.with_actuation_disabled()
        } else {
            stepped
        };
        let mut probe = SiteProbe::new(&model)
            .ok_or_else(|| MirlError::Invalid(format!("{label}: no `pelvis_mimic` site")))?;
        let nsites = probe.sites.len() - 1;
        let mut data = model.make_data();
        let mut ref_sites = Vec::with_capacity(frames);
        let mut ref_pelvis = Vec::with_capacity(frames);
        for f in 0..frames {
            data.set_kinematics(&reference.qpos[f], &reference.qvel[f])?;
            let mut s = vec![RelativeSite::default(); nsites];
            probe.measure(&data, &mut s);
            ref_sites.push(s);
            ref_pelvis.push((data.site_pos(probe.sites[0]), data.site_mat(probe.sites[0])));
        }
        let (mut root_dofs, mut joint_dofs, mut hidden_qpos) = (vec![], vec![], vec![]);
        // A fixed-base model (no root joint) has no progression to hide.
        let forward = crate::retarget::progression(&model).ok().map(|p| p.0);
        for j in &idx.joints {
            let dofs = j.dof_adr..j.dof_adr + j.kind.nv();
            if model.body_frame(j.body).parent == 0 {
                root_dofs.extend(dofs);
                if j.kind == JointKind::Free {
                    hidden_qpos.extend([j.qpos_adr, j.qpos_adr + 1]);
                }
            } else {
                joint_dofs.extend(dofs);
            }
        }
        if hidden_qpos.is_empty() {
            hidden_qpos.extend(forward);
        }
        let shown_qpos: Vec<usize> = (0..model.nq())
            .filter(|i| !hidden_qpos.contains(i))
            .collect();
        let feet: Vec<usize> = FOOT_BODIES.iter().filter_map(|b| idx.body(b)).collect();
        let goal = shown_qpos.len() + hidden_qpos.len() + 3 * nsites;
        let obs_size = shown_qpos.len()
            + model.nv()
            + 4 * muscles.len()
            + feet.len()
            + options.goal_offsets.len() * goal
            + 2;
        Ok(Arc::new(Shared {
            act_index: muscles.iter().map(|&a| idx.actuators[a].act).collect(),
            outputs: muscles.iter().map(|&a| idx.actuators[a].output).collect(),
            fmax: match &millard {
                Some(ms) => ms.iter().map(|m| m.params.max_isometric_force).collect(),
                None => muscles
                    .iter()
                    .map(|&a| {
                        source
                            .muscle_params(a)
                            .map(|p| RigidMuscle::new(p).max_isometric_force())
                            .unwrap_or(1.0)
                    })
                    .collect(),
            },
            weight: model.total_mass() * 9.81,
            model,
            reference,
            options,
            muscles,
            millard,
            probe,
            ref_sites,
            ref_pelvis,
            root_dofs,
            joint_dofs,
            hidden_qpos,
            shown_qpos,
            feet,
            substeps,
            obs_size,
        }))
    }

    pub fn frames(&self) -> usize {
        self.reference.qpos.len()
    }

    /// Where the muscles' block of the observation starts (after the shown qpos and qvel).
    pub fn muscle_offset(&self) -> usize {
        self.shown_qpos.len() + self.model.nv()
    }
}

/// How a step ended, and what it measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInfo {
    pub reward: f64,
    /// The episode ended on a termination bound or non-finite physics.
    pub terminated: bool,
    /// The physics went non-finite, or MuJoCo reset it for instability.
    pub non_finite: bool,
    /// The episode reached the reference's last frame.
    pub truncated: bool,
    /// Mean relative site position error (m) and RMS joint coordinate error (rad).
    pub site_error: f64,
    pub joint_rms: f64,
}

/// A small deterministic generator (SplitMix64): each environment draws its own episodes.
#[derive(Debug, Clone, Copy)]
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, n).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * n as f64) as usize % n.max(1)
    }
}

/// One environment; its buffers are made once, so `step` allocates nothing.
pub struct ImitationEnv {
    pub shared: Arc<Shared>,
    data: Data,
    probe: SiteProbe,
    sites: Vec<RelativeSite>,
    frame: usize,
    u: Vec<f64>,
    prev_u: Vec<f64>,
    ctrl: Vec<f64>,
    act: Vec<f64>,
    qerr: Vec<f64>,
    contacts: Vec<f64>,
    contributions: Vec<f64>,
    elastic: Option<ElasticState>,
    rng: SplitMix,
}

impl ImitationEnv {
    pub fn new(shared: Arc<Shared>, seed: u64) -> ImitationEnv {
        let m = &shared.model;
        let nm = shared.muscles.len();
        let elastic = shared.millard.as_ref().map(|_| ElasticState::new(nm, m));
        ImitationEnv {
            data: m.make_data(),
            probe: shared.probe.clone(),
            sites: vec![RelativeSite::default(); shared.probe.sites.len() - 1],
            frame: 0,
            u: vec![0.0; nm],
            prev_u: vec![0.0; nm],
            ctrl: vec![0.0; m.nu()],
            act: vec![0.0; m.act_len()],
            qerr: vec![0.0; m.nv()],
            contacts: vec![0.0; shared.feet.len()],
            contributions: vec![0.0; shared.options.reward.terms.len()],
            elastic,
            rng: SplitMix(seed),
            shared,
        }
    }

    /// The reference frame the state corresponds to.
    pub fn frame(&self) -> usize {
        self.frame
    }

    /// The last step's reward terms (weight times value), in `RewardKind::terms` order.
    pub fn contributions(&self) -> &[f64] {
        &self.contributions
    }

    pub fn data(&self) -> &Data {
        &self.data
    }

    /// The muscles' activations now, in action order (MuJoCo's activation states, or the
    /// Millard muscles' for `elastic`; a muscle without an activation state gives its
    /// excitation).
    pub fn activations(&self, out: &mut [f64]) {
        let shared = &self.shared;
        for (m, o) in out.iter_mut().enumerate() {
            *o = match &self.elastic {
                Some(e) => e.activation[m],
                None => shared.act_index[m]
                    .map(|i| self.data.act()[i])
                    .unwrap_or(self.u[m]),
            };
        }
    }

    /// Reference state initialisation at a uniformly drawn frame (not the last).
    pub fn reset(&mut self, obs: &mut [f64]) -> Result<(), MirlError> {
        let frame = self.rng.below(self.shared.frames() - 1);
        self.reset_at(frame, obs)
    }

    /// Starts an episode at reference frame `frame`, in the reference's state, with zero
    /// activations (elastic fibers in equilibrium with the path).
    pub fn reset_at(&mut self, frame: usize, obs: &mut [f64]) -> Result<(), MirlError> {
        let r = &self.shared.reference;
        self.data.reset();
        self.data.set_state(&r.qpos[frame], &r.qvel[frame])?;
        self.data.forward();
        self.frame = frame;
        self.u.fill(0.0);
        self.prev_u.fill(0.0);
        if let (Some(e), Some(ms)) = (self.elastic.as_mut(), self.shared.millard.as_ref()) {
            for (m, mu) in ms.iter().enumerate() {
                let o = self.shared.outputs[m];
                let (l, v) = (self.data.mtu_lengths()[o], self.data.mtu_velocities()[o]);
                let a = mu.min_activation;
                let eq = mu.equilibrium(a, l, v)?;
                (e.activation[m], e.fiber[m]) = (a, eq.fiber_length);
                e.tension[m] = eq.tendon_force;
            }
        }
        self.observe(obs);
        Ok(())
    }

    /// Puts the model in state (qpos, qvel) at the current frame, without touching the
    /// muscles' states (for perturbation studies and tests).
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), MirlError> {
        self.data.set_state(qpos, qvel)?;
        self.data.forward();
        Ok(())
    }

    /// One reference frame's worth of MuJoCo steps under `action` (excitations, clamped to
    /// [0, 1]); writes the next observation. A non-finite action is an error.
    pub fn step(&mut self, action: &[f64], obs: &mut [f64]) -> Result<StepInfo, MirlError> {
        let nm = self.shared.muscles.len();
        if action.len() != nm {
            return Err(MirlError::Invalid(format!(
                "action has {} values, the model {} muscles",
                action.len(),
                nm
            )));
        }
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(MirlError::Invalid(format!(
                "action value {i} ({}) is not finite",
                self.shared.model.index().actuators[self.shared.muscles[i]].name
            )));
        }
        std::mem::swap(&mut self.u, &mut self.prev_u);
        for (u, a) in self.u.iter_mut().zip(action) {
            *u = a.clamp(0.0, 1.0);
        }
        let shared = Arc::clone(&self.shared);
        let mut non_finite = false;
        match (self.elastic.as_mut(), shared.millard.as_ref()) {
            (Some(e), Some(ms)) => {
                for _ in 0..shared.substeps {
                    if !e.substep(&mut self.data, ms, &shared.outputs, &self.u)? {
                        non_finite = true;
                        break;
                    }
                }
            }
            _ => {
                for (m, &a) in shared.muscles.iter().enumerate() {
                    self.ctrl[a] = self.u[m];
                }
                self.data.set_ctrl(&self.ctrl)?;
                for _ in 0..shared.substeps {
                    self.data.step();
                }
            }
        }
        non_finite |= self.data.instability_resets() > 0
            || !self
                .data
                .qpos()
                .iter()
                .chain(self.data.qvel())
                .all(|x| x.is_finite());
        self.frame += 1;
        if non_finite {
            obs.fill(0.0);
            return Ok(StepInfo {
                terminated: true,
                non_finite: true,
                ..StepInfo::default()
            });
        }
        // mj_step leaves the derived quantities (contact and actuator forces) at the state it
        // integrated from, and kinematics alone makes the new state's contacts without their
        // forces: a forward pass at the new state observes what the state is.
        self.data.forward();
        let mut info = self.evaluate();
        let o = &shared.options;
        let (p, r) = (
            self.data.site_pos(shared.probe.sites[0]),
            self.data.site_mat(shared.probe.sites[0]),
        );
        let (rp, rr) = shared.ref_pelvis[self.frame];
        let distance = dist(p, rp);
        info.terminated = info.site_error > o.max_site_deviation
            || distance > o.max_pelvis_distance
            || rotation_angle(&r, &rr) > o.max_pelvis_angle;
        info.truncated = !info.terminated && self.frame + 1 >= shared.frames();
        self.observe(obs);
        // Contact forces can go non-finite a step before the state does.
        if !info.reward.is_finite() || obs.iter().any(|x| !x.is_finite()) {
            obs.fill(0.0);
            return Ok(StepInfo {
                terminated: true,
                non_finite: true,
                ..StepInfo::default()
            });
        }
        Ok(info)
    }

    /// The reward of the current state against the current frame's reference, with the
    /// current and previous excitations; also fills `contributions`.
    pub fn evaluate(&mut self) -> StepInfo {
        let shared = &self.shared;
        let f = self.frame;
        let r = &shared.reference;
        let model = &shared.model;
        model.differentiate_pos(&mut self.qerr, 1.0, &r.qpos[f], self.data.qpos());
        let mean = |s: f64, n: usize| if n == 0 { 0.0 } else { s / n as f64 };
        let sq = |dofs: &[usize], v: &dyn Fn(usize) -> f64| {
            dofs.iter().map(|&d| v(d) * v(d)).sum::<f64>()
        };
        let qerr = &self.qerr;
        let qvel = self.data.qvel();
        let joint_pos_sum = sq(&shared.joint_dofs, &|d| qerr[d]);
        let joint_vel_sum = sq(&shared.joint_dofs, &|d| qvel[d] - r.qvel[f][d]);
        let root_coord = sq(&shared.root_dofs, &|d| qerr[d]);
        let root_vel = sq(&shared.root_dofs, &|d| qvel[d] - r.qvel[f][d]);
        self.probe.measure(&self.data, &mut self.sites);
        let refs = &shared.ref_sites[f];
        let ns = self.sites.len();
        let (mut pos, mut pos_abs, mut rot, mut ang, mut lin) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (s, t) in self.sites.iter().zip(refs) {
            let d2 = dist2(s.pos, t.pos);
            pos += d2;
            pos_abs += d2.sqrt();
            let angle = rotation_angle(&s.rot, &t.rot);
            rot += angle * angle;
            ang += dist2(s.ang_vel, t.ang_vel);
            lin += dist2(s.lin_vel, t.lin_vel);
        }
        let nm = self.u.len();
        let effort = self.u.iter().map(|u| u * u).sum::<f64>() / nm as f64;
        let delta_effort = self
            .u
            .iter()
            .zip(&self.prev_u)
            .map(|(u, p)| (u - p) * (u - p))
            .sum::<f64>()
            / nm as f64;
        let pelvis = self.data.site_pos(shared.probe.sites[0]);
        let errors = Errors {
            joint_pos_sum,
            joint_pos_mean: mean(joint_pos_sum, shared.joint_dofs.len()),
            joint_vel_sum,
            joint_vel_mean: mean(joint_vel_sum, shared.joint_dofs.len()),
            root_pos_sq: dist2(pelvis, shared.ref_pelvis[f].0),
            root_coord_mean: mean(root_coord, shared.root_dofs.len()),
            root_vel_mean: mean(root_vel, shared.root_dofs.len()),
            site_pos_mean: mean(pos, ns),
            site_rot_mean: mean(rot, ns),
            site_ang_vel_mean: mean(ang, ns),
            site_lin_vel_mean: mean(lin, ns),
            effort,
            delta_effort,
        };
        let reward = shared
            .options
            .reward
            .evaluate(&errors, &mut self.contributions);
        StepInfo {
            reward,
            site_error: mean(pos_abs, ns),
            joint_rms: errors.joint_pos_mean.sqrt(),
            ..StepInfo::default()
        }
    }

    /// The observation (layout in docs/mirl.md): shown qpos, qvel, per muscle its MTU length
    /// (m), velocity (m/s), tension (pulling positive, in peak isometric forces) and
    /// activation, the feet's contact forces (body weights), the goals, the phase.
    fn observe(&mut self, obs: &mut [f64]) {
        let shared = &self.shared;
        assert_eq!(obs.len(), shared.obs_size, "observation buffer size");
        let mut k = 0;
        let mut put = |v: f64| {
            obs[k] = v;
            k += 1;
        };
        let (q, v) = (self.data.qpos(), self.data.qvel());
        shared.shown_qpos.iter().for_each(|&i| put(q[i]));
        v.iter().for_each(|&x| put(x));
        let (lengths, speeds) = (self.data.mtu_lengths(), self.data.mtu_velocities());
        self.act.copy_from_slice(self.data.act());
        for (m, &a) in shared.muscles.iter().enumerate() {
            let o = shared.outputs[m];
            put(lengths[o]);
            put(speeds[o]);
            let fmax = shared.fmax[m].abs().max(1e-9);
            match &self.elastic {
                Some(e) => {
                    put(e.tension[m] / fmax);
                    put(e.activation[m]);
                }
                None => {
                    put(-self.data.actuator_force()[a] / fmax);
                    put(shared.act_index[m]
                        .map(|i| self.act[i])
                        .unwrap_or(self.u[m]));
                }
            }
        }
        self.data.contact_force_on(&shared.feet, &mut self.contacts);
        self.contacts.iter().for_each(|&c| put(c / shared.weight));
        let r = &shared.reference;
        let last = shared.frames() - 1;
        for &offset in &shared.options.goal_offsets {
            let g = (self.frame + offset).min(last);
            shared.shown_qpos.iter().for_each(|&i| put(r.qpos[g][i]));
            shared
                .hidden_qpos
                .iter()
                .for_each(|&i| put(r.qpos[g][i] - q[i]));
            for s in &shared.ref_sites[g] {
                s.pos.iter().for_each(|&x| put(x));
            }
        }
        let cycle = r.cycle_frames.max(1);
        let phase = std::f64::consts::TAU * (self.frame % cycle) as f64 / cycle as f64;
        put(phase.sin());
        put(phase.cos());
        debug_assert_eq!(k, shared.obs_size);
    }
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]) * (a[i] - b[i])).sum()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    dist2(a, b).sqrt()
}
