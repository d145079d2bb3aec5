//! Box-constrained convex least squares, the muscle-redundancy QP:
//!
//!   minimise  sum_i d_i (x_i - xbar_i)^2 + sum_j w_j (B x - c)_j^2   subject to  l <= x <= u,
//!
//! with few rows (the model's independent DoFs) and many columns (muscles, contact forces).
//!
//! Two solvers. [`BoxQp::solve_dual`], the one the pipelines use, works on the k-dimensional
//! dual: with mu = W (B x - c), the minimiser over the box for a given mu is separable,
//! x_i(mu) = clamp(xbar_i - (B' mu)_i / d_i, l_i, u_i), and the dual function is concave,
//! piecewise quadratic and continuously differentiable, with gradient B x(mu) - c - W^-1 mu.
//! Semismooth Newton with a backtracking line search (Hintermueller, Ito & Kunisch 2002)
//! changes any number of bounds per step, ends exactly once a full step keeps the free set,
//! and a previous frame's mu is a close start: a few O(k^2 n) steps a frame. Every x(mu) lies
//! in the box with the right-signed multipliers at its bounds, so the only optimality error is
//! the dual gradient. [`BoxQp::solve`] is the textbook primal active-set method (one bound
//! change per step), the fallback should Newton not converge; its free-set solves use the
//! Woodbury identity, O(k^2 n) instead of O(n^3).

mod dual;

use nalgebra::{DMatrix, DVector};

/// The problem. `b` is k x n; `d` > 0.
#[derive(Debug, Clone)]
pub struct BoxQp {
    pub b: DMatrix<f64>,
    pub c: DVector<f64>,
    pub w: DVector<f64>,
    pub d: DVector<f64>,
    pub xbar: DVector<f64>,
    pub lower: DVector<f64>,
    pub upper: DVector<f64>,
}

/// A solution and how it was reached.
#[derive(Debug, Clone)]
pub struct QpSolution {
    pub x: DVector<f64>,
    /// c - B x: what the columns could not supply (reserves and residuals).
    pub residual: DVector<f64>,
    pub iterations: usize,
    pub converged: bool,
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Bound {
    Free,
    Lower,
    Upper,
}

impl BoxQp {
    /// Minimiser over the free set with the others at their bounds.
    fn solve_free(&self, state: &[Bound], x: &mut DVector<f64>) {
        let (k, n) = self.b.shape();
        for i in 0..n {
            match state[i] {
                Bound::Lower => x[i] = self.lower[i],
                Bound::Upper => x[i] = self.upper[i],
                Bound::Free => {}
            }
        }
        let free: Vec<usize> = (0..n).filter(|&i| state[i] == Bound::Free).collect();
        // c' = c - B_A x_A
        let mut cp = self.c.clone();
        for i in (0..n).filter(|&i| state[i] != Bound::Free) {
            if x[i] != 0.0 {
                cp.axpy(-x[i], &self.b.column(i), 1.0);
            }
        }
        // Optimality: D (x - xbar) = B' lambda with lambda = W (c' - B x), so
        // (W^-1 + B_F D_F^-1 B_F') lambda = c' - B_F xbar_F and x_F = xbar_F + D_F^-1 B_F' lambda.
        // (Solving for x directly through Woodbury cancels large terms and loses digits.)
        let mut s = DMatrix::from_diagonal(&self.w.map(|w| 1.0 / w));
        let mut rhs = cp;
        for &i in &free {
            let col = self.b.column(i);
            s.ger(1.0 / self.d[i], &col, &col, 1.0);
            rhs.axpy(-self.xbar[i], &col, 1.0);
        }
        // S is symmetric positive definite; should rounding break Cholesky, LU takes over.
        // Factored once for both solves below.
        enum Factor {
            Cholesky(nalgebra::Cholesky<f64, nalgebra::Dyn>),
            Lu(nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>),
        }
        let factor = match s.clone().cholesky() {
            Some(ch) => Factor::Cholesky(ch),
            None => Factor::Lu(s.lu()),
        };
        let solve = |r: &DVector<f64>| match &factor {
            Factor::Cholesky(ch) => ch.solve(r),
            Factor::Lu(lu) => lu.solve(r).unwrap_or_else(|| DVector::zeros(k)),
        };
        let lambda = solve(&rhs);
        for &i in &free {
            x[i] = self.xbar[i] + self.b.column(i).dot(&lambda) / self.d[i];
        }
        // One step of iterative refinement in the primal: S is ill-conditioned when contact
        // forces (weak regularisation) sit beside muscles, and the free gradient left by the
        // dual solve could disagree in sign with the true one, so that a released variable was
        // at once blocked again. Newton on the free set, through the same S (Woodbury):
        // dx = -u + D^-1 B' S^-1 B u, u = D^-1 g.
        let r = (&self.c - &self.b * &*x).component_mul(&self.w);
        let mut bu = DVector::zeros(k);
        let u: Vec<(usize, f64)> = free
            .iter()
            .map(|&i| {
                let col = self.b.column(i);
                let g = self.d[i] * (x[i] - self.xbar[i]) - col.dot(&r);
                let ui = g / self.d[i];
                bu.axpy(ui, &col, 1.0);
                (i, ui)
            })
            .collect();
        let mu = solve(&bu);
        for (i, ui) in u {
            x[i] += -ui + self.b.column(i).dot(&mu) / self.d[i];
        }
    }

