//! Kinematic replay: inverse dynamics and the muscle-redundancy QP frame by frame, with the
//! ground reaction solved for (walks) or measured (recorded trials' external loads).

use rayon::prelude::*;

use super::SolveError;
use super::fiber::{Fiber, Fibers, equilibrium_fiber, step_fiber};
use super::frame::{FrameInput, FrameSolution, Redundancy, held_dofs};
use super::loads::MeasuredLoads;
use super::problem::{ElasticMuscles, InverseOptions, InverseResult, Pipeline, step_excitation};
use super::qp::BoxQp;
use crate::retarget::Reference;

/// How far (in activation) from its tangent's point an elastic muscle's state is advanced by
/// the tangent instead of a fresh integration: the width of the secant it replaced.
const ADVANCE_REACH: f64 = 0.02;

impl InverseResult {
    /// No frames yet, with the muscles and rows of `red`.
    pub(crate) fn empty(pipeline: Pipeline, red: &Redundancy<'_>) -> InverseResult {
        InverseResult {
            pipeline,
            muscles: red.names.clone(),
            activations: Vec::new(),
            excitations: Vec::new(),
            forces: Vec::new(),
            rows: red.rows.clone(),
            root_rows: red.root_rows.clone(),
            row_translational: red.translational.clone(),
            residuals: Vec::new(),
            demand: Vec::new(),
            net: Vec::new(),
            vertical_grf: Vec::new(),
            ground: Vec::new(),
            failures: Vec::new(),
            equilibrium_fallbacks: 0,
            needs_reserves: Vec::new(),
            seconds: 0.0,
            trajectory: None,
            track: None,
        }
    }

    /// Appends frame `f`'s solution, with the excitations that reach it from `prev`.
    fn push(
        &mut self,
        f: usize,
        s: &FrameSolution,
        prev: Option<&[f64]>,
        red: &Redundancy<'_>,
        options: &InverseOptions,
    ) {
        if !s.converged {
            self.failures.push(f);
        }
        if s.reserve > options.reserve_report {
            self.needs_reserves.push(f);
        }
        self.vertical_grf.push(s.vertical_grf);
        self.residuals.push(s.residual.clone());
        self.demand.push(s.demand.clone());
        self.net.push(s.net.clone());
        self.ground.push(s.ground.clone());
        let a = &s.activations;
        self.excitations.push(match prev {
            Some(p) => (0..a.len())
                .map(|m| step_excitation(red.exact_activation, p[m], a[m], red.dt, red.tau[m]))
                .collect(),
            None => a.clone(),
        });
        self.forces.push(s.forces.clone());
        self.activations.push(a.clone());
    }
}

/// Solves every frame of `reference` with `pipeline`, the ground reaction solved for.
pub fn inverse(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
) -> Result<InverseResult, SolveError> {
    inverse_with_loads(reference, pipeline, elastic, options, None)
}

/// Solves every frame of `reference` with `pipeline`; with `loads`, the measured external
/// loads stand in for the ground reaction (read at the reference's own times).
pub fn inverse_with_loads(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
    loads: Option<&MeasuredLoads>,
) -> Result<InverseResult, SolveError> {
    // A recorded trial's coordinates that its IK never moves are held (see `solve_frames`).
    let hold_still = loads.is_some();
    solve_frames(
        reference, pipeline, elastic, options, loads, hold_still, false,
    )
    .map(|r| r.0)
}

/// Solves every frame of a walked `reference` with the ground reaction that carries it
/// (`retarget::carry`, which follows the data set's reaction where it has one) applied as
/// external loads: the muscles balance the walk's own reaction, not one the QP places where
/// they have least to do. Every row keeps its balance, as with a solved ground.
pub fn inverse_carried(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
) -> Result<InverseResult, SolveError> {
    let loads = MeasuredLoads::carried(reference)?;
    solve_frames(
        reference,
        pipeline,
        elastic,
        options,
        Some(&loads),
        false,
        false,
    )
    .map(|r| r.0)
}

/// [`inverse`], with every QP it solved, frame by frame (the instances of the QP bench).
pub fn inverse_qps(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
) -> Result<(InverseResult, Vec<BoxQp>), SolveError> {
    solve_frames(reference, pipeline, elastic, options, None, false, true)
}

fn solve_frames(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
    loads: Option<&MeasuredLoads>,
    hold_still: bool,
    record: bool,
) -> Result<(InverseResult, Vec<BoxQp>), SolveError> {
    let started = std::time::Instant::now();
    let model = &reference.model;
    let mut red = Redundancy::new(model, reference.fps, pipeline, elastic, options)?;
    red.loads = loads;
    red.recorded = record.then(Vec::new);
    // In a recorded trial a coordinate the IK never moves is held by its joint, as OpenSim leaves
    // a locked coordinate out of its constraints (a walk's ground reaction is the QP's own, and
    // keeps every row; see docs/method.md).
    if hold_still {
        red.hold(&held_dofs(model, &reference.qpos));
    }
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
        let frame = FrameInput {
            q: &reference.qpos[f],
            v: &reference.qvel[f],
            acc: &reference.qacc[f],
            time: reference.start + f as f64 * dt,
        };
        let s = red.solve(&mut d, frame, prev.as_deref(), fibers)?;
        out.push(f, &s, prev.as_deref(), &red, options);
        if pipeline == Pipeline::Elastic {
            let ms = &elastic.expect("checked by Redundancy::new").0;
            let a = &s.activations;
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
        prev = Some(out.activations[f].clone());
    }
    out.equilibrium_fallbacks = red.fallbacks;
    out.seconds = started.elapsed().as_secs_f64();
    Ok((out, red.recorded.take().unwrap_or_default()))
}
