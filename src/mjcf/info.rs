//! Model statistics, as `mjcf info` prints them.

use crate::sim::Model;

/// Counts that characterise a musculoskeletal model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelInfo {
    pub model: String,
    pub nq: usize,
    pub nv: usize,
    pub nu: usize,
    pub muscles: usize,
    pub tendons: usize,
    pub bodies: usize,
    pub joints: usize,
    pub sites: usize,
    pub equality_constraints: usize,
    /// nv minus the joints fixed by active joint-equality constraints.
    pub independent_dofs: usize,
    /// kg
    pub total_mass: f64,
}

/// Statistics of a compiled model.
pub fn info(model: &Model) -> ModelInfo {
    let index = model.index();
    ModelInfo {
        model: model.label().to_owned(),
        nq: model.nq(),
        nv: model.nv(),
        nu: model.nu(),
        muscles: index.muscles().len(),
        tendons: model.ntendon(),
        // Body 0 is MuJoCo's world body, not a segment.
        bodies: model.nbody() - 1,
        joints: index.joints.len(),
        sites: model.nsite(),
        equality_constraints: model.equalities().len(),
        independent_dofs: model.independent_dofs(),
        total_mass: model.total_mass(),
    }
}

impl std::fmt::Display for ModelInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "model                 {}", self.model)?;
        writeln!(f, "nq                    {}", self.nq)?;
        writeln!(f, "nv                    {}", self.nv)?;
        writeln!(f, "nu (actuators)        {}", self.nu)?;
        writeln!(f, "muscles               {}", self.muscles)?;
        writeln!(f, "tendons               {}", self.tendons)?;
        writeln!(f, "bodies                {}", self.bodies)?;
        writeln!(f, "joints                {}", self.joints)?;
        writeln!(f, "sites                 {}", self.sites)?;
        writeln!(f, "equality constraints  {}", self.equality_constraints)?;
        writeln!(f, "independent DoF       {}", self.independent_dofs)?;
        write!(f, "total mass            {:.3} kg", self.total_mass)
    }
}
