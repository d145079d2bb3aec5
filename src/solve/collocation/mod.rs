//! The trajectory solve: both pipelines' muscle redundancy over the whole motion at once, by
//! direct collocation on IPOPT (see `problem` for the formulation, docs/method.md for why).
//!
//! A periodic reference (a walk) is solved over one cycle with the last interval closing onto
//! the first, and the cycle repeated; a recorded trial over all of its frames.

mod curves;
mod dynamics;
mod fixed;
mod nlp;
mod problem;

pub use curves::Curves;
pub use dynamics::rate_bounds;
pub use problem::{Node, Tendon, Trajectory};

use super::SolveError;
use nalgebra::{DMatrix, DVector};

use super::frame::{FrameData, FrameInput, Redundancy, held_dofs};
use super::ipopt::{self, Nlp, Value};
use super::loads::MeasuredLoads;
use super::problem::{ElasticMuscles, InverseOptions, InverseResult, Pipeline};
use super::qp::BoxQp;
use crate::retarget::Reference;

/// Which Hessian IPOPT uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Hessian {
    /// The exact Hessian of the Lagrangian (the default: far fewer iterations).
    #[serde(rename = "exact")]
    Exact,
    /// IPOPT's L-BFGS approximation (`hessian_approximation limited-memory`).
    #[serde(rename = "limited-memory")]
    LimitedMemory,
}

/// Settings of the trajectory solve.
#[derive(Debug, Clone, Copy)]
pub struct TrajectoryOptions {
    pub hessian: Hessian,
    /// IPOPT's `tol` (scaled optimality; 1e-3 is MocoInverse's default convergence tolerance) and
    /// `max_iter`.
    pub tolerance: f64,
    pub max_iterations: i32,
    /// Optimal force (N m) of each joint's reserve: a reserve T costs (T / F_opt)^2, as a
    /// muscle's squared activation does. 1 N m is MocoInverse's `ModOpAddReserves(1.0)` and
    /// OpenSim SO's reserve convention. The per-frame QP's much dearer reserves (F_opt 0.0316 N m)
    /// put multipliers of thousands on the balance rows whenever some reserve is unavoidable (a
    /// carried walk's lumbar row), which swamped the muscles' terms in IPOPT's convergence test:
    /// MM240-2D's carried Free walk took 480 iterations (195 s) to an acceptable point, against
    /// 81 (29 s) to an optimal one at 1 N m, with the same reserve RMS as the per-frame QP's.
    pub reserve_optimal_force: f64,
    /// The muscle class (curves and activation dynamics) the solve poses the muscles with:
    /// Millard2012 (the default, `muscle::millard`'s) or DeGrooteFregly2016 (MocoInverse's).
    pub curves: Curves,
}

impl Default for TrajectoryOptions {
    fn default() -> Self {
        TrajectoryOptions {
            hessian: Hessian::Exact,
            tolerance: 1e-3,
            max_iterations: 1000,
            reserve_optimal_force: 1.0,
            curves: Curves::Millard2012,
        }
    }
}

/// What the NLP was and what IPOPT did with it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrajectoryReport {
    pub status: String,
    pub solved: bool,
    pub iterations: usize,
    pub nodes: usize,
    pub periodic: bool,
    pub variables: usize,
    pub constraints: usize,
    pub jacobian_nonzeros: usize,
    pub hessian: Hessian,
    /// Wall time of IPOPT's solve, and of it in function evaluations (ours).
    pub seconds: f64,
    pub seconds_in_evaluations: f64,
    /// Largest constraint violation at the returned point (in each row's units), and that
    /// row in words (which muscle or joint row, which node).
    pub max_violation: f64,
    pub worst_row: String,
    /// The elastic pipeline starts from the rigid problem's solution: that solve's wall time
    /// (and that of a failed clamped attempt, `slack_clamp_failed`).
    pub warm_start_seconds: f64,
    /// Elastic muscles whose tendon must be slack somewhere in the motion: clamped at their
    /// minimum fiber length with no force at those nodes, or, where `slack_clamp_failed`,
    /// without force over the whole motion (see `fixed`).
    pub slack_muscles: Vec<String>,
    /// IPOPT's status on the clamped problem, where it failed and the solve was re-run with
    /// the slack muscles force-free over the whole motion.
    pub slack_clamp_failed: Option<String>,
}