    /// Gradient of the objective (halved).
    fn gradient(&self, x: &DVector<f64>) -> DVector<f64> {
        let r = (&self.b * x - &self.c).component_mul(&self.w);
        (x - &self.xbar).component_mul(&self.d) + self.b.transpose() * r
    }

    /// Solves from a warm start (`None`: all variables free, starting at the clamped zero).
    /// The textbook primal active-set method: steps towards the free-set minimiser stop at the
    /// first bound they meet (which joins the active set); at a free-set minimum the bound
    /// variable with the most wrong-signed multiplier is released. It ends in finitely many
    /// steps on a strictly convex problem.
    pub fn solve(&self, warm: Option<&[bool]>) -> QpSolution {
        let n = self.b.ncols();
        let mut state: Vec<Bound> = (0..n)
            .map(|i| match warm {
                Some(w) if w[i] => Bound::Lower,
                _ => Bound::Free,
            })
            .collect();
        let mut x = DVector::from_iterator(
            n,
            (0..n).map(|i| match state[i] {
                Bound::Lower => self.lower[i],
                _ => 0.0_f64.clamp(self.lower[i], self.upper[i]),
            }),
        );
        let mut target = x.clone();
        // Variables released and at once blocked again without progress (degenerate steps)
        // are not released again until the iterate moves: no cycling.
        let mut tabu = vec![false; n];
        let mut converged = false;
        let mut iterations = 0;
        for it in 0..(4 * n + 50) {
            iterations = it + 1;
            target.copy_from(&x);
            self.solve_free(&state, &mut target);
            // Longest feasible step towards the free-set minimiser.
            let (mut alpha, mut blocking) = (1.0_f64, None);
            for i in (0..n).filter(|&i| state[i] == Bound::Free) {
                let dx = target[i] - x[i];
                let room = if dx < 0.0 {
                    (self.lower[i] - x[i]) / dx
                } else if dx > 0.0 {
                    (self.upper[i] - x[i]) / dx
                } else {
                    f64::INFINITY
                };
                if room < alpha {
                    alpha = room.max(0.0);
                    blocking = Some((i, dx < 0.0));
                }
            }
            let mut moved = 0.0_f64;
            for i in (0..n).filter(|&i| state[i] == Bound::Free) {
                let step = alpha * (target[i] - x[i]);
                moved = moved.max(step.abs());
                x[i] += step;
            }
            // "Moves" means the iterate changed, not just a full step: re-solving the same free
            // set lands where it was (a zero step with alpha = 1), and clearing the tabu then
            // let an ill-conditioned variable be released and blocked forever.
            if alpha > 1e-14 && moved > 1e-12 * (1.0 + x.amax()) {
                tabu.iter_mut().for_each(|t| *t = false);
            }
            if let Some((i, low)) = blocking {
                if alpha <= 1e-14 {
                    tabu[i] = true;
                }
                state[i] = if low { Bound::Lower } else { Bound::Upper };
                x[i] = if low { self.lower[i] } else { self.upper[i] };
                continue;
            }
            let g = self.gradient(&x);
            let scale = 1e-7 * (1.0 + g.amax());
            let worst = (0..n)
                .filter(|&i| !tabu[i])
                .filter_map(|i| match state[i] {
                    Bound::Lower if g[i] < -scale => Some((i, -g[i])),
                    Bound::Upper if g[i] > scale => Some((i, g[i])),
                    _ => None,
                })
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
            match worst {
                Some((i, _)) => state[i] = Bound::Free,
                None => {
                    converged = true;
                    break;
                }
            }
        }
        let residual = &self.c - &self.b * &x;
        QpSolution {
            x,
            residual,
            iterations,
            converged,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense_objective(q: &BoxQp, x: &DVector<f64>) -> f64 {
        let r = &q.b * x - &q.c;
        (x - &q.xbar).component_mul(&(x - &q.xbar)).dot(&q.d) + r.component_mul(&r).dot(&q.w)
    }

    #[test]
    fn unconstrained_solution_matches_the_normal_equations() {
        // Two rows, three columns, loose bounds: x = (D + B'WB)^-1 (D xbar + B'W c).
        let b = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 0.5, -1.0, 0.3, 1.0]);
        let q = BoxQp {
            b: b.clone(),
            c: DVector::from_vec(vec![0.7, -0.2]),
            w: DVector::from_vec(vec![3.0, 5.0]),
            d: DVector::from_vec(vec![1.0, 2.0, 0.5]),
            xbar: DVector::from_vec(vec![0.1, 0.0, -0.1]),
            lower: DVector::from_element(3, -10.0),
            upper: DVector::from_element(3, 10.0),
        };
        let w = DMatrix::from_diagonal(&q.w);
        let h = DMatrix::from_diagonal(&q.d) + b.transpose() * &w * &b;
        let rhs = q.d.component_mul(&q.xbar) + b.transpose() * &w * &q.c;
        let want = h.cholesky().unwrap().solve(&rhs);
        let got = q.solve(None);
        assert!(got.converged);
        assert!((got.x - &want).norm() < 1e-12);
        let (dual, _) = q.solve_dual(None, 50);
        assert!(dual.converged);
        assert!((dual.x - &want).norm() < 1e-12);
    }

