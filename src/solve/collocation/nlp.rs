//! The trajectory problem's constraint values, exact sparse Jacobian and exact Hessian of the
//! Lagrangian, as IPOPT asks for them. Structure and values come from one traversal each, so
//! their orders cannot drift apart.
//!
//! Rows, all equalities: per interval the activation (and fiber) defects; per node the
//! equilibria (elastic), the joint rows and the root's rows; then the rest rows, if any.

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

    /// Row `j` of the balance: joint rows first, then the root's.
    fn balance_row(&self, k: usize, j: usize) -> usize {
        self.node_base(k) + self.equilibrium_rows() + j
    }

    /// Muscle `m`'s row holding it at rest at the first node (`rest_rows`).
    fn rest_row(&self, m: usize) -> usize {
        self.node_base(self.nodes.len()) + m
    }

    /// What multiplies the Hessian of muscle `m`'s rate at node `k` in the Lagrangian: the
    /// defects of the intervals on either side (-h/2 each) and the rest row.
    fn rate_multiplier(&self, lambda: &[f64], k: usize, m: usize) -> f64 {
        let n = self.nodes.len();
        let defect = |i: usize| lambda[i * self.per_interval() + m];
        // On the Hessian's path for every muscle and node: no allocation.
        let mut defects = 0.0;
        if k < self.intervals() {
            defects += defect(k);
        }
        if k > 0 {
            defects += defect(k - 1);
        } else if self.periodic && n > 1 {
            defects += defect(n - 1);
        }
        let rest = if k == 0 && self.rest_rows() > 0 {
            lambda[self.rest_row(m)]
        } else {
            0.0
        };
        -0.5 * self.h * defects + rest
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

    /// Constraint row `row` in words, naming its muscle from `names` (by muscle index).
    pub(super) fn describe_row(&self, row: usize, names: &[String]) -> String {
        let name = |m: usize| names.get(m).map_or("?", String::as_str).to_owned();
        let (nm, n) = (self.muscles, self.nodes.len());
        if row < self.defect_rows() {
            let (i, r) = (row / self.per_interval(), row % self.per_interval());
            let (k, j) = self.ends(i);
            let what = if r < nm { "activation" } else { "fiber" };
            return format!(
                "{what} defect of {} between nodes {k} and {j}",
                name(r % nm)
            );
        }
        let r = row - self.defect_rows();
        if r >= n * self.node_rows() {
            return format!("rest row of {} at node 0", name(r - n * self.node_rows()));
        }
        let (k, r) = (r / self.node_rows(), r % self.node_rows());
        if r < self.equilibrium_rows() {
            return format!("equilibrium of {} at node {k}", name(r));
        }
        let j = r - self.equilibrium_rows();
        if j < self.rows {
            format!("balance of joint row {j} at node {k}")
        } else {
            format!("balance of root row {} at node {k}", j - self.rows)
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
                let (rk, rj) = (self.rate(x, k, m), self.rate(x, j, m));
                emit(row, li.a + m, -1.0 - 0.5 * h * rk.grad[0]);
                emit(row, li.w + m, -0.5 * h * rk.grad[1]);
                emit(row, lj.a + m, 1.0 - 0.5 * h * rj.grad[0]);
                emit(row, lj.w + m, -0.5 * h * rj.grad[1]);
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
        let first = self.layout(0);
        for m in 0..self.rest_rows() {
            let r = self.rate(x, 0, m);
            emit(self.rest_row(m), first.a + m, r.grad[0]);
            emit(self.rest_row(m), first.w + m, r.grad[1]);
        }
    }

    fn values(&self, x: &[f64], g: &mut [f64]) {
        let (nm, h) = (self.muscles, self.h);
        for i in 0..self.intervals() {
            let (k, j) = self.ends(i);
            let (li, lj) = (self.layout(k), self.layout(j));
            for m in 0..nm {
                let row = i * self.per_interval() + m;
                let rates = self.rate(x, k, m).value + self.rate(x, j, m).value;
                g[row] = x[lj.a + m] - x[li.a + m] - 0.5 * h * rates;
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
        for m in 0..self.rest_rows() {
            g[self.rest_row(m)] = self.rate(x, 0, m).value;
        }
    }

    /// Every Hessian entry (row >= column) in a fixed order: per node, each muscle's block
    /// over (a, w, l~, v~), then the reserves' and contacts' diagonals.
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
                // Block over (a, w, l, v): the fiber defects are linear; the activation
                // defects are through the rate, nonlinear in (a, w).
                let mut b = [[0.0; 4]; 4];
                let effort = self.effort(x, k, m).2;
                let (rate, c) = (self.rate(x, k, m), self.rate_multiplier(lambda, k, m));
                b[0][0] = obj * effort[0][0] + c * rate.hess[0][0];
                b[1][0] = obj * effort[1][0] + c * rate.hess[1][0];
                b[1][1] = obj * effort[1][1];
                let (ia, iw, il, iv) = (lay.a + m, lay.w + m, lay.l + m, lay.v + m);
                emit(ia, ia, b[0][0]);
                emit(iw, iw, b[1][1]);
                emit(iw, ia, b[1][0]);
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
        (lo, hi, vec![0.0; m], vec![0.0; m])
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

#[cfg(test)]
mod tests {
    use super::super::curves::Curves;
    use super::super::fixed::Line;
    use super::super::problem::{Node, Tendon, Trajectory};
    use crate::muscle::millard::{Millard, MillardParams};
    use crate::solve::ipopt::Nlp;

    /// A synthetic fixture: two muscles on two joint rows and one root row, one contact point,
    /// four nodes; muscle 1 of the elastic problem held on a line at node 2.
    fn fixture<'a>(ms: &'a [Millard], elastic: bool, periodic: bool, c: Curves) -> Trajectory<'a> {
        let nodes = (0..4)
            .map(|k| {
                let t = k as f64;
                Node {
                    demand: vec![20.0 + t, -5.0 * t],
                    arms: vec![vec![(0, 0.04), (1, -0.02)], vec![(1, 0.03)]],
                    contact_columns: vec![vec![(2, 0.1)], vec![(0, 0.05)]],
                    root_contact_columns: vec![vec![(2, 700.0)]],
                    root_target: vec![650.0],
                    contacts: 1,
                    mtu_length: vec![0.355 + 0.004 * t, 0.33 - 0.003 * t],
                    mtu_velocity: vec![0.0; 2],
                    rigid_line: vec![(900.0, 10.0 * t), (500.0, 2.0)],
                    millard_line: (0..2)
                        .map(|m| {
                            (m == 1 && k == 2).then_some(Line {
                                slope: 400.0,
                                offset: 3.0,
                                fiber: 1.05,
                                held: true,
                            })
                        })
                        .collect(),
                    ..Node::default()
                }
            })
            .collect();
        let tendon = if elastic {
            Tendon::Elastic(ms)
        } else {
            Tendon::Rigid
        };
        Trajectory::new(
            nodes,
            0.01,
            periodic,
            tendon,
            c,
            vec![[0.01, 0.04]; 2],
            vec![(0.01, 1.0); 2],
            vec![1.0, 2.0],
            1,
            [1e-3, 1e-4],
        )
    }

    /// A point inside the domain, away from every bound (a, w, l~, v~ per node) and from v~ = 0,
    /// where Millard's force-velocity curve changes section (its curvature jumps).
    fn point(t: &Trajectory<'_>) -> Vec<f64> {
        let mut x: Vec<f64> = (0..t.variables())
            .map(|i| 0.3 * ((i as f64) * 0.7).sin())
            .collect();
        for k in 0..t.nodes.len() {
            let lay = t.layout(k);
            for m in 0..t.muscles {
                let s = (k * 2 + m) as f64;
                x[lay.a + m] = 0.2 + 0.1 * s.sin().abs();
                x[lay.w + m] = 0.3 + 0.05 * s;
                if t.elastic() {
                    x[lay.l + m] = 1.0 + 0.02 * s.cos();
                    x[lay.v + m] = 0.1 * (s * 1.3 + 0.5).sin();
                }
            }
        }
        x
    }

    /// The exact Jacobian and Hessian against central differences of the constraints and of the
    /// Lagrangian's gradient: an independent check of every entry and of the sparsity pattern.
    fn check(t: &Trajectory<'_>) {
        let (n, m) = (t.variables(), Nlp::constraints(t));
        let x = point(t);
        let lambda: Vec<f64> = (0..m).map(|i| 0.5 + ((i as f64) * 1.9).cos()).collect();
        let obj = 0.7;
        let dense = |pattern: Vec<(usize, usize)>, values: &[f64], rows: usize| {
            let mut d = vec![vec![0.0; n]; rows];
            for (&(r, c), v) in pattern.iter().zip(values) {
                d[r][c] += v;
            }
            d
        };
        let pattern = t.jacobian_structure();
        let mut values = vec![0.0; pattern.len()];
        t.jacobian_values(&x, &mut values);
        let jac = dense(pattern, &values, m);
        let hpattern = t.hessian_structure().unwrap();
        let mut hvalues = vec![0.0; hpattern.len()];
        t.hessian_values(&x, obj, &lambda, &mut hvalues);
        let mut hess = vec![vec![0.0; n]; n];
        for (&(r, c), v) in hpattern.iter().zip(&hvalues) {
            assert!(r >= c, "upper-triangle entry ({r}, {c})");
            hess[r][c] += v;
            if r != c {
                hess[c][r] += v;
            }
        }
        // The Lagrangian's gradient: obj grad f + J^T lambda.
        let lagrangian_gradient = |x: &[f64]| {
            let mut g = vec![0.0; n];
            Nlp::gradient(t, x, &mut g);
            let p = t.jacobian_structure();
            let mut v = vec![0.0; p.len()];
            t.jacobian_values(x, &mut v);
            let mut out: Vec<f64> = g.iter().map(|gi| obj * gi).collect();
            for (&(r, c), vi) in p.iter().zip(&v) {
                out[c] += lambda[r] * vi;
            }
            out
        };
        let step = 1e-6;
        for i in 0..n {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[i] += step;
            xm[i] -= step;
            let (mut gp, mut gm) = (vec![0.0; m], vec![0.0; m]);
            t.constraint_values(&xp, &mut gp);
            t.constraint_values(&xm, &mut gm);
            for r in 0..m {
                let num = (gp[r] - gm[r]) / (2.0 * step);
                let tol = 1e-5 * (1.0 + num.abs());
                assert!(
                    (num - jac[r][i]).abs() < tol,
                    "J[{r}][{i}] {} vs {num}",
                    jac[r][i]
                );
            }
            let (fp, fm) = (Nlp::objective(t, &xp), Nlp::objective(t, &xm));
            let mut g = vec![0.0; n];
            Nlp::gradient(t, &x, &mut g);
            let num = (fp - fm) / (2.0 * step);
            assert!((num - g[i]).abs() < 1e-5 * (1.0 + num.abs()), "grad[{i}]");
            let (lp, lm) = (lagrangian_gradient(&xp), lagrangian_gradient(&xm));
            for r in 0..n {
                let num = (lp[r] - lm[r]) / (2.0 * step);
                let tol = 1e-4 * (1.0 + num.abs());
                assert!(
                    (num - hess[r][i]).abs() < tol,
                    "H[{r}][{i}] {} vs {num}",
                    hess[r][i]
                );
            }
        }
    }

    #[test]
    fn derivatives_match_central_differences_for_every_pipeline_and_class() {
        let ms: Vec<Millard> = [(1000.0, 0.1, 0.25, 0.3), (600.0, 0.08, 0.24, 0.1)]
            .iter()
            .map(|&(f, l, s, p)| Millard::new(MillardParams::new("m", f, l, s, p)).unwrap())
            .collect();
        for c in [Curves::Millard2012, Curves::DeGrooteFregly2016] {
            for elastic in [false, true] {
                for periodic in [false, true] {
                    eprintln!("{c:?} elastic {elastic} periodic {periodic}");
                    check(&fixture(&ms, elastic, periodic, c));
                }
            }
        }
    }
}
