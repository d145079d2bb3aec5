//! Semismooth Newton on the QP's dual (see the module doc of `qp`). B is used by its columns'
//! non-zeros: a muscle spans a few of the model's joints, so on MM240-2D 16% of B's entries
//! are non-zero, and every pass over B (x(mu), the Newton matrix, a line search) costs that
//! fraction of a dense one.

use nalgebra::DVector;

use super::{BoxQp, QpSolution};

/// B by columns, non-zeros only.
struct Columns {
    start: Vec<usize>,
    row: Vec<usize>,
    val: Vec<f64>,
}

impl Columns {
    fn of(q: &BoxQp) -> Columns {
        let (k, n) = q.b.shape();
        let mut c = Columns {
            start: Vec::with_capacity(n + 1),
            row: Vec::new(),
            val: Vec::new(),
        };
        c.start.push(0);
        for i in 0..n {
            for j in 0..k {
                let v = q.b[(j, i)];
                if v != 0.0 {
                    c.row.push(j);
                    c.val.push(v);
                }
            }
            c.start.push(c.row.len());
        }
        c
    }

    fn col(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.start[i]..self.start[i + 1];
        self.row[r.clone()]
            .iter()
            .copied()
            .zip(self.val[r].iter().copied())
    }

    fn dot(&self, i: usize, v: &[f64]) -> f64 {
        self.col(i).map(|(j, b)| b * v[j]).sum()
    }
}

/// A k x k symmetric positive definite matrix, factored in place (L L', row-major).
struct Cholesky {
    k: usize,
    l: Vec<f64>,
}

impl Cholesky {
    /// Factors `a` (row-major, lower triangle read); None if it is not positive definite.
    fn factor(k: usize, mut a: Vec<f64>) -> Option<Cholesky> {
        for j in 0..k {
            let mut djj = a[j * k + j];
            for p in 0..j {
                djj -= a[j * k + p] * a[j * k + p];
            }
            if djj.is_nan() || djj <= 0.0 {
                return None;
            }
            let ljj = djj.sqrt();
            a[j * k + j] = ljj;
            for i in j + 1..k {
                let mut v = a[i * k + j];
                for p in 0..j {
                    v -= a[i * k + p] * a[j * k + p];
                }
                a[i * k + j] = v / ljj;
            }
        }
        Some(Cholesky { k, l: a })
    }

    fn solve(&self, b: &[f64], out: &mut [f64]) {
        let (k, l) = (self.k, &self.l);
        for i in 0..k {
            let mut v = b[i];
            for p in 0..i {
                v -= l[i * k + p] * out[p];
            }
            out[i] = v / l[i * k + i];
        }
        for i in (0..k).rev() {
            let mut v = out[i];
            for p in i + 1..k {
                v -= l[p * k + i] * out[p];
            }
            out[i] = v / l[i * k + i];
        }
    }
}

/// The problem with its columns, and the pieces of the dual.
struct Dual<'q> {
    q: &'q BoxQp,
    cols: Columns,
}

