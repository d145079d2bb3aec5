//! Fitting a target model to site poses: damped least squares (Levenberg-Marquardt) on
//! MuJoCo's site Jacobians, over the independent coordinates only (joint-equality couplings
//! are held exactly by construction: dependent coordinates follow their drivers' polynomials),
//! with joint limits kept by projection and an active set, a warm start from the previous
//! frame and a light pull towards it against jitter.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::RetargetError;
use crate::sim::{Data, Model};

/// Weight of one site's position (per m) and orientation (per rad) error.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    pub position: f64,
    pub rotation: f64,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MatchFile {
    sites: BTreeMap<String, Weights>,
}

/// Weight (per rad) pulling each coordinate that source and target share towards the source's
/// value: where the target can express a joint angle, it keeps it.
pub const COORDINATE_WEIGHT: f64 = 30.0;

/// The built-in match table (src/retarget/default_match.toml).
pub const DEFAULT_MATCH: &str = include_str!("default_match.toml");

/// Reads a match table (`[sites] name = { position = .., rotation = .. }`).
pub fn read_match(text: &str, label: &str) -> Result<BTreeMap<String, Weights>, RetargetError> {
    let m: MatchFile = toml::from_str(text).map_err(|e| {
        RetargetError::Data(format!("{label}: {}", e.to_string().replace('\n', " ")))
    })?;
    Ok(m.sites)
}

/// Reads a match table file.
pub fn read_match_file(path: &Path) -> Result<BTreeMap<String, Weights>, RetargetError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| RetargetError::Data(format!("{}: {e}", path.display())))?;
    read_match(&text, &path.display().to_string())
}

/// World pose of a site.
#[derive(Debug, Clone, Copy)]
pub struct SitePose {
    pub pos: Vector3<f64>,
    pub rot: Matrix3<f64>,
}

/// Poses of `sites` on `model` at each configuration.
pub fn site_poses(
    model: &Model,
    qpos: &[Vec<f64>],
    sites: &[String],
) -> Result<Vec<Vec<SitePose>>, RetargetError> {
    let ids: Vec<usize> = sites
        .iter()
        .map(|s| model.site_id(s))
        .collect::<Result<_, _>>()?;
    let mut d = model.make_data();
    qpos.iter()
        .map(|q| {
            d.set_pose(q)?;
            Ok(ids
                .iter()
                .map(|&s| SitePose {
                    pos: Vector3::from(d.site_pos(s)),
                    rot: Matrix3::from_row_slice(&d.site_mat(s)),
                })
                .collect())
        })
        .collect()
}

/// Solver settings.
#[derive(Debug, Clone, Copy)]
pub struct FitOptions {
    /// Pull towards the previous frame's coordinates (per rad^2), against jitter.
    pub smoothness: f64,
    pub max_iterations: usize,
    /// Converged when the largest coordinate step is below this (rad or m).
    pub step_tolerance: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            smoothness: 1e-6,
            max_iterations: 200,
            step_tolerance: 1e-10,
        }
    }
}

/// The fit of one frame.
#[derive(Debug, Clone)]
pub struct FrameFit {
    pub qpos: Vec<f64>,
    /// Weighted squared residual.
    pub cost: f64,
    pub iterations: usize,
}

/// A fitter for one target model and one set of sites.
pub struct Fitter {
    model: Model,
    sites: Vec<(usize, Weights)>,
    /// Columns: independent DoF addresses.
    independent: Vec<usize>,
    /// (qpos adr, dof adr, lo, hi) of limited hinges and slides.
    limits: Vec<(usize, usize, f64, f64)>,
    options: FitOptions,
    /// Coordinate targets: (qpos address, independent column, weight per rad or m).
    coordinates: Vec<(usize, usize, f64)>,
}

impl Fitter {
    /// Also pulls the named coordinates (independent hinges and slides of the target) towards
    /// given values, with `weight` per rad (or m); returns the names taken, in the order
    /// [`Fitter::fit_frame`] expects their values.
    pub fn with_coordinates(&mut self, names: &[String], weight: f64) -> Vec<String> {
        let index = self.model.index();
        let mut taken = Vec::new();
        for n in names {
            if let Some(j) = index.joint(n).map(|j| &index.joints[j])
                && j.kind.nq() == 1
                && let Some(col) = self.independent.iter().position(|&d| d == j.dof_adr)
            {
                self.coordinates.push((j.qpos_adr, col, weight));
                taken.push(n.clone());
            }
        }
        taken
    }