/// The NLP with IPOPT's L-BFGS Hessian instead of the exact one.
struct LimitedMemory<'t, 'a>(&'t Trajectory<'a>);

impl Nlp for LimitedMemory<'_, '_> {
    fn variables(&self) -> usize {
        self.0.variables()
    }
    fn constraints(&self) -> usize {
        self.0.constraints()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        Nlp::bounds(self.0)
    }
    fn start(&self) -> Vec<f64> {
        Nlp::start(self.0)
    }
    fn objective(&self, x: &[f64]) -> f64 {
        Nlp::objective(self.0, x)
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        Nlp::gradient(self.0, x, g)
    }
    fn constraint_values(&self, x: &[f64], g: &mut [f64]) {
        self.0.constraint_values(x, g)
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        self.0.jacobian_structure()
    }
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) {
        self.0.jacobian_values(x, v)
    }
}

/// The least residual on the root's rows that any ground reaction leaves at a frame (what the
/// contacts cannot carry where a walk is not dynamically consistent): the per-frame QP over the
/// contact forces alone, with the residual and contact weights of the muscle QP. Its residual
/// then stands fixed in the NLP, whose contacts are free to meet the joint rows too.
fn root_residual(
    fd: &FrameData,
    root_rows: &[usize],
    options: &InverseOptions,
    weight: f64,
) -> Vec<f64> {
    let nc = fd.contact_columns.ncols() / 3;
    let demand = DVector::from_iterator(root_rows.len(), root_rows.iter().map(|&j| fd.demand[j]));
    if nc == 0 {
        return demand.iter().copied().collect();
    }
    let b = fd.contact_columns.select_rows(root_rows);
    let w2 = weight * weight;
    let qp = BoxQp {
        b,
        c: demand,
        w: DVector::from_element(root_rows.len(), options.residual_weight),
        d: DVector::from_fn(3 * nc, |i, _| {
            if i % 3 == 2 {
                options.normal_force_weight * w2
            } else {
                options.tangential_force_weight * w2
            }
        }),
        xbar: DVector::zeros(3 * nc),
        lower: DVector::from_fn(
            3 * nc,
            |i, _| if i % 3 == 2 { 0.0 } else { f64::NEG_INFINITY },
        ),
        upper: DVector::from_element(3 * nc, f64::INFINITY),
    };
    qp.solve(None).residual.iter().copied().collect()
}

fn frame_input(reference: &Reference, f: usize, dt: f64) -> FrameInput<'_> {
    FrameInput {
        q: &reference.qpos[f],
        v: &reference.qvel[f],
        acc: &reference.qacc[f],
        time: reference.start + f as f64 * dt,
    }
}

/// The NLP's nodes: the reference's last `count` frames (a periodic walk's settled cycle).
fn nodes(
    red: &mut Redundancy<'_>,
    reference: &Reference,
    count: usize,
    options: &InverseOptions,
) -> Result<Vec<Node>, SolveError> {
    let mut d = reference.model.make_data();
    let frames = reference.qpos.len();
    let (root, joint): (Vec<usize>, Vec<usize>) =
        (0..red.root_rows.len()).partition(|&j| red.root_rows[j]);
    let sparse = |mat: &DMatrix<f64>, rows: &[usize]| -> Vec<Vec<(usize, f64)>> {
        rows.iter()
            .map(|&j| {
                (0..mat.ncols())
                    .filter(|&c| mat[(j, c)].abs() > 1e-12)
                    .map(|c| (c, mat[(j, c)]))
                    .collect()
            })
            .collect()
    };
    let mut out = Vec::with_capacity(count);
    for f in frames - count..frames {
        let fd = red.frame_data(&mut d, &frame_input(reference, f, red.dt))?;
        let root_residual = root_residual(&fd, &root, options, red.weight);
        out.push(Node {
            demand: joint.iter().map(|&j| fd.demand[j]).collect(),
            arms: sparse(&fd.arms, &joint),
            contact_columns: sparse(&fd.contact_columns, &joint),
            root_contact_columns: sparse(&fd.contact_columns, &root),
            root_target: root
                .iter()
                .zip(&root_residual)
                .map(|(&j, r)| fd.demand[j] - r)
                .collect(),
            contacts: fd.contact_columns.ncols() / 3,
            root_residual,
            measured_vertical: fd.measured_vertical,
            inverse_dynamics: fd.demand.iter().copied().collect(),
            mtu_length: fd.lengths.iter().map(|l| l.0).collect(),
            mtu_velocity: fd.lengths.iter().map(|l| l.1).collect(),
            // MuJoCo's actuator force is negative when the muscle pulls.
            rigid_line: red
                .rigid
                .iter()
                .zip(&fd.lengths)
                .map(|(r, &(l, v))| (-r.gain(l, v), -r.bias(l)))
                .collect(),
            millard_line: vec![None; fd.lengths.len()],
        });
    }
    Ok(out)
}

