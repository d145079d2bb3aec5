//! The carry problem as one sparse convex QP for Clarabel: min 1/2 |r|^2 over (x, r), with the
//! weighted residual rows r = W (A x - t) as equalities and G x <= g as inequalities.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

use super::{CarryOptions, CarryProblem, CarryReport, G};

/// A linear row: (variable, coefficient) pairs and its constant.
type Row = (Vec<(usize, f64)>, f64);

/// The QP's answer.
pub(super) struct Solution {
    /// Per frame: (up, forward) offsets (m).
    pub offsets: Vec<[f64; 2]>,
    /// Per frame and contact point: world force (N).
    pub forces: Vec<Vec<[f64; 3]>>,
}

/// Variable layout: up offsets 0..m, forward offsets m..2m, then each frame's contact forces.
struct Layout {
    m: usize,
    force_start: Vec<usize>,
    n: usize,
}

impl Layout {
    fn of(p: &CarryProblem) -> Layout {
        let m = p.lowest_foot.len();
        let mut force_start = Vec::with_capacity(m);
        let mut n = 2 * m;
        for c in &p.contacts {
            force_start.push(n);
            n += 3 * c.len();
        }
        Layout { m, force_start, n }
    }

    /// The offsets' second difference at frame k on coordinate c (0 up, 1 forward), times
    /// `scale / h^2`.
    fn second_difference(&self, c: usize, k: usize, scale: f64) -> [(usize, f64); 3] {
        let m = self.m;
        [
            (c * m + (k + m - 1) % m, scale),
            (c * m + k, -2.0 * scale),
            (c * m + (k + 1) % m, scale),
        ]
    }
}

/// Root row `i` at frame k, less its demand: response . offsets'' - sum of contact columns . f.
fn balance_row(p: &CarryProblem, l: &Layout, k: usize, i: usize, scale: f64) -> Vec<(usize, f64)> {
    let h2 = p.h * p.h;
    let mut row = Vec::new();
    for c in 0..2 {
        row.extend(l.second_difference(c, k, scale * p.response[k][i][c] / h2));
    }
    for (ci, contact) in p.contacts[k].iter().enumerate() {
        for axis in 0..3 {
            row.push((
                l.force_start[k] + 3 * ci + axis,
                -scale * contact.columns[i][axis],
            ));
        }
    }
    row
}

fn rows(p: &CarryProblem, o: &CarryOptions, l: &Layout) -> (Vec<Row>, Vec<Row>) {
    let (mut residuals, mut inequalities): (Vec<Row>, Vec<Row>) = (Vec::new(), Vec::new());
    let w = p.weight;
    let mu = o.friction / 2f64.sqrt();
    for k in 0..l.m {
        // The lowest foot point on the ground; no point deeper than the tolerance.
        let s = 1.0 / o.tolerance;
        residuals.push((vec![(k, s)], -s * p.lowest_foot[k]));
        inequalities.push((vec![(k, -1.0)], o.tolerance + p.lowest_foot[k]));
        // The root rows balance: small residuals.
        for i in 0..p.demand[k].len() {
            let s = 1.0 / (o.residual_scale * w);
            residuals.push((balance_row(p, l, k, i, s), -s * p.demand[k][i]));
        }
        // The centre of mass never falls faster than gravity: -(demand + response . z'') <= 0.
        let up = p.up_row;
        let fall = l.second_difference(0, k, -p.response[k][up][0] / (p.h * p.h));
        inequalities.push((fall.to_vec(), p.demand[k][up]));
        // The fore-aft offsets' free mean, fixed by a small regularisation.
        residuals.push((vec![(l.m + k, 1e-3 / o.fore_aft_scale)], 0.0));
        for ci in 0..p.contacts[k].len() {
            let f = l.force_start[k] + 3 * ci;
            // Normal force never pulls; tangents inside the inscribed pyramid.
            inequalities.push((vec![(f + 2, -1.0)], 0.0));
            for t in 0..2 {
                for sign in [1.0, -1.0] {
                    inequalities.push((vec![(f + t, sign), (f + 2, -mu)], 0.0));
                }
            }
            for axis in 0..3 {
                residuals.push((vec![(f + axis, 1e-3 / w)], 0.0));
            }
        }
        if let Some(target) = &p.target {
            let s = 1.0 / (o.grf_scale * w);
            for (leg, t) in target[k].iter().enumerate() {
                for (c, row) in [p.up_row, p.forward_row].into_iter().enumerate() {
                    let coeffs = p.contacts[k]
                        .iter()
                        .enumerate()
                        .filter(|(_, x)| x.side == leg)
                        .flat_map(|(ci, x)| {
                            (0..3).map(move |a| {
                                (l.force_start[k] + 3 * ci + a, s * x.columns[row][a])
                            })
                        })
                        .collect();
                    residuals.push((coeffs, s * t[c] * w));
                }
            }
        }
    }
    (residuals, inequalities)
}

