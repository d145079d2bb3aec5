//! One frame's muscle-redundancy problem, shared by `inverse` (at the reference's state) and
//! `track` (at the simulated state, with feedback accelerations): inverse dynamics without
//! constraint forces, minus measured external loads where the trial has them, projected on the
//! independent coordinates, and the convex QP over activations (and, without measured loads or
//! a simulated ground, the feet's ground reaction); see the module doc of `solve`.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::SolveError;
use super::fiber::{Fibers, Tangent, elastic_line};
use super::loads::MeasuredLoads;
use super::problem::{ElasticMuscles, InverseOptions, Pipeline, step_bounds};
use super::qp::BoxQp;
pub(crate) use super::rows::held_dofs;
use super::rows::{foot_geoms, row_names};
use crate::muscle::millard::Millard;
use crate::muscle::mujoco::RigidMuscle;
use crate::retarget::ground::FootForce;
use crate::sim::{Data, GeomShape, Model};

/// One frame to solve: the state, the accelerations asked for, and its time (measured loads
/// are read at it).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrameInput<'s> {
    pub q: &'s [f64],
    pub v: &'s [f64],
    pub acc: &'s [f64],
    pub time: f64,
}

/// A frame's solution.
pub(crate) struct FrameSolution {
    /// Activations (muscles, model order).
    pub activations: Vec<f64>,
    /// Each muscle's tension (N) at its activation.
    pub forces: Vec<f64>,
    /// T' tau minus what muscles and ground supply, per independent row.
    pub residual: Vec<f64>,
    /// T' tau: inverse dynamics on the independent rows, less any measured loads.
    pub demand: Vec<f64>,
    /// The demand less what the solved ground reaction supplies: the net joint moments.
    pub net: Vec<f64>,
    pub vertical_grf: f64,
    /// The ground reaction the QP placed at the feet (none with measured loads).
    pub ground: Vec<FootForce>,
    pub converged: bool,
    /// Largest reserve on a joint (non-root) row.
    pub reserve: f64,
    /// MTU lengths and speeds at the frame.
    pub lengths: Vec<(f64, f64)>,
    /// Per muscle, the last pass's tangent point (elastic, with a fiber state).
    pub tangents: Vec<Option<Tangent>>,
}

/// One frame's balance rows (see [`Redundancy::frame_data`]).
pub(crate) struct FrameData {
    /// T' tau less any measured loads, per row.
    pub demand: DVector<f64>,
    /// rows x muscles: generalised force per newton of tension.
    pub arms: DMatrix<f64>,
    /// rows x 3 contacts: generalised force per body weight of contact force (x, y, z).
    pub contact_columns: DMatrix<f64>,
    /// The contacts: (foot geom slot, body, world point), in the columns' order.
    pub contacts: Vec<(usize, usize, [f64; 3])>,
    /// MTU lengths and speeds.
    pub lengths: Vec<(f64, f64)>,
    /// Measured vertical load (N), with measured loads.
    pub measured_vertical: Option<f64>,
}

/// The demand on the independent rows (T' tau), the coupling map T, the measured vertical load.
type Demand = (DVector<f64>, DMatrix<f64>, Option<f64>);

