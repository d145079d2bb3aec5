//! One frame's muscle-redundancy problem, shared by `inverse` (at the reference's state) and
//! `track` (at the simulated state, with feedback accelerations): inverse dynamics without
//! constraint forces, projected on the independent coordinates, and the convex QP over
//! activations and the feet's ground reaction (see the module doc of `solve`).

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::SolveError;
use super::inverse::{ElasticMuscles, InverseOptions, Pipeline};
use super::qp::BoxQp;
use crate::muscle::millard::Millard;
use crate::muscle::mujoco::RigidMuscle;
use crate::retarget::ground::Feet;
use crate::sim::{Data, Model};

/// Where an elastic muscle's fiber state is when a frame is solved.
#[derive(Clone, Copy)]
pub(crate) enum Fibers<'s> {
    /// No state yet: each muscle at equilibrium with the activation tried.
    Equilibrium,
    /// At the previous frame, whose MTU lengths and speeds are given (kinematic replay: the
    /// tension at this frame follows from the activation held over the frame before).
    Previous(&'s [Fiber], &'s [(f64, f64)]),
    /// At this frame (tracking: the tension one frame ahead, along the path extrapolated with
    /// this frame's speeds, follows from the activation held over the coming frame).
    Now(&'s [f64]),
}

/// An elastic muscle's fiber state between frames, with the step its integrator proposed
/// last, the first trial step of the next frame's integrations (a stiff fiber then does not
/// relearn its small step by rejections every frame).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Fiber {
    pub length: f64,
    pub step: f64,
}

/// A frame's solution.
pub(crate) struct FrameSolution {
    /// Activations (muscles, model order).
    pub activations: Vec<f64>,
    /// T' tau minus what muscles and ground supply, per independent row.
    pub residual: Vec<f64>,
    pub vertical_grf: f64,
    pub converged: bool,
    /// Largest reserve on a joint (non-root) row.
    pub reserve: f64,
    /// MTU lengths and speeds at the frame.
    pub lengths: Vec<(f64, f64)>,
    /// Per muscle, the last pass's tangent point (elastic, with a fiber state).
    pub tangents: Vec<Option<Tangent>>,
}

/// What every frame shares: muscles, their activation dynamics and rigid twins, rows, feet.
pub(crate) struct Redundancy<'a> {
    pub model: &'a Model,
    pub pipeline: Pipeline,
    pub elastic: Option<&'a ElasticMuscles>,
    pub options: &'a InverseOptions,
    pub muscles: Vec<usize>,
    pub names: Vec<String>,
    pub rigid: Vec<RigidMuscle>,
    /// (tau_act, tau_deact) per muscle.
    pub tau: Vec<[f64; 2]>,
    /// Rigid-tendon twins of the elastic muscles, for equilibria that have no solution.
    pub stiff: Vec<Millard>,
    /// Independent DoFs, their row names, and which belong to the root.
    pub independent: Vec<usize>,
    pub rows: Vec<String>,
    pub root_rows: Vec<bool>,
    feet: Vec<(usize, crate::sim::GeomShape)>,
    geom_body: Vec<usize>,
    pub weight: f64,
    pub dt: f64,
    tau_full: Vec<f64>,
    /// The length Jacobian on the independent rows (muscles x rows), reused frame to frame.
    lq: DMatrix<f64>,
    jp: Vec<f64>,
    warm: Option<Vec<bool>>,
    /// The last frame's dual point (one per row), the next frame's start.
    warm_mu: Option<Vec<f64>>,
    /// The ground reaction is MuJoCo's own (tracking a simulation): inverse dynamics by
    /// `mj_inverse`, whose soft contacts give the reaction that the accelerations imply, and no
    /// contact forces in the QP. Otherwise the QP solves for the feet's reaction.
    pub simulated_ground: bool,
    /// With `simulated_ground`: the root's DoFs and the price of a root acceleration away from
    /// the one asked for, in N (or N m) per m/s^2 (rad/s^2). The root's accelerations are then
    /// chosen to minimise |root force|^2 + price^2 |acceleration change|^2 before the QP:
    /// MuJoCo's soft contact gives the reaction that the accelerations imply, so a root that
    /// followed the reference exactly would have its residual fight the contact.
    pub root: Option<(Vec<usize>, f64)>,
    /// Elastic equilibria evaluated with a rigid tendon because they had no solution.
    pub fallbacks: usize,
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

