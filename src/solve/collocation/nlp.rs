//! The trajectory problem's constraint values, exact sparse Jacobian and exact Hessian of the
//! Lagrangian, as IPOPT asks for them. Structure and values come from one traversal each, so
//! their orders cannot drift apart.
//!
//! Rows: per interval the activation (and fiber) defects; per node the equilibria (elastic),
//! the rate's upper and lower bounds, the joint rows and the root's rows.

use super::curves::Curves;
use super::dynamics::Elastic;
use super::problem::{FIBER_VELOCITY_WEIGHT, Tendon, Trajectory};
use crate::solve::ipopt::Nlp;

impl Trajectory<'_> {
    /// The node and the next one of interval `i`.
    fn ends(&self, i: usize) -> (usize, usize) {
        (i, (i + 1) % self.nodes.len())
    }

    fn per_interval(&self) -> usize {
        if self.elastic() {
            2 * self.muscles
        } else {
            self.muscles
        }
    }

    fn node_base(&self, k: usize) -> usize {
        self.defect_rows() + k * self.node_rows()
    }

    fn equilibrium_rows(&self) -> usize {
        if self.elastic() { self.muscles } else { 0 }
    }

    /// Row of the rate's upper (`which` 0) or lower (1) bound.
    fn rate_row(&self, k: usize, m: usize, which: usize) -> usize {
        self.node_base(k) + self.equilibrium_rows() + which * self.muscles + m
    }

    /// Row `j` of the balance: joint rows first, then the root's.
    fn balance_row(&self, k: usize, j: usize) -> usize {
        self.node_base(k) + self.equilibrium_rows() + 2 * self.muscles + j
    }

    fn elastic_node(&self, x: &[f64], k: usize) -> Vec<Elastic> {
        if !self.elastic() {
            return Vec::new();
        }
        (0..self.muscles)
            .map(|m| self.elastic_at(x, k, m))
            .collect()
    }

    fn vmax(&self, m: usize) -> f64 {
        match self.tendon {
            Tendon::Elastic(ms) => ms[m].params.max_contraction_velocity,
            Tendon::Rigid => 0.0,
        }
    }

    fn fiso(&self, m: usize) -> f64 {
        match self.tendon {
            Tendon::Elastic(ms) => ms[m].params.max_isometric_force,
            Tendon::Rigid => 0.0,
        }
    }

    /// Every Jacobian entry (row, column, value) in a fixed order.
    fn visit_jacobian(&self, x: &[f64], emit: &mut dyn FnMut(usize, usize, f64)) {
        let (nm, h) = (self.muscles, self.h);
        for i in 0..self.intervals() {
            let (k, j) = self.ends(i);
            let (li, lj) = (self.layout(k), self.layout(j));
            for m in 0..nm {
                let row = i * self.per_interval() + m;
                emit(row, li.a + m, -1.0);
                emit(row, li.u + m, -0.5 * h);
                emit(row, lj.a + m, 1.0);
                emit(row, lj.u + m, -0.5 * h);
                if self.elastic() {
                    let (row, w) = (row + nm, -0.5 * h * self.vmax(m));
                    emit(row, li.l + m, -1.0);
                    emit(row, li.v + m, w);
                    emit(row, lj.l + m, 1.0);
                    emit(row, lj.v + m, w);
                }
            }
        }
        for (k, node) in self.nodes.iter().enumerate() {
            let lay = self.layout(k);
            let el = self.elastic_node(x, k);
            for (m, e) in el.iter().enumerate() {
                let (row, g) = (self.node_base(k) + m, e.equilibrium.grad);
                emit(row, lay.a + m, g[0]);
                emit(row, lay.l + m, g[1]);
                emit(row, lay.v + m, g[2]);
            }
            for m in 0..nm {
                // rate - bound(a), for the upper and the lower bound.
                for (which, b) in self.rate_bounds(x, k, m).iter().enumerate() {
                    let row = self.rate_row(k, m, which);
                    emit(row, lay.a + m, -b.1);
                    emit(row, lay.u + m, 1.0);
                }
            }
            for j in 0..self.rows {
                let row = self.balance_row(k, j);
                for &(m, arm) in &node.arms[j] {
                    match self.line(k, m) {
                        Some((slope, _)) => emit(row, lay.a + m, arm * slope),
                        None => emit(row, lay.l + m, arm * self.fiso(m) * el[m].tendon.grad[1]),
                    }
                }
                emit(row, lay.r + j, 1.0);
                for &(c, col) in &node.contact_columns[j] {
                    emit(row, lay.c + c, col);
                }
            }
            for (j, cols) in node.root_contact_columns.iter().enumerate() {
                let row = self.balance_row(k, self.rows + j);
                for &(c, col) in cols {
                    emit(row, lay.c + c, col);
                }
            }
        }
    }

    fn values(&self, x: &[f64], g: &mut [f64]) {
        let (nm, h) = (self.muscles, self.h);
        for i in 0..self.intervals() {
            let (k, j) = self.ends(i);
            let (li, lj) = (self.layout(k), self.layout(j));
            for m in 0..nm {
                let row = i * self.per_interval() + m;
                g[row] = x[lj.a + m] - x[li.a + m] - 0.5 * h * (x[li.u + m] + x[lj.u + m]);
                if self.elastic() {
                    g[row + nm] = x[lj.l + m]
                        - x[li.l + m]
                        - 0.5 * h * self.vmax(m) * (x[li.v + m] + x[lj.v + m]);
                }
            }
        }
        for (k, node) in self.nodes.iter().enumerate() {
            let lay = self.layout(k);
            for (m, e) in self.elastic_node(x, k).iter().enumerate() {
                g[self.node_base(k) + m] = e.equilibrium.value;
            }
            for m in 0..nm {
                for (which, b) in self.rate_bounds(x, k, m).iter().enumerate() {
                    g[self.rate_row(k, m, which)] = x[lay.u + m] - b.0;
                }
            }
            let tension = self.tensions(x, k);
            for j in 0..self.rows {
                let muscles: f64 = node.arms[j].iter().map(|&(m, arm)| arm * tension[m]).sum();
                let ground = contact_sum(&node.contact_columns[j], &x[lay.c..]);
                g[self.balance_row(k, j)] = muscles + ground + x[lay.r + j] - node.demand[j];
            }
            for (j, cols) in node.root_contact_columns.iter().enumerate() {
                g[self.balance_row(k, self.rows + j)] =
                    contact_sum(cols, &x[lay.c..]) - node.root_target[j];
            }
        }
    }

    /// Every Hessian entry (row >= column) in a fixed order: per node, each muscle's block
    /// over (a, da/dt, l~, v~), then the reserves' and contacts' diagonals.
    fn visit_hessian(
        &self,
        x: &[f64],
        obj: f64,
        lambda: &[f64],
        emit: &mut dyn FnMut(usize, usize, f64),
    ) {
        let nm = self.muscles;
        for (k, node) in self.nodes.iter().enumerate() {
            let lay = self.layout(k);
            let el = self.elastic_node(x, k);
            // Balance multipliers seen by each muscle's tension.
            let mut pull = vec![0.0; nm];
            for j in 0..self.rows {
                let nu = lambda[self.balance_row(k, j)];
                for &(m, arm) in &node.arms[j] {
                    pull[m] += nu * arm;
                }
            }
            for m in 0..nm {
                // Block over (a, da/dt, l, v): the defects are linear.
                let mut b = [[0.0; 4]; 4];
                let effort = self.effort(x, k, m).2;
                b[0][0] = obj * effort[0][0];
                b[1][1] = obj * effort[1][1];
                for (which, bound) in self.rate_bounds(x, k, m).iter().enumerate() {
                    b[0][0] -= lambda[self.rate_row(k, m, which)] * bound.2;
                }
                let (ia, iu, il, iv) = (lay.a + m, lay.u + m, lay.l + m, lay.v + m);
                emit(ia, ia, b[0][0]);
                emit(iu, iu, b[1][1]);
                if self.curves == Curves::DeGrooteFregly2016 {
                    emit(iu, ia, obj * effort[1][0]);
                }
                if let Some(e) = el.get(m) {
                    b[3][3] += 2.0 * obj * FIBER_VELOCITY_WEIGHT;
                    let mu = lambda[self.node_base(k) + m];
                    let map = [0, 2, 3];
                    let h = &e.equilibrium.hess;
                    // The equilibrium is linear in a: its (a, a) entry is zero.
                    for (p, &bp) in map.iter().enumerate().skip(1) {
                        for (q, &bq) in map.iter().enumerate() {
                            b[bp][bq] += mu * h[p][q];
                        }
                    }
                    b[2][2] += pull[m] * self.fiso(m) * e.tendon.hess[1][1];
                    for (row, col, v) in [
                        (il, ia, b[2][0]),
                        (il, il, b[2][2]),
                        (iv, ia, b[3][0]),
                        (iv, il, b[3][2]),
                        (iv, iv, b[3][3]),
                    ] {
                        emit(row, col, v);
                    }
                }
            }
            for j in 0..self.rows {
                emit(lay.r + j, lay.r + j, 2.0 * obj * self.row_weight[j]);
            }
            for i in 0..3 * node.contacts {
                emit(lay.c + i, lay.c + i, 2.0 * obj * self.contact_weight(i));
            }
        }
    }
}

