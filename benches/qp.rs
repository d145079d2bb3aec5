//! The per-frame QP (`solve::qp`, semismooth Newton on the dual) against Clarabel 0.11 (a
//! well-kept interior-point solver in pure Rust) on the same instances, in the same run
//! (`cargo bench --bench qp`): every QP that the `rigid` and `elastic` pipelines solve on the
//! Schwartz 2008 Free walk (one cycle, 100 frames) on MM240-2D and MM240-3D.
//!
//! Clarabel gets the problem in its sparse form: variables (x, r) with r = B x - c as equality
//! rows, P = diag(2 d, 2 w), the box as nonnegative cones, so its factorisation sees B's
//! sparsity. Both start cold (ours without the previous frame's dual point, which the pipelines
//! use). Accuracy: the objective sum d (x - xbar)^2 + sum w (B x - c)^2 of each solution, as the
//! gap of ours over Clarabel's relative to Clarabel's, and the largest |x| difference.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use musclebench::retarget::{self, fit};
use musclebench::solve::qp::BoxQp;
use musclebench::solve::{self, ElasticMuscles, InverseOptions, Pipeline};
use musclebench::{models, sim::Model};

fn model(name: &str) -> Model {
    Model::from_file(models::resolve(name).unwrap()).unwrap()
}

fn objective(q: &BoxQp, x: &[f64]) -> f64 {
    let x = nalgebra::DVector::from_column_slice(x);
    let r = &q.b * &x - &q.c;
    let fit: f64 = (0..x.len())
        .map(|i| q.d[i] * (x[i] - q.xbar[i]).powi(2))
        .sum();
    fit + (0..r.len()).map(|j| q.w[j] * r[j] * r[j]).sum::<f64>()
}

/// Ours as the pipelines run it (dual Newton, the primal active set where it does not
/// converge), cold.
fn ours(q: &BoxQp) -> Vec<f64> {
    let (s, _) = q.solve_dual(None, 60);
    let s = if s.converged { s } else { q.solve(None) };
    s.x.iter().copied().collect()
}

/// Clarabel on the sparse form; None where it reports no solution.
fn clarabel(q: &BoxQp) -> Option<Vec<f64>> {
    let (k, n) = q.b.shape();
    let nv = n + k;
    // P (upper triangle, here diagonal) and q.
    let p = CscMatrix::new(
        nv,
        nv,
        (0..=nv).collect(),
        (0..nv).collect(),
        (0..n)
            .map(|i| 2.0 * q.d[i])
            .chain((0..k).map(|j| 2.0 * q.w[j]))
            .collect(),
    );
    let lin: Vec<f64> = (0..n)
        .map(|i| -2.0 * q.d[i] * q.xbar[i])
        .chain(std::iter::repeat_n(0.0, k))
        .collect();
    // Rows: B x - r = c (zero cone), then x <= u and -x <= -l where finite (nonnegative).
    let mut entries: Vec<(usize, usize, f64)> = Vec::new();
    let mut rhs = Vec::new();
    for j in 0..k {
        for i in 0..n {
            let v = q.b[(j, i)];
            if v != 0.0 {
                entries.push((j, i, v));
            }
        }
        entries.push((j, n + j, -1.0));
        rhs.push(q.c[j]);
    }
    let mut row = k;
    for i in 0..n {
        for (bound, sign) in [(q.upper[i], 1.0), (q.lower[i], -1.0)] {
            if bound.is_finite() {
                entries.push((row, i, sign));
                rhs.push(sign * bound);
                row += 1;
            }
        }
    }
    let a = CscMatrix::new_from_triplets(
        row,
        nv,
        entries.iter().map(|e| e.0).collect(),
        entries.iter().map(|e| e.1).collect(),
        entries.iter().map(|e| e.2).collect(),
    );
    let cones = [ZeroConeT(k), NonnegativeConeT(row - k)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&p, &lin, &a, &rhs, &cones, settings).ok()?;
    solver.solve();
    matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    )
    .then(|| solver.solution.x[..n].to_vec())
}

fn main() {
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let weights = fit::read_match(fit::DEFAULT_MATCH, "default").unwrap();
    let source = model("mm240-3d");
    println!(
        "| model | pipeline | QPs | size (rows x columns) | ours (ms/QP) | Clarabel (ms/QP) | \
         Clarabel / ours | worst objective gap (ours over Clarabel) | largest |x| difference | \
         Clarabel failures |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for name in ["mm240-2d", "mm240-3d"] {
        let r = retarget::walk_reference(&source, &model(name), &bin, 1, 100, &weights).unwrap();
        let elastic = ElasticMuscles::of(&r.model).unwrap();
        for pipeline in [Pipeline::Rigid, Pipeline::Elastic] {
            let options = InverseOptions::default();
            let (_, qps) = solve::inverse_qps(&r, pipeline, Some(&elastic), &options).unwrap();
            let started = Instant::now();
            let mine: Vec<Vec<f64>> = qps.iter().map(ours).collect();
            let t_ours = started.elapsed().as_secs_f64();
            let started = Instant::now();
            let theirs: Vec<Option<Vec<f64>>> = qps.iter().map(clarabel).collect();
            let t_clarabel = started.elapsed().as_secs_f64();
            let (mut gap, mut dx, mut failed) = (f64::NEG_INFINITY, 0.0_f64, 0);
            for ((q, x), y) in qps.iter().zip(&mine).zip(&theirs) {
                let Some(y) = y else {
                    failed += 1;
                    continue;
                };
                let (fo, fc) = (objective(q, x), objective(q, y));
                gap = gap.max((fo - fc) / fc.abs().max(1e-12));
                dx = x.iter().zip(y).fold(dx, |m, (a, b)| m.max((a - b).abs()));
            }
            let n = qps.len() as f64;
            println!(
                "| {name} | {} | {} | {} x {} | {:.3} | {:.3} | {:.1} | {gap:.1e} | {dx:.1e} | \
                 {failed} |",
                pipeline.name(),
                qps.len(),
                qps[0].b.nrows(),
                qps[0].b.ncols(),
                1e3 * t_ours / n,
                1e3 * t_clarabel / n,
                t_clarabel / t_ours,
            );
        }
    }
}
