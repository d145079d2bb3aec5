//! The two imitation reward structures of the benchmark paper (its Table II; musclemimic.md),
//! with weights and temperatures from a TOML file so that the paper's re-weighting experiments
//! (its Section V.D) can be run.
//!
//! `hyfydy-il` (DeepMimic-style, HyFyDy-IL):
//!   R = w_pos exp(-b_pos sum_i (q_i - q*_i)^2) + w_vel exp(-b_vel sum_i (qd_i - qd*_i)^2)
//!     + w_root exp(-b_root |p_root - p*_root|^2) + w_eff C_eff + w_deff C_deff,
//! over the joint (non-root) coordinates, with C_eff = (1/M) sum_m e_m^2 and
//! C_deff = (1/M) sum_m (e_m - e_m,prev)^2 over the M muscles' excitations. The paper writes
//! "- w C" with w = -2 in its table; the penalty is meant, so here R adds w C with w = -2. Its
//! normaliser "mean" is read as the mean over muscles.
//!
//! `musclemimic` (exp(-b * mean squared error) per term, MuscleMimic):
//!   qpos, qvel over the joint coordinates; root: the root coordinates' error (translation, and
//!   rotation as an angle, by mj_differentiatePos); root velocity: the root's qvel error; site
//!   position, rotation (angle), linear and angular velocity of the mimic sites relative to the
//!   pelvis site, in its frame (`sites`).

use std::collections::BTreeMap;
use std::path::Path;

use super::MirlError;

/// Which reward structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum RewardKind {
    HyfydyIl,
    MuscleMimic,
}

impl RewardKind {
    pub fn parse(name: &str) -> Result<RewardKind, MirlError> {
        match name {
            "hyfydy-il" => Ok(RewardKind::HyfydyIl),
            "musclemimic" => Ok(RewardKind::MuscleMimic),
            other => Err(MirlError::Invalid(format!(
                "unknown reward `{other}` (hyfydy-il or musclemimic)"
            ))),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            RewardKind::HyfydyIl => "hyfydy-il",
            RewardKind::MuscleMimic => "musclemimic",
        }
    }
    /// The structure's terms, in the order `RewardTerms` reports them.
    pub fn terms(self) -> &'static [&'static str] {
        match self {
            RewardKind::HyfydyIl => &["pos", "vel", "root", "eff", "delta_eff"],
            RewardKind::MuscleMimic => &[
                "qpos",
                "qvel",
                "root",
                "root_vel",
                "site_pos",
                "site_rot",
                "site_ang_vel",
                "site_lin_vel",
            ],
        }
    }
}

/// A term's temperature (beta) and weight.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Term {
    pub beta: f64,
    pub weight: f64,
}

/// A reward structure with its coefficients, in `RewardKind::terms` order.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RewardConfig {
    pub kind: RewardKind,
    pub terms: Vec<Term>,
}

/// The paper's Table II.
pub const DEFAULT_TOML: &str = include_str!("rewards.toml");

impl RewardConfig {
    /// The paper's coefficients for `kind`.
    pub fn paper(kind: RewardKind) -> RewardConfig {
        Self::from_toml(DEFAULT_TOML, "built-in rewards.toml", kind).expect("built-in table")
    }

    /// The table `[<kind name>]` of a TOML file: one `name = { beta = .., weight = .. }` per
    /// term; terms left out keep the paper's values, unknown names are errors.
    pub fn read(path: &Path, kind: RewardKind) -> Result<RewardConfig, MirlError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| MirlError::Invalid(format!("{}: {e}", path.display())))?;
        let mut config = Self::paper(kind);
        let given = Self::table(&text, &path.display().to_string(), kind)?;
        for (name, term) in given {
            let k = kind
                .terms()
                .iter()
                .position(|t| *t == name)
                .expect("checked");
            config.terms[k] = term;
        }
        Ok(config)
    }

    fn from_toml(text: &str, label: &str, kind: RewardKind) -> Result<RewardConfig, MirlError> {
        let given = Self::table(text, label, kind)?;
        let terms = kind
            .terms()
            .iter()
            .map(|name| {
                given.get(*name).copied().ok_or_else(|| {
                    MirlError::Invalid(format!("{label}: [{}] lacks `{name}`", kind.name()))
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(RewardConfig { kind, terms })
    }

    fn table(
        text: &str,
        label: &str,
        kind: RewardKind,
    ) -> Result<BTreeMap<String, Term>, MirlError> {
        let all: BTreeMap<String, BTreeMap<String, Term>> = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start].lines().count().max(1))
                .unwrap_or(0);
            MirlError::Invalid(format!("{label}:{line}: {}", e.message()))
        })?;
        if let Some(section) = all.keys().find(|k| RewardKind::parse(k).is_err()) {
            return Err(MirlError::Invalid(format!(
                "{label}: unknown section [{section}] (hyfydy-il or musclemimic)"
            )));
        }
        let table = all.get(kind.name()).cloned().unwrap_or_default();
        for (name, term) in &table {
            if !kind.terms().contains(&name.as_str()) {
                return Err(MirlError::Invalid(format!(
                    "{label}: [{}] has no term `{name}` (terms: {})",
                    kind.name(),
                    kind.terms().join(", ")
                )));
            }
            if !(term.beta.is_finite() && term.beta >= 0.0 && term.weight.is_finite()) {
                return Err(MirlError::Invalid(format!(
                    "{label}: [{}] {name}: beta must be finite and >= 0, weight finite",
                    kind.name()
                )));
            }
        }
        Ok(table)
    }
}

/// The errors a reward compares, for one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Errors {
    /// Sum and mean over joint coordinates of squared position and velocity errors.
    pub joint_pos_sum: f64,
    pub joint_pos_mean: f64,
    pub joint_vel_sum: f64,
    pub joint_vel_mean: f64,
    /// |root position error|^2 (m^2), and the mean square of the root coordinates' and root
    /// velocities' errors.
    pub root_pos_sq: f64,
    pub root_coord_mean: f64,
    pub root_vel_mean: f64,
    /// Means over the relative mimic sites.
    pub site_pos_mean: f64,
    pub site_rot_mean: f64,
    pub site_ang_vel_mean: f64,
    pub site_lin_vel_mean: f64,
    /// C_eff and C_deff.
    pub effort: f64,
    pub delta_effort: f64,
}

impl RewardConfig {
    /// The reward and its terms' contributions (weight times value), in `terms` order.
    pub fn evaluate(&self, e: &Errors, contributions: &mut [f64]) -> f64 {
        let g = |k: usize, err: f64| {
            let t = self.terms[k];
            t.weight * (-t.beta * err).exp()
        };
        let values: [f64; 8] = match self.kind {
            RewardKind::HyfydyIl => [
                g(0, e.joint_pos_sum),
                g(1, e.joint_vel_sum),
                g(2, e.root_pos_sq),
                self.terms[3].weight * e.effort,
                self.terms[4].weight * e.delta_effort,
                0.0,
                0.0,
                0.0,
            ],
            RewardKind::MuscleMimic => [
                g(0, e.joint_pos_mean),
                g(1, e.joint_vel_mean),
                g(2, e.root_coord_mean),
                g(3, e.root_vel_mean),
                g(4, e.site_pos_mean),
                g(5, e.site_rot_mean),
                g(6, e.site_ang_vel_mean),
                g(7, e.site_lin_vel_mean),
            ],
        };
        let n = self.terms.len();
        contributions[..n].copy_from_slice(&values[..n]);
        values[..n].iter().sum()
    }
}