/// Solves the carry QP; None where Clarabel finds no solution.
pub(super) fn solve(p: &CarryProblem, o: &CarryOptions) -> Option<Solution> {
    let l = Layout::of(p);
    let (residuals, inequalities) = rows(p, o, &l);
    let x = clarabel(l.n, &residuals, &inequalities)?;
    let offsets = (0..l.m).map(|k| [x[k], x[l.m + k]]).collect();
    let forces = (0..l.m)
        .map(|k| {
            (0..p.contacts[k].len())
                .map(|ci| {
                    let f = l.force_start[k] + 3 * ci;
                    [x[f], x[f + 1], x[f + 2]]
                })
                .collect()
        })
        .collect();
    Some(Solution { offsets, forces })
}

/// Clarabel on (x, r): P = [0 0; 0 I]; rows r - W A x = -W t (zero cone), then G x <= g.
fn clarabel(n: usize, residuals: &[Row], inequalities: &[Row]) -> Option<Vec<f64>> {
    let nr = residuals.len();
    let nv = n + nr;
    let p = CscMatrix::new(
        nv,
        nv,
        (0..=nv).map(|c| c.saturating_sub(n)).collect(),
        (n..nv).collect(),
        vec![1.0; nr],
    );
    let (mut rows, mut cols, mut vals, mut rhs) = (vec![], vec![], vec![], vec![]);
    for (i, (coeffs, target)) in residuals.iter().enumerate() {
        for &(c, v) in coeffs {
            rows.push(i);
            cols.push(c);
            vals.push(-v);
        }
        rows.push(i);
        cols.push(n + i);
        vals.push(1.0);
        rhs.push(-target);
    }
    for (i, (coeffs, bound)) in inequalities.iter().enumerate() {
        for &(c, v) in coeffs {
            rows.push(nr + i);
            cols.push(c);
            vals.push(v);
        }
        rhs.push(*bound);
    }
    let a = CscMatrix::new_from_triplets(nr + inequalities.len(), nv, rows, cols, vals);
    let cones = [ZeroConeT(nr), NonnegativeConeT(inequalities.len())];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&p, &vec![0.0; nv], &a, &rhs, &cones, settings).ok()?;
    solver.solve();
    matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    )
    .then(|| solver.solution.x[..n].to_vec())
}

