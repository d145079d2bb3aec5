//! The muscle-redundancy problem over a whole motion as one NLP (De Groote et al. 2016; Moco's
//! MocoInverse, Dembia et al. 2020), by trapezoidal collocation on the reference's frames.
//!
//! Per node k: activation a (a state) and w in [0, 1] (a control) per muscle, the rate
//! da/dt = lo(a) + w (hi(a) - lo(a)) within what excitations in [a_min, 1] give
//! (`dynamics::rate`); for the elastic pipeline also the normalised fiber length l~ (a state)
//! and velocity v~ (its derivative, a control); a reserve per joint row; the feet's contact
//! forces (walks, in body weights). Constraints:
//! - a_{k+1} - a_k = h/2 (da/dt_k + da/dt_{k+1}), and the same for l~ with dl~/dt = v_max v~;
//! - elastic: Millard's equilibrium f_T = (a f_L f_V + f_PE + beta v~) cos(phi) at every node;
//! - the balance sum_m arms_m tension_m + contacts + reserve = demand at every joint row and
//!   node, the tension
//!   F_iso f_T(l~) (elastic) or MuJoCo's gain a + bias (rigid);
//! - on the root's rows, which no muscle acts on, contacts = demand - the least residual that
//!   any ground reaction leaves there (found first, per frame: see `collocation`), so the root's
//!   residuals, large where a walk is not dynamically consistent, stay out of the cost, where
//!   their size would swamp IPOPT's scaling of the muscles' terms;
//! - on a periodic reference the last node's interval closes onto the first.
//!
//! Cost per node: sum a^2 (the KU Leuven solver's, and the per-frame QP's), the QP's reserve and
//! contact weights, and small squares of the controls: (10 ms da/dt)^2 and 1e-3 v~^2. Those
//! remove trapezoidal collocation's null mode, a node-to-node zigzag of a control that the
//! defects do not see. With DeGrooteFregly2016 muscles the activation terms are MocoInverse's
//! instead: a^2 + e^2, the excitation e a function of (a, da/dt) through that class's
//! activation dynamics, and on a reference that does not repeat the first node's excitation
//! equals its activation (Moco's `MocoInitialActivationGoal`: da/dt = 0 there, a row per muscle
//! after the nodes' rows). Rigid is the same problem without the fiber states, so the two
//! pipelines differ in the tendon only.

use super::curves::Curves;
use super::dynamics::{self, Elastic, Second, elastic};
use super::fixed::Line;
use crate::muscle::degroote;
use crate::muscle::millard::Millard;

/// Weight of the normalised fiber velocity's square, against an excitation's square.
pub const FIBER_VELOCITY_WEIGHT: f64 = 1e-3;

/// Weight of the activation rate's square (s^2), against an activation's square.
pub const RATE_WEIGHT: f64 = 1e-4;

/// One node's data (from `frame::Redundancy::frame_data`).
#[derive(Debug, Clone, Default)]
pub struct Node {
    /// Per joint row: what muscles and the reserve must supply (the ground's part taken off).
    pub demand: Vec<f64>,
    /// Sparse arms: per joint row, (muscle, generalised force per newton of tension).
    pub arms: Vec<Vec<(usize, f64)>>,
    /// Per joint row, then per root row: (contact variable, generalised force per unit).
    pub contact_columns: Vec<Vec<(usize, f64)>>,
    pub root_contact_columns: Vec<Vec<(usize, f64)>>,
    /// Per root row: what the contacts must supply there.
    pub root_target: Vec<f64>,
    /// Number of contact points (three variables each: x, y, z in body weights).
    pub contacts: usize,
    /// MTU lengths (m) and lengthening speeds (m/s) per muscle.
    pub mtu_length: Vec<f64>,
    pub mtu_velocity: Vec<f64>,
    /// The root rows' residuals (what the ground leaves), and a recorded trial's measured
    /// vertical load (N).
    pub root_residual: Vec<f64>,
    pub measured_vertical: Option<f64>,
    /// Inverse dynamics (less any measured loads) on every row, as the per-frame result has it.
    pub inverse_dynamics: Vec<f64>,
    /// Rigid: tension = slope a + offset (N), per muscle.
    pub rigid_line: Vec<(f64, f64)>,
    /// Elastic: the muscles without a fiber state of their own (`fixed`), per muscle.
    pub millard_line: Vec<Option<Line>>,
}