/// Activation bounds one frame `dt` after `a`, under first-order activation dynamics
/// (tau_act (0.5 + 1.5 a) rising, tau_deact / (0.5 + 1.5 a) falling; MuJoCo's and OpenSim's
/// Millard form), forward Euler.
pub(crate) fn reachable(a: f64, dt: f64, tau: [f64; 2]) -> (f64, f64) {
    let s = 0.5 + 1.5 * a;
    let up = a + dt * (1.0 - a) / (tau[0] * s);
    let down = a - dt * a * s / tau[1];
    (down.max(0.0), up.min(1.0))
}

/// The excitation that moves activation from `a` to `next` in `dt`.
pub(crate) fn excitation(a: f64, next: f64, dt: f64, tau: [f64; 2]) -> f64 {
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

/// Fiber length at equilibrium with activation `a` (the rigid twin where there is none).
pub(crate) fn equilibrium_fiber(
    m: &Millard,
    rigid: &Millard,
    a: f64,
    (l, v): (f64, f64),
) -> Result<f64, SolveError> {
    let act = a.max(m.min_activation);
    Ok(m.equilibrium(act, l, v)
        .or_else(|_| rigid.equilibrium(act, l, v))?
        .fiber_length)
}

/// Advances one elastic muscle over a frame with activation held at `a` (excitation equal to
/// activation, so activation dynamics are at rest), integrating the fiber state with the muscle
/// module's error-controlled integrator along the path between the two frames. Returns the new
/// fiber state and the tendon force there.
pub(crate) fn step_fiber(
    m: &Millard,
    fiber: Fiber,
    from: (f64, f64),
    to: (f64, f64),
    dt: f64,
    a: f64,
) -> Result<(Fiber, f64), SolveError> {
    use crate::muscle::millard::{MuscleState, Tolerance, drive::Sampled};
    let drive = Sampled {
        t0: 0.0,
        dt,
        mtu_length: vec![from.0, to.0],
        mtu_speed: vec![from.1, to.1],
        excitation: vec![a, a],
    };
    let mut st = MuscleState::new(0.0, a, fiber.length);
    st.step = fiber.step.min(dt);
    m.integrate_to(&mut st, dt, &drive, &Tolerance::default())?;
    // The integrator's last step may end past the frame; its continuous extension gives the
    // state at the frame itself. (With the state past the frame and the path at the frame, a
    // stiff tendon's force was off by percent of Fiso, and finite-difference slopes were noise.)
    let length = st.at(dt)[1];
    let out = m.outputs(a, length, to.0, to.1)?;
    Ok((
        Fiber {
            length,
            step: st.step,
        },
        out.tendon_force,
    ))
}

/// Where an elastic muscle's line was taken: the activation, the fiber state reached with it
/// held over the frame, and that state's sensitivity to the activation (dl/da).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tangent {
    pub activation: f64,
    pub fiber: Fiber,
    pub sensitivity: f64,
}

impl Tangent {
    /// The fiber state for activation `a` held over the frame, to first order, if `a` is
    /// within `reach` of the linearisation point.
    pub fn advance(&self, a: f64, reach: f64) -> Option<Fiber> {
        ((a - self.activation).abs() <= reach).then_some(Fiber {
            length: self.fiber.length + self.sensitivity * (a - self.activation),
            step: self.fiber.step,
        })
    }
}

/// The line (slope, offset) of muscle `m`'s tendon force in the activation around `around`,
/// how many of its equilibria fell back to a rigid tendon, and, with a fiber state, the
/// tangent's point. With a fiber state, one integration over the frame at the activation
/// gives the force, and the fiber's sensitivity to the activation there gives the slope
/// ([`Millard::held_activation_slope`]): the tangent, exact to first order and free of the
/// integrator's error that a finite difference would divide by its width. At equilibrium
/// (the first frame), the secant through a0 +- 0.02.
fn elastic_line(
    mm: &Millard,
    stiff: &Millard,
    fibers: Fibers<'_>,
    m: usize,
    lengths: &[(f64, f64)],
    around: f64,
    dt: f64,
) -> Result<(f64, f64, usize, Option<Tangent>), SolveError> {
    let (l, vel) = lengths[m];
    let a0 = around.clamp(mm.min_activation, 1.0);
    let (fiber, from, to) = match fibers {
        Fibers::Previous(st, before) => (st[m], before[m], lengths[m]),
        Fibers::Now(st) => {
            let fiber = Fiber {
                length: st[m],
                step: dt,
            };
            (fiber, lengths[m], (l + vel * dt, vel))
        }
        Fibers::Equilibrium => {
            let h = 0.02;
            let (lo, hi) = ((a0 - h).max(mm.min_activation), (a0 + h).min(1.0));
            let mut fallbacks = 0;
            let tl = elastic_tension(mm, stiff, lo, l, vel, &mut fallbacks)?;
            let th = elastic_tension(mm, stiff, hi, l, vel, &mut fallbacks)?;
            let slope = ((th - tl) / (hi - lo)).max(0.0);
            return Ok((slope, tl - slope * lo, fallbacks, None));
        }
    };
    let (end, t0) = step_fiber(mm, fiber, from, to, dt, a0)?;
    let (slope, sensitivity) = mm.held_activation_slope(a0, end.length, to.0, to.1, dt)?;
    let slope = slope.max(0.0);
    let tangent = Tangent {
        activation: a0,
        fiber: end,
        sensitivity,
    };
    Ok((slope, t0 - slope * a0, 0, Some(tangent)))
}

