//! Kinematic replay: inverse dynamics and the muscle-redundancy QP frame by frame.

use nalgebra::{DMatrix, DVector};

use super::SolveError;
use super::qp::BoxQp;
use crate::muscle::millard::Millard;
use crate::muscle::mujoco::RigidMuscle;
use crate::retarget::Reference;
use crate::retarget::ground::Feet;
use crate::sim::Model;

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
}

/// Row names of the independent DoFs.
fn row_names(model: &Model, independent: &[usize]) -> (Vec<String>, Vec<bool>) {
    let joints = &model.index().joints;
    independent
        .iter()
        .map(|&dof| {
            let j = joints
                .iter()
                .find(|j| j.dof_adr <= dof && dof < j.dof_adr + j.kind.nv())
                .expect("dof of a joint");
            let name = if j.kind.nv() > 1 {
                format!("{}[{}]", j.name, dof - j.dof_adr)
            } else {
                j.name.clone()
            };
            let root = model.body_frame(j.body).parent == 0;
            (name, root)
        })
        .unzip()
}

/// Activation bounds one frame `dt` after `a`, under MuJoCo's first-order activation dynamics
/// (tau_act (0.5 + 1.5 a) rising, tau_deact / (0.5 + 1.5 a) falling), forward Euler.
fn reachable(a: f64, dt: f64, tau: [f64; 2]) -> (f64, f64) {
    let s = 0.5 + 1.5 * a;
    let up = a + dt * (1.0 - a) / (tau[0] * s);
    let down = a - dt * a * s / tau[1];
    (down.max(0.0), up.min(1.0))
}

/// The excitation that moves activation from `a` to `next` in `dt`.
fn excitation(a: f64, next: f64, dt: f64, tau: [f64; 2]) -> f64 {
    let s = 0.5 + 1.5 * a;
    let rate = (next - a) / dt;
    let u = if rate >= 0.0 {
        a + rate * tau[0] * s
    } else {
        a + rate * tau[1] / s
    };
    u.clamp(0.0, 1.0)
}

/// Tension of an elastic muscle at equilibrium with activation `a` (at least the model's
/// minimum activation). Where the equilibrium has no solution (a fiber pushed past its
/// operating range), the same muscle with a rigid tendon stands in, and `fallbacks` counts it.
fn elastic_tension(
    m: &Millard,
    rigid: &Millard,
    a: f64,
    l: f64,
    v: f64,
    fallbacks: &mut usize,
) -> Result<f64, SolveError> {
    let a = a.clamp(m.min_activation, 1.0);
    match m.equilibrium(a, l, v) {
        Ok(e) => Ok(e.tendon_force),
        Err(_) => {
            *fallbacks += 1;
            Ok(rigid.equilibrium(a, l, v)?.tendon_force)
        }
    }
}