/// The report of a solution: evaluated from the rows themselves, not from the QP's residuals.
pub(super) fn report(p: &CarryProblem, s: &Solution) -> CarryReport {
    let m = s.offsets.len();
    let h2 = p.h * p.h;
    let mut r = CarryReport {
        min_com_acceleration: f64::INFINITY,
        ..Default::default()
    };
    let (mut force2, mut moment2, mut grf2, mut fore2) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..m {
        let (a, b) = ((k + m - 1) % m, (k + 1) % m);
        let acc = [0, 1].map(|c| (s.offsets[b][c] - 2.0 * s.offsets[k][c] + s.offsets[a][c]) / h2);
        let (mut f2, mut t2) = (0.0, 0.0);
        let mut leg = [[0.0; 2]; 2];
        for i in 0..p.demand[k].len() {
            let need = p.demand[k][i] + p.response[k][i][0] * acc[0] + p.response[k][i][1] * acc[1];
            let mut supplied = 0.0;
            for (c, f) in p.contacts[k].iter().zip(&s.forces[k]) {
                let g: f64 = (0..3).map(|x| c.columns[i][x] * f[x]).sum();
                supplied += g;
                if i == p.up_row {
                    leg[c.side][0] += g;
                } else if i == p.forward_row {
                    leg[c.side][1] += g;
                }
            }
            if i == p.up_row {
                let mass = p.response[k][i][0];
                r.min_com_acceleration = r.min_com_acceleration.min(need / mass - G);
            }
            let e2 = (need - supplied).powi(2);
            if p.translational[i] {
                f2 += e2;
            } else {
                t2 += e2;
            }
        }
        force2 += f2;
        moment2 += t2;
        if let Some(t) = &p.target {
            for side in 0..2 {
                grf2 += (leg[side][0] / p.weight - t[k][side][0]).powi(2);
                fore2 += (leg[side][1] / p.weight - t[k][side][1]).powi(2);
            }
        }
        let foot = p.lowest_foot[k] + s.offsets[k][0];
        r.penetration_m = r.penetration_m.max(-foot);
        r.float_m = r.float_m.max(foot);
        r.fore_aft_offset_m = r.fore_aft_offset_m.max(s.offsets[k][1].abs());
    }
    r.residual_force_rms_n = (force2 / m as f64).sqrt();
    r.residual_moment_rms_nm = (moment2 / m as f64).sqrt();
    r.loaded_foot_off_ground = p.target.as_ref().map(|t| loaded_off_ground(p, t));
    r.grf_rmse_bw = p.target.as_ref().map(|_| {
        let n = 2.0 * m as f64;
        ((grf2 / n).sqrt(), (fore2 / n).sqrt())
    });
    r
}

/// Frames (of either leg) where the data set loads a foot that lies above the contact band,
/// and that foot's largest height (m).
fn loaded_off_ground(p: &CarryProblem, target: &[[[f64; 2]; 2]]) -> (usize, f64) {
    let mut out = (0, 0.0_f64);
    for (legs, heights) in target.iter().zip(&p.foot_height) {
        for (leg, height) in legs.iter().zip(heights) {
            if leg[0] > super::LOADED_BW && *height > p.contact_band {
                out = (out.0 + 1, out.1.max(*height));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::CarryProblem;

    #[test]
    fn a_loaded_foot_above_the_band_is_counted_with_its_height() {
        // Synthetic two-frame problem: only the foot heights, the band and the target matter.
        let p = CarryProblem {
            label: "synthetic".into(),
            h: 0.01,
            weight: 700.0,
            translational: vec![],
            up_row: 0,
            forward_row: 0,
            demand: vec![],
            response: vec![],
            lowest_foot: vec![0.0, 0.0],
            foot_height: vec![[0.035, 0.0], [0.0, 0.015]],
            contact_band: 0.02,
            contacts: vec![],
            target: None,
        };
        // Frame 0: the right foot is 35 mm up and loaded (0.5 BW): counted. Frame 1: the left
        // foot is loaded but within the band (15 mm), and the right is on the ground.
        let target = [[[0.5, 0.0], [0.5, 0.0]], [[0.6, 0.0], [0.4, 0.0]]];
        assert_eq!(super::loaded_off_ground(&p, &target), (1, 0.035));
        // Unloaded (0.05 BW) the high foot is not counted.
        let light = [[[0.05, 0.0], [0.95, 0.0]], [[0.6, 0.0], [0.4, 0.0]]];
        assert_eq!(super::loaded_off_ground(&p, &light), (0, 0.0));
    }
}