/// sum over a row's contact columns of column times contact variable.
fn contact_sum(cols: &[(usize, f64)], contacts: &[f64]) -> f64 {
    cols.iter().map(|&(c, col)| col * contacts[c]).sum()
}

impl Nlp for Trajectory<'_> {
    fn variables(&self) -> usize {
        Trajectory::variables(self)
    }

    fn variable_scaling(&self) -> Option<Vec<f64>> {
        self.fiber_scaling()
    }

    fn constraints(&self) -> usize {
        Trajectory::constraints(self)
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.variable_bounds();
        let m = Trajectory::constraints(self);
        let (mut gl, mut gu) = (vec![0.0; m], vec![0.0; m]);
        for k in 0..self.nodes.len() {
            for j in 0..self.muscles {
                gl[self.rate_row(k, j, 0)] = f64::NEG_INFINITY;
                gu[self.rate_row(k, j, 1)] = f64::INFINITY;
            }
        }
        (lo, hi, gl, gu)
    }

    fn start(&self) -> Vec<f64> {
        self.start.clone()
    }

    fn objective(&self, x: &[f64]) -> f64 {
        Trajectory::objective(self, x)
    }

    fn gradient(&self, x: &[f64], grad: &mut [f64]) {
        Trajectory::gradient(self, x, grad)
    }

    fn constraint_values(&self, x: &[f64], g: &mut [f64]) {
        self.values(x, g)
    }

    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        let mut s = Vec::new();
        self.visit_jacobian(&self.start, &mut |r, c, _| s.push((r, c)));
        s
    }

    fn jacobian_values(&self, x: &[f64], values: &mut [f64]) {
        let mut k = 0;
        self.visit_jacobian(x, &mut |_, _, v| {
            values[k] = v;
            k += 1;
        });
    }

    fn hessian_structure(&self) -> Option<Vec<(usize, usize)>> {
        let lambda = vec![0.0; Trajectory::constraints(self)];
        let mut s = Vec::new();
        self.visit_hessian(&self.start, 1.0, &lambda, &mut |r, c, _| s.push((r, c)));
        Some(s)
    }

    fn hessian_values(&self, x: &[f64], obj: f64, lambda: &[f64], values: &mut [f64]) {
        let mut k = 0;
        self.visit_hessian(x, obj, lambda, &mut |_, _, v| {
            values[k] = v;
            k += 1;
        });
    }
}