impl Dual<'_> {
    /// Which piece of the dual x_i lies on: at its lower bound, free, or at its upper one.
    fn piece(&self, x: &[f64], i: usize) -> u8 {
        match x[i] {
            v if v <= self.q.lower[i] => 0,
            v if v >= self.q.upper[i] => 2,
            _ => 1,
        }
    }

    fn free(&self, x: &[f64], i: usize) -> bool {
        self.piece(x, i) == 1
    }

    /// B x into `bx`.
    fn product(&self, x: &[f64], bx: &mut [f64]) {
        bx.fill(0.0);
        for (i, &xi) in x.iter().enumerate() {
            if xi != 0.0 {
                self.cols.col(i).for_each(|(j, b)| bx[j] += b * xi);
            }
        }
    }

    /// x(mu), the box minimiser of the Lagrangian at `mu`, into `x` (and B x into `bx`);
    /// returns the dual objective there, sum d (x - xbar)^2 + 2 mu' (B x - c) - mu' W^-1 mu.
    fn primal_of(&self, mu: &[f64], x: &mut [f64], bx: &mut [f64]) -> f64 {
        let q = self.q;
        let mut value = 0.0;
        for (i, xi) in x.iter_mut().enumerate() {
            let v = (q.xbar[i] - self.cols.dot(i, mu) / q.d[i]).clamp(q.lower[i], q.upper[i]);
            *xi = v;
            value += q.d[i] * (v - q.xbar[i]) * (v - q.xbar[i]);
        }
        self.product(x, bx);
        for j in 0..mu.len() {
            value += 2.0 * mu[j] * (bx[j] - q.c[j]) - mu[j] * mu[j] / q.w[j];
        }
        value
    }

    /// The dual's gradient (halved), B x(mu) - c - W^-1 mu.
    fn gradient(&self, mu: &[f64], bx: &[f64], g: &mut [f64]) {
        for j in 0..g.len() {
            g[j] = bx[j] - self.q.c[j] - mu[j] / self.q.w[j];
        }
    }

    /// The Newton matrix S = W^-1 + B_F D_F^-1 B_F' on x's free set, factored.
    fn newton_matrix(&self, x: &[f64]) -> Option<Cholesky> {
        let k = self.q.w.len();
        let mut s = vec![0.0; k * k];
        for j in 0..k {
            s[j * k + j] = 1.0 / self.q.w[j];
        }
        for i in (0..x.len()).filter(|&i| self.free(x, i)) {
            let inv_d = 1.0 / self.q.d[i];
            for (a, ba) in self.cols.col(i) {
                for (b, bb) in self.cols.col(i).filter(|&(b, _)| b <= a) {
                    s[a * k + b] += ba * bb * inv_d;
                }
            }
        }
        Cholesky::factor(k, s)
    }

    /// The t > 0 that maximises the dual along mu + t step, exactly. Its derivative (halved),
    /// h(t) = sum_i x_i(t) beta_i - gamma - t eta with beta = B' step, is piecewise linear and
    /// decreasing, and x_i(t) = clamp(a_i - t beta_i / d_i) is free between two breakpoints;
    /// a sweep over the sorted breakpoints finds its root.
    fn exact_step(&self, mu: &[f64], step: &[f64], x: &[f64]) -> f64 {
        let q = self.q;
        let eta: f64 = (0..step.len()).map(|j| step[j] * step[j] / q.w[j]).sum();
        let mut h = (0..step.len())
            .map(|j| -(q.c[j] + mu[j] / q.w[j]) * step[j])
            .sum::<f64>();
        let mut slope = -eta;
        let mut events: Vec<(f64, f64)> = Vec::new();
        for (i, &xi) in x.iter().enumerate() {
            let beta = self.cols.dot(i, step);
            h += xi * beta;
            if beta == 0.0 {
                continue;
            }
            let (a, s) = (q.xbar[i] - self.cols.dot(i, mu) / q.d[i], beta / q.d[i]);
            // Free for t in (enter, leave).
            let (t_l, t_u) = ((a - q.lower[i]) / s, (a - q.upper[i]) / s);
            let (enter, leave) = if s > 0.0 { (t_u, t_l) } else { (t_l, t_u) };
            let curvature = beta * s;
            if enter <= 0.0 && leave > 0.0 {
                slope -= curvature;
            } else if enter > 0.0 && enter < leave {
                events.push((enter, -curvature));
            }
            if leave > 0.0 && enter < leave && leave.is_finite() {
                events.push((leave, curvature));
            }
        }
        events.sort_by(|p, q| p.0.total_cmp(&q.0));
        let mut t = 0.0;
        for (at, change) in events {
            let next = h + slope * (at - t);
            if next <= 0.0 && slope < 0.0 {
                break;
            }
            (h, t) = (next, at);
            slope += change;
        }
        if slope < 0.0 { t - h / slope } else { t }
    }

    /// The primal gradient (halved), D (x - xbar) + B' W (B x - c), on x's free set, into
    /// `g` (zero elsewhere); returns its largest magnitude.
    fn free_gradient(&self, x: &[f64], bx: &[f64], r: &mut [f64], g: &mut [f64]) -> f64 {
        let q = self.q;
        for j in 0..r.len() {
            r[j] = q.w[j] * (bx[j] - q.c[j]);
        }
        let mut worst = 0.0_f64;
        for i in 0..x.len() {
            g[i] = if self.free(x, i) {
                q.d[i] * (x[i] - q.xbar[i]) + self.cols.dot(i, r)
            } else {
                0.0
            };
            worst = worst.max(g[i].abs());
        }
        worst
    }

    /// x(mu) divides B' mu by d, which for the weakly regularised ground-reaction columns
    /// amplifies rounding in mu a thousandfold. So the solution is refined in the primal, on
    /// its free set, with the dual's factor (Woodbury): dx = -u + D^-1 B' S^-1 B u with
    /// u = D^-1 g, while that lowers the free gradient.
    fn refine(&self, factor: &Cholesky, x: &mut Vec<f64>, bx: &mut Vec<f64>) {
        let (q, k, n) = (self.q, self.q.w.len(), x.len());
        let (mut r, mut g, mut bu, mut z) =
            (vec![0.0; k], vec![0.0; n], vec![0.0; k], vec![0.0; k]);
        let (mut x_t, mut bx_t, mut g_t) = (vec![0.0; n], vec![0.0; k], vec![0.0; n]);
        let mut worst = self.free_gradient(x, bx, &mut r, &mut g);
        for _ in 0..8 {
            bu.fill(0.0);
            for i in (0..n).filter(|&i| g[i] != 0.0) {
                self.cols
                    .col(i)
                    .for_each(|(j, b)| bu[j] += b * g[i] / q.d[i]);
            }
            factor.solve(&bu, &mut z);
            x_t.copy_from_slice(x);
            for i in (0..n).filter(|&i| g[i] != 0.0) {
                let v = x[i] + (self.cols.dot(i, &z) - g[i]) / q.d[i];
                x_t[i] = v.clamp(q.lower[i], q.upper[i]);
            }
            self.product(&x_t, &mut bx_t);
            let now = self.free_gradient(&x_t, &bx_t, &mut r, &mut g_t);
            if now >= worst {
                break;
            }
            worst = now;
            std::mem::swap(&mut g, &mut g_t);
            std::mem::swap(x, &mut x_t);
            std::mem::swap(bx, &mut bx_t);
        }
    }
}