/// Solves every frame of `reference` with `pipeline`.
pub fn inverse(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    options: &InverseOptions,
) -> Result<InverseResult, SolveError> {
    let started = std::time::Instant::now();
    let model = &reference.model;
    let index = model.index();
    let muscles = index.muscles();
    let names: Vec<String> = muscles
        .iter()
        .map(|&a| index.actuators[a].name.clone())
        .collect();
    let rigid: Vec<RigidMuscle> = muscles
        .iter()
        .map(|&a| RigidMuscle::new(model.muscle_params(a).expect("muscle")))
        .collect();
    let tau: Vec<[f64; 2]> = muscles
        .iter()
        .map(|&a| {
            let p = model.muscle_params(a).expect("muscle");
            [p.dynprm[0], p.dynprm[1]]
        })
        .collect();
    if pipeline == Pipeline::Elastic && elastic.is_none_or(|e| e.0.len() != muscles.len()) {
        return Err(SolveError::Invalid(format!(
            "{}: the elastic pipeline needs one Millard muscle per model muscle ({})",
            model.label(),
            muscles.len()
        )));
    }
    let (nv, nm) = (model.nv(), muscles.len());
    let (independent, _) = model.coupling_map(model.qpos0());
    let (rows, root_rows) = row_names(model, &independent);
    let k = independent.len();
    let feet = Feet::of(model);
    let all_feet: Vec<_> = feet.right.iter().chain(&feet.left).copied().collect();
    let geom_body: Vec<usize> = all_feet
        .iter()
        .map(|(g, _)| {
            // The foot bodies in Feet order.
            ["calcn_r", "toes_r", "calcn_l", "toes_l"]
                .iter()
                .filter_map(|b| index.body(b))
                .find(|&b| model.body_geoms(b).iter().any(|(x, _)| x == g))
                .expect("foot body")
        })
        .collect();
    // Rigid-tendon twins of the elastic muscles, for equilibria that have no solution.
    let stiff: Vec<Millard> = match elastic {
        Some(e) if pipeline == Pipeline::Elastic => {
            e.0.iter()
                .map(|m| {
                    let mut p = m.params.clone();
                    p.ignore_tendon_compliance = true;
                    Millard::new(p)
                })
                .collect::<Result<_, _>>()?
        }
        _ => Vec::new(),
    };
    let dt = 1.0 / reference.fps;
    let weight = model.total_mass() * 9.81;
    let mut d = model.make_data();
    let mut tau_full = vec![0.0; nv];
    let mut lq = DMatrix::zeros(0, 0);
    let mut jp = vec![0.0; 3 * nv];
    let mut out = InverseResult {
        pipeline,
        muscles: names,
        activations: Vec::new(),
        excitations: Vec::new(),
        rows,
        root_rows: root_rows.clone(),
        residuals: Vec::new(),
        vertical_grf: Vec::new(),
        failures: Vec::new(),
        equilibrium_fallbacks: 0,
        needs_reserves: Vec::new(),
        seconds: 0.0,
    };
    let mut prev: Option<Vec<f64>> = None;
    let mut warm: Option<Vec<bool>> = None;
    // Elastic fiber lengths at the previous frame, and that frame's MTU lengths and speeds.
    let mut state: Option<Vec<f64>> = None;
    let mut prev_lengths: Vec<(f64, f64)> = Vec::new();
    for f in 0..reference.qpos.len() {
        let (q, v, acc) = (&reference.qpos[f], &reference.qvel[f], &reference.qacc[f]);
        d.inverse_unconstrained(q, v, acc, &mut tau_full)?;
        let (_, t) = model.coupling_map(q);
        let rhs = t.transpose() * DVector::from_column_slice(&tau_full);
        d.length_jacobian(&mut lq);
        // Generalised force per unit actuator force, per muscle, on the independent rows.
        let gm: Vec<DVector<f64>> = muscles
            .iter()
            .map(|&a| t.transpose() * lq.row(index.actuators[a].output).transpose())
            .collect();
        let lengths: Vec<(f64, f64)> = muscles
            .iter()
            .map(|&a| {
                let o = index.actuators[a].output;
                (d.mtu_lengths()[o], d.mtu_velocities()[o])
            })
            .collect();
        // Contact points: lowest points of foot geoms near the ground.
        let mut contacts = Vec::new();
        for ((g, shape), &b) in all_feet.iter().zip(&geom_body) {
            let low = feet_lowest(&d, *g, shape);
            if low < options.contact_height {
                let (pos, _) = d.geom_pose(*g);
                contacts.push((b, [pos[0], pos[1], low]));
            }
        }
        let nc = 3 * contacts.len();
        let n = nm + nc;
        let mut bmat = DMatrix::zeros(k, n);
        let c = rhs.clone();
        for (ci, (b, p)) in contacts.iter().enumerate() {
            d.point_jacobian(*b, *p, &mut jp);
            let j = DMatrix::from_row_slice(3, nv, &jp);
            // Contact forces are solved in body weights (well scaled against activations).
            let cols = t.transpose() * j.transpose() * weight;
            for axis in 0..3 {
                bmat.set_column(nm + 3 * ci + axis, &cols.column(axis));
            }
        }
        let a_prev = prev.clone().unwrap_or_else(|| vec![0.05; nm]);
        let mut lower = DVector::zeros(n);
        let mut upper = DVector::from_element(n, f64::INFINITY);
        for m in 0..nm {
            let (mut lo, mut hi) = if prev.is_some() {
                reachable(a_prev[m], dt, tau[m])
            } else {
                (0.0, 1.0)
            };
            if let (Pipeline::Elastic, Some(e)) = (pipeline, elastic) {
                // The undamped Millard model needs a >= its minimum activation.
                lo = lo.max(e.0[m].min_activation);
                hi = hi.max(lo);
            }
            lower[m] = lo;
            upper[m] = hi;
        }
        for ci in 0..contacts.len() {
            lower[nm + 3 * ci] = f64::NEG_INFINITY;
            lower[nm + 3 * ci + 1] = f64::NEG_INFINITY;
        }
        // sum a^2 + s sum (a - a_prev)^2 = (1 + s) sum (a - s a_prev / (1 + s))^2 + const.
        let smooth = if prev.is_some() {
            options.activation_smoothness
        } else {
            0.0
        };
        let mut dvec = DVector::from_element(n, 1.0);
        let mut xbar = DVector::zeros(n);
        for m in 0..nm {
            dvec[m] = 1.0 + smooth;
            xbar[m] = smooth * a_prev[m] / (1.0 + smooth);
        }
        for ci in 0..contacts.len() {
            dvec[nm + 3 * ci] = options.tangential_force_weight * weight * weight;
            dvec[nm + 3 * ci + 1] = options.tangential_force_weight * weight * weight;
            dvec[nm + 3 * ci + 2] = options.normal_force_weight * weight * weight;
        }
        let w = DVector::from_iterator(
            k,
            root_rows.iter().map(|&r| {
                if r {
                    options.residual_weight
                } else {
                    options.reserve_weight
                }
            }),
        );
        let passes = if pipeline == Pipeline::Elastic { 2 } else { 1 };
        let mut around = a_prev.clone();
        let mut solution = None;
        for _ in 0..passes {
            let mut cc = c.clone();
            for m in 0..nm {
                let (l, vel) = lengths[m];
                // Tension = offset + slope a (>= 0); actuator force is its negative.
                let (slope, offset) = match pipeline {
                    Pipeline::Rigid => (-rigid[m].gain(l, vel), -rigid[m].bias(l)),
                    Pipeline::Elastic => {
                        let mm = &elastic.expect("checked").0[m];
                        let a0 = around[m].clamp(mm.min_activation, 1.0);
                        // Wide enough that the integrator's error (its tolerance, ~1e-3 Fiso)
                        // stays small against the force difference; the second pass relinearises
                        // around the solution, so the width costs little accuracy.
                        let h = 0.02;
                        let (lo, hi) = ((a0 - h).max(mm.min_activation), (a0 + h).min(1.0));
                        let fb = &mut out.equilibrium_fallbacks;
                        let mut tension = |act: f64| -> Result<f64, SolveError> {
                            match &state {
                                // Tendon force at this frame after a frame with activation `act`.
                                Some(st) => {
                                    Ok(step_fiber(mm, st[m], prev_lengths[m], lengths[m], dt, act)?
                                        .1)
                                }
                                None => elastic_tension(mm, &stiff[m], act, l, vel, fb),
                            }
                        };
                        let (tl, th, t0) = (tension(lo)?, tension(hi)?, tension(a0)?);
                        let slope = ((th - tl) / (hi - lo)).max(0.0);
                        (slope, t0 - slope * a0)
                    }
                };
                bmat.set_column(m, &(&gm[m] * -slope));
                cc.axpy(offset, &gm[m], 1.0);
            }
            let qp = BoxQp {
                b: bmat.clone(),
                c: cc,
                w: w.clone(),
                d: dvec.clone(),
                xbar: xbar.clone(),
                lower: lower.clone(),
                upper: upper.clone(),
            };
            let warm_n: Option<Vec<bool>> = warm.as_ref().filter(|w| w.len() == n).cloned();
            let s = qp.solve(warm_n.as_deref());
            around = s.x.rows(0, nm).iter().copied().collect();
            solution = Some(s);
        }
        let s = solution.expect("one pass");
        if !s.converged {
            out.failures.push(f);
        }
        warm = Some((0..n).map(|i| s.x[i] <= lower[i]).collect());
        let reserve = root_rows
            .iter()
            .zip(s.residual.iter())
            .filter(|(r, _)| !**r)
            .map(|(_, x)| x.abs())
            .fold(0.0, f64::max);
        if reserve > options.reserve_report {
            out.needs_reserves.push(f);
        }
        out.vertical_grf.push(
            weight
                * (0..contacts.len())
                    .map(|ci| s.x[nm + 3 * ci + 2])
                    .sum::<f64>(),
        );
        out.residuals.push(s.residual.iter().copied().collect());
        let a: Vec<f64> = s.x.rows(0, nm).iter().copied().collect();
        if let Some(p) = &prev {
            out.excitations.push(
                (0..nm)
                    .map(|m| excitation(p[m], a[m], dt, tau[m]))
                    .collect(),
            );
        } else {
            out.excitations.push(a.clone());
        }
        if pipeline == Pipeline::Elastic {
            let ms = &elastic.expect("checked").0;
            let next: Vec<f64> = match &state {
                Some(st) => (0..nm)
                    .map(|m| {
                        step_fiber(
                            &ms[m],
                            st[m],
                            prev_lengths[m],
                            lengths[m],
                            dt,
                            a[m].max(ms[m].min_activation),
                        )
                        .map(|r| r.0)
                    })
                    .collect::<Result<_, _>>()?,
                None => (0..nm)
                    .map(|m| {
                        let act = a[m].max(ms[m].min_activation);
                        let (l, v) = lengths[m];
                        Ok(ms[m]
                            .equilibrium(act, l, v)
                            .or_else(|_| stiff[m].equilibrium(act, l, v))?
                            .fiber_length)
                    })
                    .collect::<Result<_, SolveError>>()?,
            };
            state = Some(next);
            prev_lengths = lengths.clone();
        }
        out.activations.push(a.clone());
        prev = Some(a);
    }
    out.seconds = started.elapsed().as_secs_f64();
    Ok(out)
}