    #[test]
    fn active_bounds_satisfy_kkt_and_beat_every_feasible_perturbation() {
        let b = DMatrix::from_row_slice(2, 4, &[1.0, 1.0, 1.0, 1.0, 1.0, -1.0, 0.5, 0.0]);
        let q = BoxQp {
            b,
            c: DVector::from_vec(vec![3.5, -1.0]),
            w: DVector::from_vec(vec![1e4, 1e4]),
            d: DVector::from_element(4, 1.0),
            xbar: DVector::zeros(4),
            lower: DVector::zeros(4),
            upper: DVector::from_element(4, 1.0),
        };
        let (dual, _) = q.solve_dual(None, 50);
        assert!(dual.converged);
        let s = q.solve(None);
        assert!(s.converged);
        assert!((&dual.x - &s.x).amax() < 1e-9, "{} vs {}", dual.x, s.x);
        let f0 = dense_objective(&q, &s.x);
        for i in 0..4 {
            for delta in [-1e-4, 1e-4] {
                let mut x = s.x.clone();
                x[i] = (x[i] + delta).clamp(0.0, 1.0);
                assert!(
                    dense_objective(&q, &x) >= f0 - 1e-12,
                    "moving x{i} by {delta} improves"
                );
            }
        }
        assert!(s.x.iter().any(|&v| v == 1.0), "{}", s.x);
    }