impl BoxQp {
    /// Semismooth Newton on the dual from `warm` (mu; zeros when None or of the wrong size).
    /// Returns the solution and the final mu = W (B x - c), the next frame's start. Not
    /// converged within `max_iterations` steps: `converged` is false, for the caller to fall
    /// back to [`BoxQp::solve`].
    pub fn solve_dual(
        &self,
        warm: Option<&[f64]>,
        max_iterations: usize,
    ) -> (QpSolution, Vec<f64>) {
        let (k, n) = self.b.shape();
        let dual = Dual {
            q: self,
            cols: Columns::of(self),
        };
        let mut mu = match warm {
            Some(m) if m.len() == k => m.to_vec(),
            _ => vec![0.0; k],
        };
        let (mut x, mut bx, mut x_t, mut bx_t) =
            (vec![0.0; n], vec![0.0; k], vec![0.0; n], vec![0.0; k]);
        let (mut g, mut step, mut trial) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        let mut value = dual.primal_of(&mu, &mut x, &mut bx);
        let (mut converged, mut iterations) = (false, 0);
        while iterations < max_iterations {
            iterations += 1;
            dual.gradient(&mu, &bx, &mut g);
            let Some(factor) = dual.newton_matrix(&x) else {
                break;
            };
            factor.solve(&g, &mut step);
            let slope = 2.0 * g.iter().zip(&step).map(|(a, b)| a * b).sum::<f64>();
            let mut full = slope <= 0.0;
            if !full {
                // The full step if it passes Armijo's test; otherwise the exact maximiser along
                // the step (from a point with few free variables a Newton step can overshoot
                // by orders of magnitude, where halving would take dozens of trials).
                trial
                    .iter_mut()
                    .enumerate()
                    .for_each(|(j, t)| *t = mu[j] + step[j]);
                let mut v = dual.primal_of(&trial, &mut x_t, &mut bx_t);
                full = v >= value + 1e-4 * slope - 1e-15 * value.abs();
                if !full {
                    let t = dual.exact_step(&mu, &step, &x);
                    trial
                        .iter_mut()
                        .enumerate()
                        .for_each(|(j, tr)| *tr = mu[j] + t * step[j]);
                    v = dual.primal_of(&trial, &mut x_t, &mut bx_t);
                    if v.is_nan() || v < value - 1e-15 * value.abs() {
                        break;
                    }
                }
                // A full step that keeps every variable on its piece lands on the maximiser of
                // the quadratic piece it started on, which is then the dual's maximiser.
                converged = full && (0..n).all(|i| dual.piece(&x, i) == dual.piece(&x_t, i));
                std::mem::swap(&mut mu, &mut trial);
                std::mem::swap(&mut x, &mut x_t);
                std::mem::swap(&mut bx, &mut bx_t);
                value = v;
            } else {
                // A zero gradient (S is positive definite): mu is the maximiser.
                converged = true;
            }
            if converged {
                dual.refine(&factor, &mut x, &mut bx);
                (0..k).for_each(|j| mu[j] = self.w[j] * (bx[j] - self.c[j]));
                break;
            }
        }
        let x = DVector::from_vec(x);
        let residual = &self.c - &self.b * &x;
        let solution = QpSolution {
            x,
            residual,
            iterations,
            converged,
        };
        (solution, mu)
    }
}
