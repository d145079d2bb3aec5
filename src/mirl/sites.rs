//! The mimic sites in the pelvis site's frame: what MuscleMimic's relative site rewards compare
//! (musclemimic 0.1.0; ../shared/notes/musclemimic.md). With the pelvis site at p_p with
//! orientation R_p, linear velocity v_p and angular velocity w_p (all world), a site s at
//! (p_s, R_s, v_s, w_s) is, relative to the pelvis and in its frame,
//!
//!   position  R_p^T (p_s - p_p)              orientation        R_p^T R_s
//!   velocity  R_p^T (v_s - v_p - w_p x (p_s - p_p))   angular velocity   R_p^T (w_s - w_p),
//!
//! the first being the time derivative of the relative position. Site velocities are the site
//! Jacobians (`mj_jacSite`) times qvel.

use crate::sim::{Data, Model};

/// One site relative to the pelvis site, in the pelvis site's frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RelativeSite {
    pub pos: [f64; 3],
    /// Row-major rotation matrix.
    pub rot: [f64; 9],
    pub lin_vel: [f64; 3],
    pub ang_vel: [f64; 3],
}

/// Measures the mimic sites of one model; holds its Jacobian buffers, so measuring allocates
/// nothing.
#[derive(Debug, Clone)]
pub struct SiteProbe {
    /// Pelvis site first, then the others.
    pub sites: Vec<usize>,
    pub names: Vec<String>,
    jacp: Vec<f64>,
    jacr: Vec<f64>,
    world: Vec<[[f64; 3]; 2]>,
}

/// MuscleMimic's mimic sites that `model` has, pelvis first (`mjcf::MIMIC_SITES`).
pub fn mimic_sites(model: &Model) -> Vec<(usize, String)> {
    crate::mjcf::MIMIC_SITES
        .iter()
        .filter_map(|(name, _)| Some((model.index().site(name)?, name.to_string())))
        .collect()
}

fn mat_t_vec(r: &[f64; 9], v: [f64; 3]) -> [f64; 3] {
    [
        r[0] * v[0] + r[3] * v[1] + r[6] * v[2],
        r[1] * v[0] + r[4] * v[1] + r[7] * v[2],
        r[2] * v[0] + r[5] * v[1] + r[8] * v[2],
    ]
}

fn mat_t_mat(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = (0..3).map(|k| a[3 * k + i] * b[3 * k + j]).sum();
        }
    }
    out
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The angle (rad) of the rotation that takes `a` to `b` (row-major rotation matrices).
pub fn rotation_angle(a: &[f64; 9], b: &[f64; 9]) -> f64 {
    let trace: f64 = (0..3)
        .map(|i| (0..3).map(|k| a[3 * k + i] * b[3 * k + i]).sum::<f64>())
        .sum();
    ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

impl SiteProbe {
    /// A probe of the model's mimic sites; the model must have `pelvis_mimic`.
    pub fn new(model: &Model) -> Option<SiteProbe> {
        let found = mimic_sites(model);
        if found.first().map(|(_, n)| n.as_str()) != Some("pelvis_mimic") {
            return None;
        }
        let nv = model.nv();
        Some(SiteProbe {
            sites: found.iter().map(|(s, _)| *s).collect(),
            world: vec![[[0.0; 3]; 2]; found.len()],
            names: found.into_iter().map(|(_, n)| n).collect(),
            jacp: vec![0.0; 3 * nv],
            jacr: vec![0.0; 3 * nv],
        })
    }

    /// The sites after the pelvis, relative to it, into `out` (one per site after the first).
    /// Needs the data's kinematics at its current qpos and qvel.
    pub fn measure(&mut self, data: &Data, out: &mut [RelativeSite]) {
        assert_eq!(
            out.len() + 1,
            self.sites.len(),
            "one output per non-pelvis site"
        );
        let qvel = data.qvel();
        for (k, &s) in self.sites.iter().enumerate() {
            data.site_jacobian(s, &mut self.jacp, &mut self.jacr);
            let nv = qvel.len();
            let dot = |jac: &[f64], r: usize| -> f64 {
                jac[r * nv..(r + 1) * nv]
                    .iter()
                    .zip(qvel)
                    .map(|(j, q)| j * q)
                    .sum()
            };
            let v = [
                [0, 1, 2].map(|r| dot(&self.jacp, r)),
                [0, 1, 2].map(|r| dot(&self.jacr, r)),
            ];
            self.world[k] = v;
        }
        let (pp, rp) = (data.site_pos(self.sites[0]), data.site_mat(self.sites[0]));
        let [vp, wp] = self.world[0];
        for (k, o) in out.iter_mut().enumerate() {
            let s = self.sites[k + 1];
            let d = sub(data.site_pos(s), pp);
            let [vs, ws] = self.world[k + 1];
            *o = RelativeSite {
                pos: mat_t_vec(&rp, d),
                rot: mat_t_mat(&rp, &data.site_mat(s)),
                lin_vel: mat_t_vec(&rp, sub(sub(vs, vp), cross(wp, d))),
                ang_vel: mat_t_vec(&rp, sub(ws, wp)),
            };
        }
    }
}