    /// A synthetic problem shaped like a frame's: k rows, n columns, activations in [0, 1]
    /// (some tightly bounded, as activation dynamics bound them), three ground-reaction-like
    /// columns (two free in sign, one non-negative, weakly regularised), row weights `w`.
    fn synthetic_frame(seed: u64, k: usize, n: usize, w: f64) -> BoxQp {
        let mut state = seed;
        let mut next = move || {
            // SplitMix64: a fixed, dependency-free stream.
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let b = DMatrix::from_fn(k, n, |_, j| {
            let scale = if j >= n - 3 { 2.0 } else { 1.0 };
            scale * (next() - 0.5) * if next() < 0.4 { 0.0 } else { 1.0 }
        });
        let c = DVector::from_fn(k, |_, _| 20.0 * (next() - 0.5));
        let mut lower = DVector::zeros(n);
        let mut upper = DVector::from_element(n, 1.0);
        let mut d = DVector::from_element(n, 2.0);
        let mut xbar = DVector::zeros(n);
        for i in 0..n - 3 {
            if next() < 0.3 {
                let a = next();
                lower[i] = (a - 0.05).max(0.0);
                upper[i] = (a + 0.05).min(1.0);
            }
            xbar[i] = 0.5 * next();
        }
        for i in n - 3..n {
            lower[i] = if i == n - 1 { 0.0 } else { f64::NEG_INFINITY };
            upper[i] = f64::INFINITY;
            d[i] = 5e-4;
        }
        BoxQp {
            b,
            c,
            w: DVector::from_element(k, w),
            d,
            xbar,
            lower,
            upper,
        }
    }

    /// Largest violation of the KKT conditions, from the primal gradient
    /// 2 D (x - xbar) + 2 B' W (B x - c): zero where free, >= 0 at a lower bound, <= 0 at an
    /// upper one; relative to the gradient's terms.
    fn kkt_violation(q: &BoxQp, x: &DVector<f64>) -> f64 {
        let r = (&q.b * x - &q.c).component_mul(&q.w);
        let bt_r = q.b.transpose() * &r;
        (0..x.len())
            .map(|i| {
                let g = q.d[i] * (x[i] - q.xbar[i]) + bt_r[i];
                let scale = 1.0 + (q.d[i] * (x[i] - q.xbar[i])).abs() + bt_r[i].abs();
                let bad = if x[i] <= q.lower[i] {
                    (-g).max(0.0)
                } else if x[i] >= q.upper[i] {
                    g.max(0.0)
                } else {
                    g.abs()
                };
                bad / scale
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn dual_newton_meets_kkt_and_matches_the_active_set_method_on_synthetic_frames() {
        for (seed, w) in [(1, 1e3), (2, 1e3), (3, 1e6), (4, 1e10), (5, 10.0), (6, 1e3)] {
            let q = synthetic_frame(seed, 10, 120, w);
            let (dual, mu) = q.solve_dual(None, 100);
            assert!(
                dual.converged,
                "seed {seed}: {} iterations",
                dual.iterations
            );
            // Rounding grows with the row weight (the Hessian's condition number does).
            let tol = 1e-9 * (w / 1e3).max(1.0);
            let violation = kkt_violation(&q, &dual.x);
            assert!(
                violation < tol,
                "seed {seed}: KKT violated by {violation:e}"
            );
            assert!(
                dual.x
                    .iter()
                    .zip(q.lower.iter().zip(q.upper.iter()))
                    .all(|(x, (l, u))| x >= l && x <= u)
            );
            let primal = q.solve(None);
            assert!(primal.converged);
            let (fd, fp) = (dense_objective(&q, &dual.x), dense_objective(&q, &primal.x));
            assert!(
                (fd - fp).abs() <= 1e-9 * (1.0 + fp),
                "seed {seed}: {fd} vs {fp}"
            );
            // Warm from its own answer, Newton is done in one step.
            let (again, _) = q.solve_dual(Some(&mu), 100);
            assert!(
                again.converged && again.iterations == 1,
                "{}",
                again.iterations
            );
            assert!((again.x - &dual.x).amax() < 1e-9);
        }
    }
}