    /// `sites`: target-model site names with weights; every name must exist on the model.
    pub fn new(
        model: &Model,
        sites: &BTreeMap<String, Weights>,
        options: FitOptions,
    ) -> Result<Fitter, RetargetError> {
        let index = model.index();
        let mut chosen = Vec::new();
        let missing: Vec<&str> = sites
            .keys()
            .filter(|s| index.site(s).is_none())
            .map(String::as_str)
            .collect();
        if !missing.is_empty() {
            return Err(RetargetError::MissingSites {
                model: model.label().to_owned(),
                sites: missing.join(", "),
            });
        }
        for (name, w) in sites {
            chosen.push((index.site(name).expect("checked"), *w));
        }
        let (independent, _) = model.coupling_map(model.qpos0());
        let limits = index
            .joints
            .iter()
            .filter(|j| j.kind.nq() == 1 && independent.contains(&j.dof_adr))
            .filter_map(|j| j.range.map(|[lo, hi]| (j.qpos_adr, j.dof_adr, lo, hi)))
            .collect();
        Ok(Fitter {
            model: model.clone(),
            sites: chosen,
            independent,
            limits,
            options,
            coordinates: Vec::new(),
        })
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Independent DoF count (columns of the fit).
    pub fn independent_dofs(&self) -> usize {
        self.independent.len()
    }

    /// Residual and Jacobian (in independent coordinates) at the data's current kinematics.
    fn linearise(
        &self,
        d: &Data,
        q: &[f64],
        targets: &[SitePose],
        coords: &[f64],
        jac: bool,
    ) -> (DVector<f64>, Option<DMatrix<f64>>) {
        let nv = self.model.nv();
        let n = self.sites.len();
        let nc = self.coordinates.len();
        let mut r = DVector::zeros(6 * n + nc);
        let mut jfull = if jac {
            Some(DMatrix::zeros(6 * n, nv))
        } else {
            None
        };
        assert_eq!(coords.len(), nc, "one value per coordinate target");
        let (mut jp, mut jr) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
        for (i, ((s, w), t)) in self.sites.iter().zip(targets).enumerate() {
            // A site not seen in this frame (NaN target) contributes nothing.
            if !t.pos.iter().all(|x| x.is_finite()) {
                continue;
            }
            let p = Vector3::from(d.site_pos(*s));
            let rot = Matrix3::from_row_slice(&d.site_mat(*s));
            let ep = (t.pos - p) * w.position;
            // sin(angle) times the axis of R* R': the rotation error, exact to first order and
            // free of the arc-cosine's NaN when rounding leaves R slightly non-orthogonal.
            let e = t.rot * rot.transpose();
            let er =
                0.5 * Vector3::new(
                    e[(2, 1)] - e[(1, 2)],
                    e[(0, 2)] - e[(2, 0)],
                    e[(1, 0)] - e[(0, 1)],
                ) * w.rotation;
            r.fixed_rows_mut::<3>(6 * i).copy_from(&ep);
            r.fixed_rows_mut::<3>(6 * i + 3).copy_from(&er);
            if let Some(j) = jfull.as_mut() {
                d.site_jacobian(*s, &mut jp, &mut jr);
                for k in 0..3 {
                    for c in 0..nv {
                        j[(6 * i + k, c)] = jp[k * nv + c] * w.position;
                        j[(6 * i + 3 + k, c)] = jr[k * nv + c] * w.rotation;
                    }
                }
            }
        }
        for (i, ((adr, _, w), v)) in self.coordinates.iter().zip(coords).enumerate() {
            r[6 * n + i] = w * (v - q[*adr]);
        }
        let jac = jfull.map(|j| {
            let mut jt = DMatrix::zeros(6 * n + nc, self.independent.len());
            jt.rows_mut(0, 6 * n)
                .copy_from(&(j.rows(0, 6 * n) * self.model.coupling_map(q).1));
            for (i, (_, col, w)) in self.coordinates.iter().enumerate() {
                jt[(6 * n + i, *col)] = *w;
            }
            jt
        });
        (r, jac)
    }

    fn project(&self, q: &mut [f64]) {
        for &(adr, _, lo, hi) in &self.limits {
            q[adr] = q[adr].clamp(lo, hi);
        }
        self.model.apply_couplings(q);
    }

    /// Fits one frame from `start`, pulled towards `previous` when given.
    /// `coords`: values of the coordinate targets (see [`Fitter::with_coordinates`]).
    pub fn fit_frame(
        &self,
        d: &mut Data,
        targets: &[SitePose],
        coords: &[f64],
        start: &[f64],
        previous: Option<&[f64]>,
        time: f64,
    ) -> Result<FrameFit, RetargetError> {
        let (nv, ni) = (self.model.nv(), self.independent.len());
        let mut q = start.to_vec();
        self.project(&mut q);
        d.set_pose(&q)?;
        let mu = self.options.smoothness;
        let pull = |q: &[f64]| -> DVector<f64> {
            let mut v = vec![0.0; nv];
            if let Some(p) = previous {
                self.model.differentiate_pos(&mut v, 1.0, q, p);
            }
            DVector::from_iterator(ni, self.independent.iter().map(|&k| v[k]))
        };
        let cost_of = |r: &DVector<f64>, q: &[f64]| r.norm_squared() + mu * pull(q).norm_squared();
        let (mut r, mut j) = self.linearise(d, &q, targets, coords, true);
        let mut cost = cost_of(&r, &q);
        let mut lambda = 1e-6;
        for it in 0..self.options.max_iterations {
            let jm = j.as_ref().expect("jacobian");
            let jtj = jm.transpose() * jm;
            let g = jm.transpose() * &r + pull(&q) * mu;
            // Active set: coordinates at a limit whose step would leave the range stay fixed.
            let mut fixed = vec![false; ni];
            let mut step;
            loop {
                let mut h = jtj.clone();
                let mut rhs = g.clone();
                for c in 0..ni {
                    h[(c, c)] += mu + lambda * (1.0 + jtj[(c, c)]);
                    if fixed[c] {
                        h.row_mut(c).fill(0.0);
                        h.column_mut(c).fill(0.0);
                        h[(c, c)] = 1.0;
                        rhs[c] = 0.0;
                    }
                }
                step = h
                    .cholesky()
                    .map(|ch| ch.solve(&rhs))
                    .unwrap_or_else(|| DVector::zeros(ni));
                let mut changed = false;
                for &(adr, dof, lo, hi) in &self.limits {
                    let Some(c) = self.independent.iter().position(|&k| k == dof) else {
                        continue;
                    };
                    if !fixed[c]
                        && ((q[adr] <= lo && step[c] < 0.0) || (q[adr] >= hi && step[c] > 0.0))
                    {
                        fixed[c] = true;
                        changed = true;
                    }
                }
                if !changed {
                    break;
                }
            }
            let mut full = vec![0.0; nv];
            for (c, &k) in self.independent.iter().enumerate() {
                full[k] = step[c];
            }
            let mut trial = q.clone();
            self.model.integrate_pos(&mut trial, &full, 1.0);
            self.project(&mut trial);
            d.set_pose(&trial)?;
            let (rt, _) = self.linearise(d, &trial, targets, coords, false);
            let trial_cost = cost_of(&rt, &trial);
            let max_step = step.amax();
            if trial_cost <= cost {
                let done = max_step < self.options.step_tolerance
                    || cost - trial_cost <= 1e-15 * cost.max(1e-300);
                q = trial;
                cost = trial_cost;
                lambda = (lambda / 3.0).max(1e-12);
                let (r2, j2) = self.linearise(d, &q, targets, coords, true);
                r = r2;
                j = j2;
                if done {
                    return Ok(FrameFit {
                        qpos: q,
                        cost,
                        iterations: it + 1,
                    });
                }
            } else {
                lambda *= 4.0;
                d.set_pose(&q)?;
                if max_step < self.options.step_tolerance || lambda > 1e12 {
                    return Ok(FrameFit {
                        qpos: q,
                        cost,
                        iterations: it + 1,
                    });
                }
            }
        }
        Err(RetargetError::NoConvergence {
            time,
            iterations: self.options.max_iterations,
        })
    }
}