/// How each muscle turns its states into tension.
pub enum Tendon<'a> {
    Rigid,
    Elastic(&'a [Millard]),
}

/// The whole NLP's data.
pub struct Trajectory<'a> {
    pub nodes: Vec<Node>,
    pub muscles: usize,
    pub rows: usize,
    pub h: f64,
    pub periodic: bool,
    pub tendon: Tendon<'a>,
    /// The elastic muscles' class: curves, fiber range and activation dynamics.
    pub curves: Curves,
    /// (tau_act, tau_deact) per muscle.
    pub tau: Vec<[f64; 2]>,
    /// Activation bounds per muscle (the lower one also the least excitation).
    pub activation_bounds: Vec<(f64, f64)>,
    /// Cost weight of each joint row's reserve squared.
    pub row_weight: Vec<f64>,
    /// Root rows.
    pub root_rows: usize,
    /// Cost weights of a contact variable's square: tangential (x, y), normal (z).
    pub contact_weight: [f64; 2],
    /// Node offsets into the variable vector (nodes + 1 entries).
    pub(super) offset: Vec<usize>,
    pub(super) start: Vec<f64>,
}

/// Where a node's variables lie.
#[derive(Debug, Clone, Copy)]
pub(super) struct Layout {
    pub a: usize,
    /// w: where da/dt lies between its bounds (`dynamics::rate`).
    pub w: usize,
    /// l~ and v~ (elastic only).
    pub l: usize,
    pub v: usize,
    pub r: usize,
    pub c: usize,
}

