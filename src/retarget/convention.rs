//! Joint-angle and muscle-name conventions of the model families the benchmark meets.
//!
//! MyoSuite / MyoFullBody (and Rajagopal 2016, which it derives from) count knee flexion
//! positive; OpenSim's gait2392 family (gait2354, gait10dof18musc, SCONE's H0918) counts it
//! negative, with the knee's range below zero ([-120, 10] deg). Models converted from OpenSim
//! keep their own convention, so stages that compare a model with MyoSuite-convention data
//! (walk fitting, scoring) turn its angles with [`flexion_sign`]. The gait2392 family also
//! lumps muscles that MyoSuite splits ([`myosuite_names`]).

use crate::sim::{JointKind, Model};

/// +1 where joint `j` follows MyoSuite's sign convention, -1 for a gait2392-style knee (a hinge
/// named `knee_angle*` whose range, limited or nominal, lies below 0.35 rad and reaches below
/// -1 rad).
pub fn flexion_sign(model: &Model, j: usize) -> f64 {
    let info = &model.index().joints[j];
    let [lo, hi] = info.range.unwrap_or(info.nominal_range);
    if info.kind == JointKind::Hinge
        && info.name.starts_with("knee_angle")
        && hi <= 0.35
        && lo < -1.0
    {
        -1.0
    } else {
        1.0
    }
}

/// The MyoSuite muscles a gait2392-family muscle stands for (right or left, by suffix).
pub fn myosuite_names(muscle: &str) -> Vec<String> {
    let (base, side) = match muscle.rsplit_once('_') {
        Some((b, s @ ("r" | "l"))) => (b, s),
        _ => return Vec::new(),
    };
    let names: &[&str] = match base {
        "gastroc" | "med_gas" => &["gasmed", "gaslat"],
        "lat_gas" => &["gaslat"],
        "vasti" => &["vaslat", "vasmed", "vasint"],
        "vas_lat" => &["vaslat"],
        "vas_med" => &["vasmed"],
        "vas_int" => &["vasint"],
        "rect_fem" => &["recfem"],
        "hamstrings" => &["semimem", "semiten", "bflh"],
        "bifemlh" => &["bflh"],
        "bifemsh" => &["bfsh"],
        "glut_max" => &["glmax1", "glmax2", "glmax3"],
        "glut_max1" => &["glmax1"],
        "glut_max2" => &["glmax2"],
        "glut_max3" => &["glmax3"],
        "glut_med" => &["glmed1", "glmed2", "glmed3"],
        "glut_med1" => &["glmed1"],
        "glut_med2" => &["glmed2"],
        "glut_med3" => &["glmed3"],
        "iliopsoas" => &["iliacus", "psoas"],
        "tib_ant" => &["tibant"],
        "tib_post" => &["tibpost"],
        "add_long" => &["addlong"],
        _ => &[],
    };
    names.iter().map(|n| format!("{n}_{side}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lumped_muscles_name_their_myosuite_parts() {
        assert_eq!(
            myosuite_names("vasti_l"),
            ["vaslat_l", "vasmed_l", "vasint_l"]
        );
        assert_eq!(myosuite_names("rect_fem_r"), ["recfem_r"]);
        assert!(myosuite_names("soleus_r").is_empty());
        assert!(myosuite_names("vasti").is_empty());
    }
}
