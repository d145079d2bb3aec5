//! Kinematic replay: inverse dynamics and the muscle-redundancy QP frame by frame.

use rayon::prelude::*;

use super::SolveError;
use super::frame::{Fiber, Fibers, Redundancy, equilibrium_fiber, excitation, step_fiber};
use crate::muscle::millard::Millard;
use crate::retarget::Reference;

/// Which musculotendon model turns activation into force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pipeline {
    /// MuJoCo's muscle (rigid tendon).
    Rigid,
    /// Millard 2012 with an elastic tendon.
    Elastic,
}

impl Pipeline {
    pub fn name(self) -> &'static str {
        match self {
            Pipeline::Rigid => "rigid",
            Pipeline::Elastic => "elastic",
        }
    }
}

/// The Millard muscles for the elastic pipeline, in the model's muscle order.
pub struct ElasticMuscles(pub Vec<Millard>);

/// Weights and thresholds.
#[derive(Debug, Clone, Copy)]
pub struct InverseOptions {
    /// Weight of squared reserve torque on joint rows ((N m)^-2).
    pub reserve_weight: f64,
    /// Weight of squared residual force/torque on the root's rows.
    pub residual_weight: f64,
    /// A foot point lower than this (m) can carry ground reaction.
    pub contact_height: f64,
    /// Regularisation of squared normal and tangential contact force (N^-2).
    pub normal_force_weight: f64,
    pub tangential_force_weight: f64,
    /// A frame whose largest reserve exceeds this (N m) is reported as needing reserves.
    pub reserve_report: f64,
    /// Weight of (a - a_previous)^2 against a^2: damps the frame-to-frame chatter that the
    /// elastic tendon's one-frame-ahead force control would otherwise show. Same for both
    /// pipelines, so they stay comparable.
    pub activation_smoothness: f64,
}

impl Default for InverseOptions {
    fn default() -> Self {
        InverseOptions {
            reserve_weight: 1e3,
            residual_weight: 1e3,
            contact_height: 0.03,
            normal_force_weight: 1e-9,
            tangential_force_weight: 1e-7,
            reserve_report: 1.0,
            activation_smoothness: 1.0,
        }
    }
}

/// Activations and what it took to get them.
#[derive(Debug, Clone)]
pub struct InverseResult {
    pub pipeline: Pipeline,
    pub muscles: Vec<String>,
    /// frames x muscles
    pub activations: Vec<Vec<f64>>,
    /// Excitations that activation dynamics turn into `activations` (frames x muscles).
    pub excitations: Vec<Vec<f64>>,
    /// Names of the rows: independent DoFs by joint (and component).
    pub rows: Vec<String>,
    /// Whether a row belongs to the root.
    pub root_rows: Vec<bool>,
    /// frames x rows: T' tau - what muscles and ground supplied.
    pub residuals: Vec<Vec<f64>>,
    /// Total vertical ground reaction per frame (N).
    pub vertical_grf: Vec<f64>,
    /// Frames where the QP did not converge.
    pub failures: Vec<usize>,
    /// Elastic equilibria without a solution, evaluated with a rigid tendon instead.
    pub equilibrium_fallbacks: usize,
    /// Frames whose largest joint reserve exceeds the report threshold.
    pub needs_reserves: Vec<usize>,
    pub seconds: f64,
    /// For `track`: what the forward simulation did (None for kinematic replay).
    pub track: Option<super::track::TrackReport>,
}

impl InverseResult {
    /// No frames yet, with the muscles and rows of `red`.
    pub(crate) fn empty(pipeline: Pipeline, red: &Redundancy<'_>) -> InverseResult {
        InverseResult {
            pipeline,
            muscles: red.names.clone(),
            activations: Vec::new(),
            excitations: Vec::new(),
            rows: red.rows.clone(),
            root_rows: red.root_rows.clone(),
            residuals: Vec::new(),
            vertical_grf: Vec::new(),
            failures: Vec::new(),
            equilibrium_fallbacks: 0,
            needs_reserves: Vec::new(),
            seconds: 0.0,
            track: None,
        }
    }
}

/// How far (in activation) from its tangent's point an elastic muscle's state is advanced by
/// the tangent instead of a fresh integration: the width of the secant it replaced.
const ADVANCE_REACH: f64 = 0.02;

/// Solves every frame of `reference` with `pipeline`.
pub fn inverse(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
) -> Result<InverseResult, SolveError> {
    let started = std::time::Instant::now();
    let model = &reference.model;
    let mut red = Redundancy::new(model, reference.fps, pipeline, elastic, options)?;
    let (nm, dt) = (red.muscles.len(), red.dt);
    let mut d = model.make_data();
    let mut out = InverseResult::empty(pipeline, &red);
    let mut prev: Option<Vec<f64>> = None;
    // Elastic fiber lengths at the previous frame, and that frame's MTU lengths and speeds.
    let mut state: Option<Vec<Fiber>> = None;
    let mut prev_lengths: Vec<(f64, f64)> = Vec::new();
    for f in 0..reference.qpos.len() {
        let fibers = match &state {
            Some(st) => Fibers::Previous(st, &prev_lengths),
            None => Fibers::Equilibrium,
        };
        let frame = (
            &reference.qpos[f][..],
            &reference.qvel[f][..],
            &reference.qacc[f][..],
        );
        let s = red.solve(&mut d, frame, prev.as_deref(), fibers)?;
        if !s.converged {
            out.failures.push(f);
        }
        if s.reserve > options.reserve_report {
            out.needs_reserves.push(f);
        }
        out.vertical_grf.push(s.vertical_grf);
        out.residuals.push(s.residual);
        let a = s.activations;
        out.excitations.push(match &prev {
            Some(p) => (0..nm)
                .map(|m| excitation(p[m], a[m], dt, red.tau[m]))
                .collect(),
            None => a.clone(),
        });
        if pipeline == Pipeline::Elastic {
            let ms = &elastic.expect("checked by Redundancy::new").0;
            // Each muscle's state advances on its own, in parallel.
            let next: Vec<Fiber> = (0..nm)
                .into_par_iter()
                .map(|m| match &state {
                    Some(st) => {
                        let act = a[m].max(ms[m].min_activation);
                        // The last pass's tangent, to first order, where the solution is
                        // near its point (the force the QP assumed, then, to first order);
                        // otherwise a fresh integration.
                        match s.tangents[m].and_then(|t| t.advance(act, ADVANCE_REACH)) {
                            Some(fiber) => Ok(fiber),
                            None => {
                                step_fiber(&ms[m], st[m], prev_lengths[m], s.lengths[m], dt, act)
                                    .map(|r| r.0)
                            }
                        }
                    }
                    None => equilibrium_fiber(&ms[m], &red.stiff[m], a[m], s.lengths[m])
                        .map(|length| Fiber { length, step: dt }),
                })
                .collect::<Result<_, _>>()?;
            state = Some(next);
            prev_lengths = s.lengths;
        }
        out.activations.push(a.clone());
        prev = Some(a);
    }
    out.equilibrium_fallbacks = red.fallbacks;
    out.seconds = started.elapsed().as_secs_f64();
    Ok(out)
}