impl<'a> Redundancy<'a> {
    pub fn new(
        model: &'a Model,
        fps: f64,
        pipeline: Pipeline,
        elastic: Option<&'a ElasticMuscles>,
        options: &'a InverseOptions,
    ) -> Result<Redundancy<'a>, SolveError> {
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
        let (independent, _) = model.coupling_map(model.qpos0());
        let (rows, root_rows) = row_names(model, &independent);
        let feet = Feet::of(model);
        let feet: Vec<_> = feet.right.iter().chain(&feet.left).cloned().collect();
        let geom_body: Vec<usize> = feet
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
        let nv = model.nv();
        Ok(Redundancy {
            model,
            pipeline,
            elastic,
            options,
            muscles,
            names,
            rigid,
            tau,
            stiff,
            independent,
            rows,
            root_rows,
            feet,
            geom_body,
            weight: model.total_mass() * 9.81,
            dt: 1.0 / fps,
            tau_full: vec![0.0; nv],
            lq: DMatrix::zeros(0, 0),
            jp: vec![0.0; 3 * nv],
            warm: None,
            warm_mu: None,
            simulated_ground: false,
            root: None,
            fallbacks: 0,
        })
    }

    /// Solves the frame at (`q`, `v`) for the accelerations `acc`; `prev` holds the
    /// activations one frame before (None on the first frame: no activation-dynamics bounds,
    /// no smoothness term).
    pub fn solve(
        &mut self,
        d: &mut Data,
        (q, v, acc): (&[f64], &[f64], &[f64]),
        prev: Option<&[f64]>,
        fibers: Fibers<'_>,
    ) -> Result<FrameSolution, SolveError> {
        let (model, options, pipeline) = (self.model, self.options, self.pipeline);
        let index = model.index();
        let (nv, nm, dt, weight) = (model.nv(), self.muscles.len(), self.dt, self.weight);
        let k = self.independent.len();
        if self.simulated_ground {
            let tau = d.inverse(q, v, acc)?;
            self.tau_full.copy_from_slice(tau);
            if let Some((dofs, price)) = &self.root {
                // The root's forces are affine in its accelerations while the contacts keep
                // their state: the Jacobian by unit steps, then the regularised least squares.
                let r = dofs.len();
                let mut a = acc.to_vec();
                let f0: Vec<f64> = dofs.iter().map(|&i| self.tau_full[i]).collect();
                let mut jac = DMatrix::zeros(r, r);
                for (c, &i) in dofs.iter().enumerate() {
                    a[i] += 1.0;
                    let tau = d.inverse(q, v, &a)?;
                    for (row, &k) in dofs.iter().enumerate() {
                        jac[(row, c)] = tau[k] - f0[row];
                    }
                    a[i] -= 1.0;
                }
                let lhs = jac.transpose() * &jac + DMatrix::identity(r, r) * (price * price);
                let rhs = -(jac.transpose() * DVector::from_column_slice(&f0));
                if let Some(step) = lhs.cholesky().map(|c| c.solve(&rhs)) {
                    for (c, &i) in dofs.iter().enumerate() {
                        a[i] += step[c];
                    }
                }
                let tau = d.inverse(q, v, &a)?;
                self.tau_full.copy_from_slice(tau);
            }
        } else {
            d.inverse_unconstrained(q, v, acc, &mut self.tau_full)?;
        }
        let (_, t) = model.coupling_map(q);
        let rhs = t.transpose() * DVector::from_column_slice(&self.tau_full);
        // Generalised force per unit actuator force, per muscle, on the independent rows
        // (the length Jacobian's rows are actuators).
        d.length_jacobian_times(&t, &mut self.lq);
        let lt = &self.lq;
        let lengths: Vec<(f64, f64)> = self
            .muscles
            .iter()
            .map(|&a| {
                let o = index.actuators[a].output;
                (d.mtu_lengths()[o], d.mtu_velocities()[o])
            })
            .collect();
        // Contact points: lowest points of foot geoms near the ground.
        let mut contacts = Vec::new();
        let feet = if self.simulated_ground {
            &[][..]
        } else {
            &self.feet[..]
        };
        for ((g, shape), &b) in feet.iter().zip(&self.geom_body) {
            let low = crate::retarget::ground::lowest_point(d, *g, shape);
            if low < options.contact_height {
                let (pos, _) = d.geom_pose(*g);
                contacts.push((b, [pos[0], pos[1], low]));
            }
        }
        let nc = 3 * contacts.len();
        let n = nm + nc;
        let mut bmat = DMatrix::zeros(k, n);
        for (ci, (b, p)) in contacts.iter().enumerate() {
            d.point_jacobian(*b, *p, &mut self.jp);
            let j = DMatrix::from_row_slice(3, nv, &self.jp);
            // Contact forces are solved in body weights (well scaled against activations).
            let cols = t.transpose() * j.transpose() * weight;
            for axis in 0..3 {
                bmat.set_column(nm + 3 * ci + axis, &cols.column(axis));
            }
        }
        let a_prev: Vec<f64> = prev.map_or_else(|| vec![0.05; nm], <[f64]>::to_vec);
        let mut lower = DVector::zeros(n);
        let mut upper = DVector::from_element(n, f64::INFINITY);
        for m in 0..nm {
            let (mut lo, mut hi) = if prev.is_some() {
                reachable(a_prev[m], dt, self.tau[m])
            } else {
                (0.0, 1.0)
            };
            if let (Pipeline::Elastic, Some(e)) = (pipeline, self.elastic) {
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
            self.root_rows.iter().map(|&r| {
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
        let mut tangents = Vec::new();
        for _ in 0..passes {
            let mut cc = rhs.clone();
            // Tension = offset + slope a (>= 0) per muscle; actuator force is its negative.
            // The elastic lines (one fiber integration a muscle) run in parallel, each muscle
            // on its own, so the result does not depend on the thread count.
            let lines: Vec<(f64, f64, usize, Option<Tangent>)> = match pipeline {
                Pipeline::Rigid => (0..nm)
                    .map(|m| {
                        let (l, vel) = lengths[m];
                        (-self.rigid[m].gain(l, vel), -self.rigid[m].bias(l), 0, None)
                    })
                    .collect(),
                Pipeline::Elastic => {
                    let ms = &self.elastic.expect("checked").0;
                    let (stiff, lengths, around) = (&self.stiff, &lengths, &around);
                    (0..nm)
                        .into_par_iter()
                        .map(|m| elastic_line(&ms[m], &stiff[m], fibers, m, lengths, around[m], dt))
                        .collect::<Result<_, _>>()?
                }
            };
            for (m, &(slope, offset, fallbacks, _)) in lines.iter().enumerate() {
                self.fallbacks += fallbacks;
                let a = self.muscles[m];
                for j in 0..k {
                    bmat[(j, m)] = -slope * lt[(a, j)];
                    cc[j] += offset * lt[(a, j)];
                }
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
            let (mut s, mu) = qp.solve_dual(self.warm_mu.as_deref(), 60);
            if s.converged {
                self.warm_mu = Some(mu);
            } else {
                let warm_n: Option<Vec<bool>> =
                    self.warm.as_ref().filter(|w| w.len() == n).cloned();
                s = qp.solve(warm_n.as_deref());
                self.warm_mu = None;
            }
            around = s.x.rows(0, nm).iter().copied().collect();
            solution = Some(s);
            tangents = lines.iter().map(|l| l.3).collect();
        }
        let s = solution.expect("one pass");
        self.warm = Some((0..n).map(|i| s.x[i] <= lower[i]).collect());
        let reserve = self
            .root_rows
            .iter()
            .zip(s.residual.iter())
            .filter(|(r, _)| !**r)
            .map(|(_, x)| x.abs())
            .fold(0.0, f64::max);
        Ok(FrameSolution {
            activations: s.x.rows(0, nm).iter().copied().collect(),
            residual: s.residual.iter().copied().collect(),
            vertical_grf: weight
                * (0..contacts.len())
                    .map(|ci| s.x[nm + 3 * ci + 2])
                    .sum::<f64>(),
            converged: s.converged,
            reserve,
            lengths,
            tangents,
        })
    }
}