/// Advances one elastic muscle over a frame with activation held at `a` (excitation equal to
/// activation, so activation dynamics are at rest), integrating the fiber state with the muscle
/// module's error-controlled integrator along the path between the two frames. Returns the new
/// fiber length and the tendon force there.
fn step_fiber(
    m: &Millard,
    fiber: f64,
    from: (f64, f64),
    to: (f64, f64),
    dt: f64,
    a: f64,
) -> Result<(f64, f64), SolveError> {
    use crate::muscle::millard::{MuscleState, Tolerance, drive::Sampled};
    let drive = Sampled {
        t0: 0.0,
        dt,
        mtu_length: vec![from.0, to.0],
        mtu_speed: vec![from.1, to.1],
        excitation: vec![a, a],
    };
    let mut st = MuscleState::new(0.0, a, fiber);
    m.integrate_to(&mut st, dt, &drive, &Tolerance::default())?;
    // The integrator's last step may end past the frame; its continuous extension gives the
    // state at the frame itself. (With the state past the frame and the path at the frame, a
    // stiff tendon's force was off by percent of Fiso, and secant slopes were noise.)
    let fiber = st.at(dt)[1];
    let out = m.outputs(a, fiber, to.0, to.1)?;
    Ok((fiber, out.tendon_force))
}

fn feet_lowest(d: &crate::sim::Data, g: usize, shape: &crate::sim::GeomShape) -> f64 {
    crate::retarget::ground::lowest_point(d, g, shape)
}
