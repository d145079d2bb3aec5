//! Trained policies in the benchmark (feature `rl`): checked against the run's models, and
//! rolled out along each reference as the pipeline `policy` (see `mirl::rollout`).

use super::{BenchmarkError, Options};
use crate::mirl::PolicySpec;
use crate::retarget::Reference;
use crate::solve::{ElasticMuscles, InverseResult};

/// Each policy names a model of the run, once; this build must be able to run policies.
pub(super) fn check_policies(options: &Options) -> Result<(), BenchmarkError> {
    for (k, (model, spec)) in options.policies.iter().enumerate() {
        if !options.models.contains(model) {
            return Err(BenchmarkError::Invalid(format!(
                "policy {}: model `{model}` is not among the run's models ({})",
                spec.file.display(),
                options.models.join(", ")
            )));
        }
        if options.policies[..k].iter().any(|(m, _)| m == model) {
            return Err(BenchmarkError::Invalid(format!(
                "policy {}: model `{model}` already has a policy (one per model)",
                spec.file.display()
            )));
        }
        if !cfg!(feature = "rl") {
            return Err(BenchmarkError::Invalid(format!(
                "policy {}: this build has no policy support; build with `--features rl` \
                 (cargo run --release --features rl --bin compare)",
                spec.file.display()
            )));
        }
    }
    Ok(())
}

#[cfg(feature = "rl")]
pub(super) fn roll_out_policy(
    reference: &Reference,
    spec: &PolicySpec,
    elastic: Option<&ElasticMuscles>,
) -> Result<InverseResult, BenchmarkError> {
    let millard = if spec.elastic {
        elastic.map(|e| e.0.clone())
    } else {
        None
    };
    crate::mirl::rollout::policy_result(reference, spec, millard)
        .map_err(|e| BenchmarkError::Invalid(format!("policy {}: {e}", spec.file.display())))
}

#[cfg(not(feature = "rl"))]
pub(super) fn roll_out_policy(
    _: &Reference,
    spec: &PolicySpec,
    _: Option<&ElasticMuscles>,
) -> Result<InverseResult, BenchmarkError> {
    Err(BenchmarkError::Invalid(format!(
        "policy {}: this build has no policy support (feature `rl`)",
        spec.file.display()
    )))
}