impl<'a> Trajectory<'a> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        nodes: Vec<Node>,
        h: f64,
        periodic: bool,
        tendon: Tendon<'a>,
        curves: Curves,
        tau: Vec<[f64; 2]>,
        activation_bounds: Vec<(f64, f64)>,
        row_weight: Vec<f64>,
        root_rows: usize,
        contact_weight: [f64; 2],
    ) -> Trajectory<'a> {
        let muscles = tau.len();
        let rows = row_weight.len();
        let mut t = Trajectory {
            nodes,
            muscles,
            rows,
            h,
            periodic,
            tendon,
            curves,
            tau,
            activation_bounds,
            row_weight,
            root_rows,
            contact_weight,
            offset: Vec::new(),
            start: Vec::new(),
        };
        let mut off = vec![0];
        for n in &t.nodes {
            off.push(off.last().unwrap() + t.states_per_muscle() * muscles + rows + 3 * n.contacts);
        }
        t.offset = off;
        t.start = t.initial_guess();
        t
    }

    pub fn elastic(&self) -> bool {
        matches!(self.tendon, Tendon::Elastic(_))
    }

    fn states_per_muscle(&self) -> usize {
        if self.elastic() { 4 } else { 2 }
    }

    pub(super) fn layout(&self, k: usize) -> Layout {
        let (nm, o) = (self.muscles, self.offset[k]);
        let e = self.elastic();
        let r = o + if e { 4 * nm } else { 2 * nm };
        Layout {
            a: o,
            w: o + nm,
            l: o + 2 * nm,
            v: o + 3 * nm,
            r,
            c: r + self.rows,
        }
    }

    pub fn variables(&self) -> usize {
        *self.offset.last().unwrap()
    }

    /// Intervals (k, next node): N - 1, or N when periodic.
    pub(super) fn intervals(&self) -> usize {
        let n = self.nodes.len();
        if self.periodic { n } else { n - 1 }
    }

    /// Rows of the constraint vector: per interval the activation (and fiber) defects, then per
    /// node the equilibria (elastic) and the balance rows, then the rows that start a
    /// non-periodic DeGrooteFregly2016 solve at rest (`rest_rows`).
    pub(super) fn defect_rows(&self) -> usize {
        self.intervals() * self.muscles * (self.states_per_muscle() / 2)
    }

    pub(super) fn node_rows(&self) -> usize {
        (if self.elastic() { self.muscles } else { 0 }) + self.rows + self.root_rows
    }

    /// da/dt = 0 at the first node, per muscle: MocoInverse's initial-activation goal, on a
    /// reference that does not repeat, with DeGrooteFregly2016 muscles.
    pub(super) fn rest_rows(&self) -> usize {
        if !self.periodic && self.curves == Curves::DeGrooteFregly2016 {
            self.muscles
        } else {
            0
        }
    }

    pub fn constraints(&self) -> usize {
        self.defect_rows() + self.nodes.len() * self.node_rows() + self.rest_rows()
    }

    /// Muscle `m`'s tension at node `k` as a line in activation, where it is one (every rigid
    /// muscle; the elastic muscles without a fiber state).
    pub(super) fn line(&self, k: usize, m: usize) -> Option<(f64, f64)> {
        let node = &self.nodes[k];
        match self.tendon {
            Tendon::Rigid => Some(node.rigid_line[m]),
            Tendon::Elastic(_) => node.millard_line[m].map(|l| (l.slope, l.offset)),
        }
    }

    /// The elastic muscle's functions at node `k`, muscle `m`. A muscle on a line has no
    /// tendon function, and in place of the equilibrium: on a rigid tendon its fiber length is
    /// the path's (l~ - fiber = 0); held by a slack node's clamp, its fiber holds still
    /// (v~ = 0) at the length it came to. Holding it at its minimum length instead (OpenSim's
    /// clamp) fixed its length on consecutive nodes, where the trapezoidal rule's alternating
    /// velocity mode is then pinned at both ends of the run: MM240-2D's LTpT_R12 clamps were
    /// locally infeasible that way (docs/method.md).
    pub(super) fn elastic_at(&self, x: &[f64], k: usize, m: usize) -> Elastic {
        let Tendon::Elastic(ms) = self.tendon else {
            unreachable!("elastic only")
        };
        let lay = self.layout(k);
        if let Some(line) = self.nodes[k].millard_line[m] {
            let zero = Second {
                value: 0.0,
                grad: [0.0; 3],
                hess: [[0.0; 3]; 3],
            };
            let equilibrium = if line.held {
                Second {
                    value: x[lay.v + m],
                    grad: [0.0, 0.0, 1.0],
                    ..zero
                }
            } else {
                Second {
                    value: x[lay.l + m] - line.fiber,
                    grad: [0.0, 1.0, 0.0],
                    ..zero
                }
            };
            return Elastic {
                equilibrium,
                tendon: zero,
            };
        }
        elastic(
            &ms[m],
            self.curves,
            self.nodes[k].mtu_length[m],
            x[lay.a + m],
            x[lay.l + m],
            x[lay.v + m],
        )
    }

    /// The start: low activation held still, the fiber on a rigid tendon, no reserves.
    fn initial_guess(&self) -> Vec<f64> {
        let mut x = vec![0.0; self.variables()];
        let n = self.nodes.len();
        for k in 0..n {
            let lay = self.layout(k);
            for m in 0..self.muscles {
                let a = self.activation_bounds[m].0.max(0.05);
                x[lay.a + m] = a;
                x[lay.w + m] = self.fraction_for_rate(a, m, 0.0);
            }
            if let Tendon::Elastic(ms) = self.tendon {
                for (m, mus) in ms.iter().enumerate() {
                    x[lay.l + m] = match self.nodes[k].millard_line[m] {
                        Some(line) => line.fiber,
                        None => self.fiber_at_slack(mus, self.nodes[k].mtu_length[m]),
                    };
                }
            }
        }
        if let Tendon::Elastic(ms) = self.tendon {
            for k in 0..n {
                let (prev, next) = match (k, self.periodic) {
                    (0, false) => (0, 1.min(n - 1)),
                    (k, false) if k == n - 1 => (k - 1, k),
                    (k, _) => ((k + n - 1) % n, (k + 1) % n),
                };
                let span = self.h
                    * (if self.periodic || (k > 0 && k < n - 1) {
                        2.0
                    } else {
                        1.0
                    });
                for (m, mus) in ms.iter().enumerate() {
                    let (lp, ln) = (x[self.layout(prev).l + m], x[self.layout(next).l + m]);
                    let v = (ln - lp) / span / mus.params.max_contraction_velocity;
                    x[self.layout(k).v + m] = v.clamp(-0.9, 0.9);
                }
            }
        }
        self.close_reserves(&mut x);
        x
    }

    /// Reserves that close each joint row at `x`: a feasible point for the rows with the
    /// largest values, whose cost IPOPT then trades for muscles and contacts.
    fn close_reserves(&self, x: &mut [f64]) {
        for k in 0..self.nodes.len() {
            let tension = self.tensions(x, k);
            let (node, lay) = (&self.nodes[k], self.layout(k));
            for j in 0..self.rows {
                let muscles: f64 = node.arms[j].iter().map(|&(m, arm)| arm * tension[m]).sum();
                let ground: f64 = node.contact_columns[j]
                    .iter()
                    .map(|&(c, col)| col * x[lay.c + c])
                    .sum();
                x[lay.r + j] = node.demand[j] - muscles - ground;
            }
        }
    }

    /// Starts the elastic problem from the rigid one's solution `x_rigid` (same nodes): its
    /// controls w (the same fraction of each muscle's rate range; the same rate, mapped into
    /// [0, 1] at the elastic activation, started many muscles on a bound, and subject02's
    /// Millard2012 elastic solve did not converge in 1,000 iterations, against 650 so) and
    /// contacts, and per muscle the state that pulls with the rigid solution's
    /// tension: the tendon at that force (the inverse tendon curve), the fiber taking up the
    /// rest of the MTU, its velocity by differences, and the activation that balances them.
    /// The two muscles' passive curves differ, so the rigid activations alone would leave the
    /// joints' balance far off.
    pub fn start_from(&mut self, rigid: &Trajectory<'_>, x_rigid: &[f64]) {
        let Tendon::Elastic(ms) = self.tendon else {
            return;
        };
        let mut x = self.start.clone();
        let n = self.nodes.len();
        for (k, node) in self.nodes.iter().enumerate() {
            let (to, from) = (self.layout(k), rigid.layout(k));
            let tension = rigid.tensions(x_rigid, k);
            for (m, mus) in ms.iter().enumerate() {
                if let Some(line) = node.millard_line[m] {
                    x[to.l + m] = line.fiber;
                    continue;
                }
                let p = &mus.params;
                let force = (tension[m] / p.max_isometric_force).max(0.0);
                let tendon = self.curves.tendon_length_at(mus, force);
                x[to.l + m] = self.fiber_for_tendon(mus, node.mtu_length[m], tendon);
            }
            let nc = 3 * node.contacts;
            x[to.c..to.c + nc].copy_from_slice(&x_rigid[from.c..from.c + nc]);
        }
        for k in 0..n {
            let (prev, next, span) = match (self.periodic, k) {
                (true, _) => ((k + n - 1) % n, (k + 1) % n, 2.0),
                (false, 0) => (0, 1, 1.0),
                (false, k) if k == n - 1 => (k - 1, k, 1.0),
                (false, k) => (k - 1, k + 1, 2.0),
            };
            let lay = self.layout(k);
            let tension = rigid.tensions(x_rigid, k);
            for (m, mus) in ms.iter().enumerate() {
                let dl = x[self.layout(next).l + m] - x[self.layout(prev).l + m];
                let v = dl / (span * self.h * mus.params.max_contraction_velocity);
                x[lay.v + m] = v.clamp(-0.9, 0.9);
                let lo = self.activation_bounds[m].0;
                if let Some((slope, offset)) = self.line(k, m) {
                    let a = if slope > 1e-9 {
                        (tension[m] - offset) / slope
                    } else {
                        lo
                    };
                    x[lay.a + m] = a.clamp(lo, 1.0);
                    x[lay.w + m] = x_rigid[rigid.layout(k).w + m];
                    continue;
                }
                // The activation that balances the tendon at this fiber state (the
                // equilibrium is affine in a).
                let at = elastic(
                    mus,
                    self.curves,
                    self.nodes[k].mtu_length[m],
                    0.0,
                    x[lay.l + m],
                    x[lay.v + m],
                );
                let slope = -at.equilibrium.grad[0];
                let a = if slope > 1e-9 {
                    at.equilibrium.value / slope
                } else {
                    lo
                };
                x[lay.a + m] = a.clamp(lo, 1.0);
                x[lay.w + m] = x_rigid[rigid.layout(k).w + m];
            }
        }
        self.close_reserves(&mut x);
        self.start = x;
    }

    /// Scales of the fiber states for IPOPT: l~ in units of the tendon's strain at Fiso
    /// (l_ts e0 / l_opt), so that the tendon's stiffness is O(1) in them however stiff the
    /// tendon (in l~ itself the equilibrium's slope grows as the compliance goes to zero). The
    /// fiber velocities stay unscaled: scaled alike, the stiffened solves took more iterations.
    pub(super) fn fiber_scaling(&self) -> Option<Vec<f64>> {
        let Tendon::Elastic(ms) = self.tendon else {
            return None;
        };
        let mut xs = vec![1.0; self.variables()];
        for k in 0..self.nodes.len() {
            let lay = self.layout(k);
            for (m, mus) in ms.iter().enumerate() {
                if self.nodes[k].millard_line[m].is_some() {
                    continue;
                }
                let p = &mus.params;
                let strain =
                    p.tendon_slack_length * p.curves.tendon_force_length.strain_at_one_norm_force;
                let s = p.optimal_fiber_length / strain;
                xs[lay.l + m] = s;
            }
        }
        Some(xs)
    }

    /// x_l, x_u.
    pub(super) fn variable_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let nv = self.variables();
        let (mut lo, mut hi) = (vec![f64::NEG_INFINITY; nv], vec![f64::INFINITY; nv]);
        for (k, node) in self.nodes.iter().enumerate() {
            let lay = self.layout(k);
            for c in 0..node.contacts {
                // Normal force at least zero; tangents free.
                lo[lay.c + 3 * c + 2] = 0.0;
            }
            for m in 0..self.muscles {
                let (a0, a1) = self.activation_bounds[m];
                (lo[lay.a + m], hi[lay.a + m]) = (a0, a1);
                (lo[lay.w + m], hi[lay.w + m]) = (0.0, 1.0);
            }
            if let Tendon::Elastic(ms) = self.tendon {
                for (m, mus) in ms.iter().enumerate() {
                    (lo[lay.l + m], hi[lay.l + m]) =
                        self.curves.fiber_bounds(mus, node.mtu_length[m]);
                    (lo[lay.v + m], hi[lay.v + m]) = (-1.0, 1.0);
                }
            }
        }
        (lo, hi)
    }

    /// Muscle `m`'s activation cost at node `k` as a function of (a, w): value, gradient and
    /// Hessian (see the module doc), from the cost in (a, da/dt) by the chain rule.
    pub(super) fn effort(&self, x: &[f64], k: usize, m: usize) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        let a = x[self.layout(k).a + m];
        let r = self.rate(x, k, m);
        let (f, g, h) = self.effort_in_rate(a, r.value, m);
        // F(a, w) = f(a, u(a, w)).
        let (ua, uw) = (r.grad[0], r.grad[1]);
        let grad = [g[0] + g[1] * ua, g[1] * uw];
        let aa = h[0][0] + 2.0 * h[0][1] * ua + h[1][1] * ua * ua + g[1] * r.hess[0][0];
        let aw = (h[0][1] + h[1][1] * ua) * uw + g[1] * r.hess[0][1];
        let ww = h[1][1] * uw * uw;
        (f, grad, [[aa, aw], [aw, ww]])
    }

    /// The activation cost as a function of (a, da/dt).
    fn effort_in_rate(&self, a: f64, u: f64, m: usize) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        match self.curves {
            Curves::Millard2012 => (
                a * a + RATE_WEIGHT * u * u,
                [2.0 * a, 2.0 * RATE_WEIGHT * u],
                [[2.0, 0.0], [0.0, 2.0 * RATE_WEIGHT]],
            ),
            Curves::DeGrooteFregly2016 => {
                let lo = self.activation_bounds[m].0;
                let (e, g, h) = degroote::excitation_of_rate(a, u, self.tau[m], lo);
                let cross = 2.0 * (g[0] * g[1] + e * h[0][1]);
                (
                    a * a + e * e,
                    [2.0 * (a + e * g[0]), 2.0 * e * g[1]],
                    [
                        [2.0 * (1.0 + g[0] * g[0] + e * h[0][0]), cross],
                        [cross, 2.0 * (g[1] * g[1] + e * h[1][1])],
                    ],
                )
            }
        }
    }

    pub(super) fn objective(&self, x: &[f64]) -> f64 {
        let mut f = 0.0;
        for (k, node) in self.nodes.iter().enumerate() {
            let lay = self.layout(k);
            f += (0..self.muscles)
                .map(|m| self.effort(x, k, m).0)
                .sum::<f64>();
            if self.elastic() {
                f += FIBER_VELOCITY_WEIGHT
                    * x[lay.v..lay.v + self.muscles]
                        .iter()
                        .map(|v| v * v)
                        .sum::<f64>();
            }
            for j in 0..self.rows {
                f += self.row_weight[j] * x[lay.r + j].powi(2);
            }
            for i in 0..3 * node.contacts {
                f += self.contact_weight(i) * x[lay.c + i].powi(2);
            }
        }
        f
    }

    pub(super) fn contact_weight(&self, i: usize) -> f64 {
        self.contact_weight[usize::from(i % 3 == 2)]
    }

    pub(super) fn gradient(&self, x: &[f64], g: &mut [f64]) {
        g.fill(0.0);
        for (k, node) in self.nodes.iter().enumerate() {
            let lay = self.layout(k);
            for m in 0..self.muscles {
                [g[lay.a + m], g[lay.w + m]] = self.effort(x, k, m).1;
                if self.elastic() {
                    g[lay.v + m] = 2.0 * FIBER_VELOCITY_WEIGHT * x[lay.v + m];
                }
            }
            for j in 0..self.rows {
                g[lay.r + j] = 2.0 * self.row_weight[j] * x[lay.r + j];
            }
            for i in 0..3 * node.contacts {
                g[lay.c + i] = 2.0 * self.contact_weight(i) * x[lay.c + i];
            }
        }
    }

    /// Each muscle's tension (N) at node `k`.
    pub fn tensions(&self, x: &[f64], k: usize) -> Vec<f64> {
        let lay = self.layout(k);
        (0..self.muscles)
            .map(|m| match (self.line(k, m), &self.tendon) {
                (Some((s, o)), _) => s * x[lay.a + m] + o,
                (None, Tendon::Elastic(ms)) => {
                    ms[m].params.max_isometric_force * self.elastic_at(x, k, m).tendon.value
                }
                (None, Tendon::Rigid) => unreachable!("every rigid muscle is a line"),
            })
            .collect()
    }

    /// The activation rate da/dt at node `k`, muscle `m`, as a function of (a, w).
    pub(super) fn rate(&self, x: &[f64], k: usize, m: usize) -> Second<2> {
        let lay = self.layout(k);
        dynamics::rate(self.rate_bounds_at(x[lay.a + m], m), x[lay.w + m])
    }

    /// The w that gives muscle `m` at activation `a` the rate `rate` (within its bounds).
    fn fraction_for_rate(&self, a: f64, m: usize, rate: f64) -> f64 {
        dynamics::rate_fraction(self.rate_bounds_at(a, m), rate)
    }

    fn rate_bounds_at(&self, a: f64, m: usize) -> [(f64, f64, f64); 2] {
        self.curves
            .rate_bounds(a, self.tau[m], self.activation_bounds[m].0)
    }

    /// The normalised fiber length that leaves the tendon at normalised length `tendon`,
    /// within the fiber's bounds at that MTU length.
    fn fiber_for_tendon(&self, m: &Millard, mtu_length: f64, tendon: f64) -> f64 {
        let p = &m.params;
        let along = (mtu_length - p.tendon_slack_length * tendon)
            .max(self.curves.min_fiber_length_along_tendon(m));
        let h = m.pennation.height;
        let (lo, hi) = self.curves.fiber_bounds(m, mtu_length);
        ((along * along + h * h).sqrt() / p.optimal_fiber_length).clamp(lo, hi)
    }

    /// The normalised fiber length with the tendon at its slack length.
    pub(super) fn fiber_at_slack(&self, m: &Millard, mtu_length: f64) -> f64 {
        self.fiber_for_tendon(m, mtu_length, 1.0)
    }
}