/// A muscle's tension as a line in its activation: offset + slope a.
#[derive(Debug, Clone, Copy)]
struct Line {
    slope: f64,
    offset: f64,
    fallbacks: usize,
    tangent: Option<Tangent>,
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
    /// Independent DoFs that have a balance row, their row names, and which belong to the root
    /// (every independent DoF but the held ones, [`Redundancy::hold`]).
    pub independent: Vec<usize>,
    /// Columns of the coupling map T (over all independent DoFs) that the rows keep.
    kept: Vec<usize>,
    pub rows: Vec<String>,
    pub root_rows: Vec<bool>,
    /// Whether each row is a translation (a force row) or a rotation (a moment row).
    pub translational: Vec<bool>,
    feet: Vec<(usize, GeomShape)>,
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
    /// Activation bounds and excitations from the exact activation dynamics over a step (a
    /// replay, a Millard muscle integrated to tolerance), or from forward Euler (MuJoCo's own
    /// integrator, for its muscles in a simulation).
    pub exact_activation: bool,
    /// With `simulated_ground`: the root's DoFs and the price of a root acceleration away from
    /// the one asked for, in N (or N m) per m/s^2 (rad/s^2). The root's accelerations are then
    /// chosen to minimise |root force|^2 + price^2 |acceleration change|^2 before the QP:
    /// MuJoCo's soft contact gives the reaction that the accelerations imply, so a root that
    /// followed the reference exactly would have its residual fight the contact.
    pub root: Option<(Vec<usize>, f64)>,
    /// Measured ground reactions (a recorded trial's force plates): subtracted from inverse
    /// dynamics; the QP then has no contact forces of its own.
    pub loads: Option<&'a MeasuredLoads>,
    /// Elastic equilibria evaluated with a rigid tendon because they had no solution.
    pub fallbacks: usize,
    /// Where `Some`, every QP solved is kept (the solver bench's instances).
    pub recorded: Option<Vec<BoxQp>>,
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
        let params: Vec<_> = muscles
            .iter()
            .map(|&a| model.muscle_params(a).expect("muscle"))
            .collect();
        let rigid = params.iter().map(|p| RigidMuscle::new(*p)).collect();
        let tau = params.iter().map(|p| [p.dynprm[0], p.dynprm[1]]).collect();
        if pipeline.needs_millard() && elastic.is_none_or(|e| e.0.len() != muscles.len()) {
            return Err(SolveError::Invalid(format!(
                "{}: the {} pipeline needs one Millard muscle per model muscle ({})",
                model.label(),
                pipeline.name(),
                muscles.len()
            )));
        }
        let (independent, _) = model.coupling_map(model.qpos0());
        let named = row_names(model, &independent);
        let rows = named.iter().map(|r| r.0.clone()).collect();
        let root_rows = named.iter().map(|r| r.1).collect();
        let translational = named.iter().map(|r| r.2).collect();
        let (feet, geom_body) = foot_geoms(model);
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
            kept: (0..independent.len()).collect(),
            independent,
            rows,
            root_rows,
            translational,
            feet,
            geom_body,
            weight: model.total_mass() * 9.81,
            dt: 1.0 / fps,
            tau_full: vec![0.0; nv],
            lq: DMatrix::zeros(0, 0),
            jp: vec![0.0; 3 * nv],
            warm: None,
            warm_mu: None,
            recorded: None,
            simulated_ground: false,
            exact_activation: true,
            root: None,
            loads: None,
            fallbacks: 0,
        })
    }

    /// Holds the joint DoFs `dofs` (never the root's): they get no balance row, their load carried
    /// by the joint, as OpenSim leaves a locked coordinate out of StaticOptimization's
    /// constraints. For coordinates the motion does not determine ([`held_dofs`]).
    pub fn hold(&mut self, dofs: &[usize]) {
        let keep: Vec<usize> = (0..self.independent.len())
            .filter(|&i| self.root_rows[i] || !dofs.contains(&self.independent[i]))
            .collect();
        self.rows = keep.iter().map(|&i| self.rows[i].clone()).collect();
        self.root_rows = keep.iter().map(|&i| self.root_rows[i]).collect();
        self.translational = keep.iter().map(|&i| self.translational[i]).collect();
        self.kept = keep.iter().map(|&i| self.kept[i]).collect();
        self.independent = keep.iter().map(|&i| self.independent[i]).collect();
        self.warm = None;
        self.warm_mu = None;
    }

    /// `mj_inverse` at the simulated state, the root's accelerations first traded against its
    /// residual ([`Redundancy::root`]); into `tau_full`.
    fn simulated_inverse(&mut self, d: &mut Data, f: &FrameInput<'_>) -> Result<(), SolveError> {
        let tau = d.inverse(f.q, f.v, f.acc)?;
        self.tau_full.copy_from_slice(tau);
        let Some((dofs, price)) = &self.root else {
            return Ok(());
        };
        // The root's forces are affine in its accelerations while the contacts keep their
        // state: the Jacobian by unit steps, then the regularised least squares.
        let r = dofs.len();
        let mut a = f.acc.to_vec();
        let f0: Vec<f64> = dofs.iter().map(|&i| self.tau_full[i]).collect();
        let mut jac = DMatrix::zeros(r, r);
        for (c, &i) in dofs.iter().enumerate() {
            a[i] += 1.0;
            let tau = d.inverse(f.q, f.v, &a)?;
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
        let tau = d.inverse(f.q, f.v, &a)?;
        self.tau_full.copy_from_slice(tau);
        Ok(())
    }

    /// The generalised forces the muscles and the QP's ground reaction must supply, on the
    /// independent rows (T' tau), the coupling map T, and the measured vertical load (N).
    fn demand(&mut self, d: &mut Data, f: &FrameInput<'_>) -> Result<Demand, SolveError> {
        if self.simulated_ground {
            self.simulated_inverse(d, f)?;
        } else {
            d.inverse_unconstrained(f.q, f.v, f.acc, &mut self.tau_full)?;
        }
        let vertical = match self.loads {
            Some(loads) => {
                // What the plates apply need not be supplied: tau - J' F_ext.
                let mut external = vec![0.0; self.model.nv()];
                let total = loads.add_generalised(d, f.time, &mut external)?;
                for (t, e) in self.tau_full.iter_mut().zip(&external) {
                    *t -= e;
                }
                Some(total[2])
            }
            None => None,
        };
        let (all, t) = self.model.coupling_map(f.q);
        let t = if self.kept.len() == all.len() {
            t
        } else {
            t.select_columns(&self.kept)
        };
        let rhs = t.transpose() * DVector::from_column_slice(&self.tau_full);
        Ok((rhs, t, vertical))
    }

    /// Lowest points of the foot geoms near the lowest of them, as (foot geom slot, body,
    /// world point): where the QP may place ground reaction (none with measured loads or a
    /// simulated ground).
    fn contacts(&self, d: &Data) -> Vec<(usize, usize, [f64; 3])> {
        if self.simulated_ground || self.loads.is_some() {
            return Vec::new();
        }
        let points: Vec<(usize, usize, [f64; 3])> = self
            .feet
            .iter()
            .zip(&self.geom_body)
            .enumerate()
            .map(|(slot, ((g, shape), &b))| {
                let low = crate::retarget::ground::lowest_point(d, *g, shape);
                let (pos, _) = d.geom_pose(*g);
                (slot, b, [pos[0], pos[1], low])
            })
            .collect();
        // Relative to the lowest point, as the carried walk placed its reaction.
        let lowest = points.iter().map(|p| p.2[2]).fold(f64::INFINITY, f64::min);
        points
            .into_iter()
            .filter(|p| p.2[2] <= lowest + self.options.contact_band)
            .collect()
    }

    /// Box bounds of the QP's variables: activations (within what activation dynamics reach
    /// from `prev` for the rigid and elastic pipelines; the muscle's [minimum activation, 1]
    /// for `opensim-so`), then the contacts' forces (free tangents, normal >= 0).
    fn bounds(&self, prev: Option<&[f64]>, nc: usize) -> (DVector<f64>, DVector<f64>) {
        let nm = self.muscles.len();
        let n = nm + 3 * nc;
        let mut lower = DVector::zeros(n);
        let mut upper = DVector::from_element(n, f64::INFINITY);
        for m in 0..nm {
            let (mut lo, mut hi) = match (self.pipeline, prev) {
                (Pipeline::OpenSimSo, _) | (_, None) => (0.0, 1.0),
                (_, Some(p)) => step_bounds(self.exact_activation, p[m], self.dt, self.tau[m]),
            };
            if let (true, Some(e)) = (self.pipeline.needs_millard(), self.elastic) {
                // The Millard model's activation never goes below its minimum.
                lo = lo.max(e.0[m].min_activation);
                hi = hi.max(lo);
            }
            lower[m] = lo;
            upper[m] = hi;
        }
        for c in 0..nc {
            lower[nm + 3 * c] = f64::NEG_INFINITY;
            lower[nm + 3 * c + 1] = f64::NEG_INFINITY;
        }
        (lower, upper)
    }

    /// The QP's diagonal cost d and its centre xbar: sum a^2 + s sum (a - a_prev)^2 =
    /// (1 + s) sum (a - s a_prev / (1 + s))^2 + const; contact forces lightly regularised.
    fn costs(&self, prev: Option<&[f64]>, nc: usize) -> (DVector<f64>, DVector<f64>) {
        let (nm, weight, o) = (self.muscles.len(), self.weight, self.options);
        let smooth = match (self.pipeline, prev) {
            (Pipeline::OpenSimSo, _) | (_, None) => 0.0,
            _ => o.activation_smoothness,
        };
        let n = nm + 3 * nc;
        let mut d = DVector::from_element(n, 1.0);
        let mut xbar = DVector::zeros(n);
        for m in 0..nm {
            d[m] = 1.0 + smooth;
            xbar[m] = prev.map_or(0.0, |p| smooth * p[m] / (1.0 + smooth));
        }
        for c in 0..nc {
            d[nm + 3 * c] = o.tangential_force_weight * weight * weight;
            d[nm + 3 * c + 1] = o.tangential_force_weight * weight * weight;
            d[nm + 3 * c + 2] = o.normal_force_weight * weight * weight;
        }
        (d, xbar)
    }

    /// Each muscle's tension as a line in its activation, around `around`. The elastic lines
    /// (one fiber integration a muscle) run in parallel, each muscle on its own, so the result
    /// does not depend on the thread count.
    fn lines(
        &self,
        lengths: &[(f64, f64)],
        fibers: Fibers<'_>,
        around: &[f64],
    ) -> Result<Vec<Line>, SolveError> {
        let nm = self.muscles.len();
        let line = |slope: f64, offset: f64| Line {
            slope,
            offset,
            fallbacks: 0,
            tangent: None,
        };
        Ok(match (self.pipeline, self.elastic) {
            (Pipeline::Rigid, _) => (0..nm)
                .map(|m| {
                    let (l, vel) = lengths[m];
                    // MuJoCo's actuator force is negative when the muscle pulls.
                    line(-self.rigid[m].gain(l, vel), -self.rigid[m].bias(l))
                })
                .collect(),
            (Pipeline::OpenSimSo, Some(e)) => (0..nm)
                .map(|m| {
                    let (l, vel) = lengths[m];
                    line(
                        e.0[m].inextensible_active_force_along_tendon(1.0, l, vel),
                        0.0,
                    )
                })
                .collect(),
            (_, e) => {
                let ms = &e.expect("checked by Redundancy::new").0;
                (0..nm)
                    .into_par_iter()
                    .map(|m| {
                        elastic_line(
                            &ms[m],
                            &self.stiff[m],
                            fibers,
                            m,
                            lengths,
                            around[m],
                            self.dt,
                        )
                        .map(|(slope, offset, fallbacks, tangent)| Line {
                            slope,
                            offset,
                            fallbacks,
                            tangent,
                        })
                    })
                    .collect::<Result<_, _>>()?
            }
        })
    }

    /// The frame's balance rows: what the muscles, contacts, reserves and residuals must supply,
    /// each muscle's generalised force per newton of tension, the contacts' columns.
    pub fn frame_data(
        &mut self,
        d: &mut Data,
        f: &FrameInput<'_>,
    ) -> Result<FrameData, SolveError> {
        let (model, nv, weight) = (self.model, self.model.nv(), self.weight);
        let index = model.index();
        let k = self.independent.len();
        let (rhs, t, measured_vertical) = self.demand(d, f)?;
        // Generalised force per unit actuator force, per muscle, on the independent rows
        // (the length Jacobian's rows are actuators); tension pulls along -L_q.
        d.length_jacobian_times(&t, &mut self.lq);
        let arms = DMatrix::from_fn(k, self.muscles.len(), |j, m| -self.lq[(self.muscles[m], j)]);
        let lengths: Vec<(f64, f64)> = self
            .muscles
            .iter()
            .map(|&a| {
                let o = index.actuators[a].output;
                (d.mtu_lengths()[o], d.mtu_velocities()[o])
            })
            .collect();
        let contacts = self.contacts(d);
        let mut contact_columns = DMatrix::zeros(k, 3 * contacts.len());
        for (ci, (_, b, p)) in contacts.iter().enumerate() {
            d.point_jacobian(*b, *p, &mut self.jp);
            let j = DMatrix::from_row_slice(3, nv, &self.jp);
            // Contact forces are solved in body weights (well scaled against activations).
            let cols = t.transpose() * j.transpose() * weight;
            for axis in 0..3 {
                contact_columns.set_column(3 * ci + axis, &cols.column(axis));
            }
        }
        Ok(FrameData {
            demand: rhs,
            arms,
            contact_columns,
            contacts,
            lengths,
            measured_vertical,
        })
    }

    /// Solves the frame `f`; `prev` holds the activations one frame before (None on the first
    /// frame: no activation-dynamics bounds, no smoothness term).
    pub fn solve(
        &mut self,
        d: &mut Data,
        f: FrameInput<'_>,
        prev: Option<&[f64]>,
        fibers: Fibers<'_>,
    ) -> Result<FrameSolution, SolveError> {
        let (nm, weight) = (self.muscles.len(), self.weight);
        let k = self.independent.len();
        let fd = self.frame_data(d, &f)?;
        let (rhs, lengths, measured_vertical) = (&fd.demand, &fd.lengths, fd.measured_vertical);
        let nc = fd.contact_columns.ncols() / 3;
        let mut bmat = DMatrix::zeros(k, nm + 3 * nc);
        bmat.columns_mut(nm, 3 * nc).copy_from(&fd.contact_columns);
        let (lower, upper) = self.bounds(prev, nc);
        let (dvec, xbar) = self.costs(prev, nc);
        let w = DVector::from_iterator(
            k,
            self.root_rows
                .iter()
                .map(|&r| self.options.row_weight(self.pipeline, r)),
        );
        let passes = if self.pipeline == Pipeline::Elastic {
            2
        } else {
            1
        };
        let mut around = prev.map_or_else(|| vec![0.05; nm], <[f64]>::to_vec);
        let mut solution = None;
        let mut lines = Vec::new();
        for _ in 0..passes {
            lines = self.lines(lengths, fibers, &around)?;
            let mut cc = rhs.clone();
            for (m, l) in lines.iter().enumerate() {
                self.fallbacks += l.fallbacks;
                for j in 0..k {
                    bmat[(j, m)] = l.slope * fd.arms[(j, m)];
                    cc[j] -= l.offset * fd.arms[(j, m)];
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
            if let Some(r) = self.recorded.as_mut() {
                r.push(qp.clone());
            }
            let (mut s, mu) = qp.solve_dual(self.warm_mu.as_deref(), 60);
            if s.converged {
                self.warm_mu = Some(mu);
            } else {
                let warm = self.warm.as_ref().filter(|w| w.len() == qp.lower.len());
                s = qp.solve(warm.map(Vec::as_slice));
                self.warm_mu = None;
            }
            around = s.x.rows(0, nm).iter().copied().collect();
            solution = Some(s);
        }
        let s = solution.expect("one pass");
        self.warm = Some((0..lower.len()).map(|i| s.x[i] <= lower[i]).collect());
        let reserve = self
            .root_rows
            .iter()
            .zip(s.residual.iter())
            .filter(|(r, _)| !**r)
            .map(|(_, x)| x.abs())
            .fold(0.0, f64::max);
        let activations: Vec<f64> = s.x.rows(0, nm).iter().copied().collect();
        let forces = lines
            .iter()
            .zip(&activations)
            .map(|(l, a)| l.offset + l.slope * a)
            .collect();
        let qp_vertical = weight * (0..nc).map(|c| s.x[nm + 3 * c + 2]).sum::<f64>();
        let ground = &fd.contact_columns * s.x.rows(nm, 3 * nc);
        let net = rhs.iter().zip(ground.iter()).map(|(d, g)| d - g).collect();
        let ground = fd
            .contacts
            .iter()
            .enumerate()
            .map(|(c, &(foot, body, point))| FootForce {
                foot,
                body,
                point: d.body_point(body, point),
                force: [0, 1, 2].map(|axis| weight * s.x[nm + 3 * c + axis]),
            })
            .collect();
        Ok(FrameSolution {
            activations,
            forces,
            residual: s.residual.iter().copied().collect(),
            demand: rhs.iter().copied().collect(),
            net,
            vertical_grf: measured_vertical.unwrap_or(qp_vertical),
            ground,
            converged: s.converged,
            reserve,
            lengths: fd.lengths,
            tangents: lines.iter().map(|l| l.tangent).collect(),
        })
    }
}