/// Solves the `rigid` or `elastic` pipeline over the whole of `reference` (see the module doc).
/// `period`: the reference repeats every so many frames (a walk's cycle); `loads`: external
/// loads in place of the contact forces (a recorded trial's plates, without a period; or a
/// walk's carried reaction).
pub fn trajectory<'a>(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&'a ElasticMuscles>,
    options: &InverseOptions,
    loads: Option<&MeasuredLoads>,
    period: Option<usize>,
    settings: &TrajectoryOptions,
) -> Result<InverseResult, SolveError> {
    let started = std::time::Instant::now();
    let model = &reference.model;
    if pipeline == Pipeline::OpenSimSo {
        return Err(SolveError::Invalid(
            "the opensim-so pipeline is static optimization, solved frame by frame".into(),
        ));
    }
    let frames = reference.qpos.len();
    let periodic = period.is_some_and(|p| p >= 3 && frames.is_multiple_of(p));
    let count = if periodic {
        period.unwrap_or(frames)
    } else {
        frames
    };
    if count < 2 {
        return Err(SolveError::Invalid(format!(
            "{}: a trajectory solve needs at least two frames (one collocation interval), the \
             reference has {frames}",
            model.label()
        )));
    }
    let mut red = Redundancy::new(model, reference.fps, pipeline, elastic, options)?;
    red.loads = loads;
    // A recorded trial's coordinates that its IK never moves are held, as in `inverse`.
    if loads.is_some() && period.is_none() {
        red.hold(&held_dofs(model, &reference.qpos));
    }
    let nodes = nodes(&mut red, reference, count, options)?;
    let tendon = match (pipeline, elastic) {
        (Pipeline::Elastic, Some(e)) => Tendon::Elastic(&e.0),
        _ => Tendon::Rigid,
    };
    let activation_bounds: Vec<(f64, f64)> = match &tendon {
        Tendon::Elastic(ms) => ms.iter().map(|m| (m.min_activation, 1.0)).collect(),
        Tendon::Rigid => vec![(0.0, 1.0); red.muscles.len()],
    };
    // A joint row that no muscle and no contact acts on anywhere in the motion (a trunk joint
    // of a model without trunk muscles) has its reserve fixed by its balance; priced, that
    // constant would swamp the muscles' terms in IPOPT's scaling and convergence test.
    let acted_on = |j: usize| {
        nodes
            .iter()
            .any(|n| !n.arms[j].is_empty() || !n.contact_columns[j].is_empty())
    };
    let row_weight: Vec<f64> = (0..red.root_rows.iter().filter(|&&root| !root).count())
        .map(|j| {
            if acted_on(j) {
                settings.reserve_optimal_force.powi(-2)
            } else {
                0.0
            }
        })
        .collect();
    let root_rows = red.root_rows.iter().filter(|&&root| root).count();
    let w2 = red.weight * red.weight;
    let build = |nodes: Vec<Node>, tendon: Tendon<'a>| {
        Trajectory::new(
            nodes,
            red.dt,
            periodic,
            tendon,
            settings.curves,
            red.tau.clone(),
            activation_bounds.clone(),
            row_weight.clone(),
            root_rows,
            [
                options.tangential_force_weight * w2,
                options.normal_force_weight * w2,
            ],
        )
    };
    let Solved {
        problem,
        solution,
        warm_start_seconds,
        slack_muscles,
        slack_clamp_failed,
    } = solve_nodes(nodes, tendon, &build, settings)?;
    let worst = max_violation(&problem, &solution.x);
    let report = TrajectoryReport {
        status: solution.status.name().to_owned(),
        solved: solution.status.solved(),
        iterations: solution.iterations,
        nodes: count,
        periodic,
        variables: problem.variables(),
        constraints: problem.constraints(),
        jacobian_nonzeros: problem.jacobian_structure().len(),
        hessian: settings.hessian,
        seconds: solution.seconds,
        seconds_in_evaluations: solution.seconds_in_callbacks,
        max_violation: worst.0,
        worst_row: if worst.0 > 0.0 {
            problem.describe_row(worst.1, &red.names)
        } else {
            String::new()
        },
        warm_start_seconds,
        slack_muscles,
        slack_clamp_failed,
    };
    let mut out = InverseResult::empty(pipeline, &red);
    fill(&mut out, &problem, &solution.x, frames, options, &red);
    if !report.solved {
        out.failures = (0..frames).collect();
    }
    out.trajectory = Some(report);
    out.seconds = started.elapsed().as_secs_f64();
    Ok(out)
}

/// A posed problem and what IPOPT did with it.
struct Solved<'a> {
    problem: Trajectory<'a>,
    solution: ipopt::Solution,
    warm_start_seconds: f64,
    slack_muscles: Vec<String>,
    slack_clamp_failed: Option<String>,
}

/// Solves the problem of `nodes`. The elastic pipeline starts from the rigid problem's solution
/// (see `start_from`), its slack muscles clamped at their slack nodes, and is re-run with them
/// force-free over the motion where IPOPT fails with the clamps (see `fixed`).
fn solve_nodes<'a>(
    nodes: Vec<Node>,
    tendon: Tendon<'a>,
    build: &dyn Fn(Vec<Node>, Tendon<'a>) -> Trajectory<'a>,
    settings: &TrajectoryOptions,
) -> Result<Solved<'a>, SolveError> {
    let Tendon::Elastic(ms) = tendon else {
        let problem = build(nodes, Tendon::Rigid);
        let solution = run_ipopt(&problem, settings)?;
        return Ok(Solved {
            problem,
            solution,
            warm_start_seconds: 0.0,
            slack_muscles: Vec::new(),
            slack_clamp_failed: None,
        });
    };
    let rigid = build(nodes.clone(), Tendon::Rigid);
    let first = run_ipopt(&rigid, settings)?;
    let attempt = |slack: fixed::Slack| {
        let mut nodes = nodes.clone();
        let names = fixed::set_lines(ms, settings.curves, &mut nodes, slack);
        let mut problem = build(nodes, Tendon::Elastic(ms));
        problem.start_from(&rigid, &first.x);
        run_ipopt(&problem, settings).map(|s| (names, problem, s))
    };
    let (slack_muscles, problem, solution) = attempt(fixed::Slack::AtNodes)?;
    if solution.status.solved() || slack_muscles.is_empty() {
        return Ok(Solved {
            problem,
            solution,
            warm_start_seconds: first.seconds,
            slack_muscles,
            slack_clamp_failed: None,
        });
    }
    let (_, problem, retry) = attempt(fixed::Slack::WholeMotion)?;
    Ok(Solved {
        problem,
        warm_start_seconds: first.seconds + solution.seconds,
        slack_clamp_failed: Some(solution.status.name().to_owned()),
        solution: retry,
        slack_muscles,
    })
}

fn run_ipopt(
    problem: &Trajectory<'_>,
    settings: &TrajectoryOptions,
) -> Result<ipopt::Solution, SolveError> {
    let options = [
        ("tol", Value::Num(settings.tolerance)),
        // Constraint violation in each row's own units (N m, or normalised force): tight.
        ("constr_viol_tol", Value::Num(1e-6)),
        ("acceptable_tol", Value::Num(10.0 * settings.tolerance)),
        ("max_iter", Value::Int(settings.max_iterations)),
        ("mu_strategy", Value::Str("adaptive")),
        // IPOPT's quick test for an infeasible problem: the clamped slack muscles can make one
        // (see `fixed`), and the fallback should not wait for it. On MM240-2D's Free walk the
        // clamped attempt is declared locally infeasible after 221 iterations instead of 736;
        // the solves that converge take the same iterations to the same point.
        ("expect_infeasible_problem", Value::Str("yes")),
    ];
    match settings.hessian {
        Hessian::Exact => ipopt::solve(problem, &options),
        Hessian::LimitedMemory => ipopt::solve(&LimitedMemory(problem), &options),
    }
    .map_err(SolveError::Invalid)
}

/// The largest violation of a constraint's bounds at `x`, and its row.
fn max_violation(problem: &Trajectory<'_>, x: &[f64]) -> (f64, usize) {
    let mut g = vec![0.0; problem.constraints()];
    problem.constraint_values(x, &mut g);
    let (_, _, lo, hi) = Nlp::bounds(problem);
    g.iter()
        .zip(lo.iter().zip(&hi))
        .map(|(v, (l, h))| (l - v).max(v - h).max(0.0))
        .enumerate()
        .fold(
            (0.0, 0),
            |worst, (row, v)| {
                if v > worst.0 { (v, row) } else { worst }
            },
        )
}

/// The solution frame by frame, a periodic cycle repeated.
fn fill(
    out: &mut InverseResult,
    problem: &Trajectory<'_>,
    x: &[f64],
    frames: usize,
    options: &InverseOptions,
    red: &Redundancy<'_>,
) {
    let root_rows = &red.root_rows;
    let nm = problem.muscles;
    let count = problem.nodes.len();
    for f in 0..frames {
        let k = f % count;
        let lay = problem.layout(k);
        let node = &problem.nodes[k];
        out.activations.push(x[lay.a..lay.a + nm].to_vec());
        out.excitations.push(
            (0..nm)
                .map(|m| {
                    let a_min = problem.activation_bounds[m].0;
                    let (a, rate) = (x[lay.a + m], problem.rate(x, k, m).value);
                    problem.curves.excitation(a, rate, problem.tau[m], a_min)
                })
                .collect(),
        );
        let (mut reserves, mut roots) = (
            x[lay.r..lay.r + problem.rows].iter(),
            node.root_residual.iter(),
        );
        let residual: Vec<f64> = root_rows
            .iter()
            .map(|&root| *if root { roots.next() } else { reserves.next() }.expect("row"))
            .collect();
        let reserve = x[lay.r..lay.r + problem.rows]
            .iter()
            .fold(0.0_f64, |a, r| a.max(r.abs()));
        if reserve > options.reserve_report {
            out.needs_reserves.push(f);
        }
        out.demand.push(node.inverse_dynamics.clone());
        if node.measured_vertical.is_some() {
            // Under applied loads, inverse dynamics less the loads is the net joint moments
            // (with contact variables the NLP's reaction would have to come off too: left out).
            out.net.push(node.inverse_dynamics.clone());
        }
        out.residuals.push(residual);
        out.forces.push(problem.tensions(x, k));
        let vertical = node.measured_vertical.unwrap_or_else(|| {
            red.weight
                * (0..node.contacts)
                    .map(|c| x[lay.c + 3 * c + 2])
                    .sum::<f64>()
        });
        out.vertical_grf.push(vertical);
    }
}

/// The excitation that gives activation `a` the rate `rate` under first-order dynamics with
/// OpenSim's Millard time constants (the inverse of `calcActivationDerivative`).
pub fn excitation_from_rate(a: f64, rate: f64, tau: [f64; 2]) -> f64 {
    let s = 0.5 + 1.5 * a;
    let u = if rate >= 0.0 {
        a + rate * tau[0] * s
    } else {
        a + rate * tau[1] / s
    };
    u.clamp(0.0, 1.0)
}
