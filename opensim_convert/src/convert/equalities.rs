//! The joint equalities of a conversion (MuJoCo `<equality><joint>`): couplers, locked
//! coordinates, constant axes and fitted functions, with the helper joints and twins that carry
//! a degree-8 composite ([`super::polyfit`]).

use std::collections::{BTreeMap, BTreeSet};

use super::function::Function;
use super::model::OsimModel;
use super::polyfit::{self, PolyFit};

/// `joint1 = sum_k polycoef[k] joint2^k` (every converted joint's reference is 0).
pub(super) struct Equality {
    pub(super) joint1: String,
    pub(super) joint2: Option<String>,
    pub(super) polycoef: [f64; 5],
}

#[derive(Default)]
pub(super) struct Equalities {
    /// In dependency order: a helper before the twins it drives.
    pub(super) list: Vec<Equality>,
    /// Per driver coordinate: its helper joints (h_lo, h_hi) with their values at the default
    /// pose.
    pub(super) helpers: BTreeMap<String, [(String, f64); 2]>,
    /// Per fitted joint with a composite: its twins with their values at the default pose.
    pub(super) twins: BTreeMap<String, Vec<(String, f64)>>,
}

impl Equalities {
    /// `joint` held at `value`.
    pub(super) fn fixed(&mut self, joint: &str, value: f64) {
        self.list.push(Equality {
            joint1: joint.to_owned(),
            joint2: None,
            polycoef: [value, 0.0, 0.0, 0.0, 0.0],
        });
    }

    /// `joint` = `fit` of `driver`, fitted over `range`; `x0` is the driver's default value.
    /// A composite adds the driver's helpers (once) and the joint's two twins, which the
    /// caller places on the joint's axis, next to it (their names and default values are
    /// returned and kept in `twins`).
    pub(super) fn fitted(
        &mut self,
        joint: &str,
        driver: &str,
        fit: &PolyFit,
        range: [f64; 2],
        x0: f64,
    ) -> Vec<(String, f64)> {
        self.list.push(Equality {
            joint1: joint.to_owned(),
            joint2: Some(driver.to_owned()),
            polycoef: fit.quartic,
        });
        let Some(twins) = &fit.twins else {
            return Vec::new();
        };
        let g = polyfit::helpers(range[0], range[1]);
        if !self.helpers.contains_key(driver) {
            let names = ["lo", "hi"].map(|s| format!("{driver}_helper_{s}"));
            for (name, p) in names.iter().zip(&g) {
                self.list.push(Equality {
                    joint1: name.clone(),
                    joint2: Some(driver.to_owned()),
                    polycoef: *p,
                });
            }
            let [lo, hi] = names;
            self.helpers.insert(
                driver.to_owned(),
                [
                    (lo, polyfit::poly(&g[0], x0)),
                    (hi, polyfit::poly(&g[1], x0)),
                ],
            );
        }
        let helpers = self.helpers[driver].clone();
        let mut out = Vec::new();
        for ((helper, g0), (p, side)) in helpers.iter().zip(twins.iter().zip(["lo", "hi"])) {
            let name = format!("{joint}_{side}");
            self.list.push(Equality {
                joint1: name.clone(),
                joint2: Some(helper.clone()),
                polycoef: *p,
            });
            out.push((name, polyfit::poly(p, *g0)));
        }
        self.twins.insert(joint.to_owned(), out.clone());
        out
    }
}

/// The model's couplers in dependency order (a driver's coupler before those it drives), or the
/// line of the first coupler when they form a cycle.
pub(super) fn coupler_order(model: &OsimModel) -> Result<Vec<usize>, usize> {
    let mut order: Vec<usize> = Vec::new();
    let mut placed: BTreeSet<&str> = BTreeSet::new();
    while order.len() < model.couplers.len() {
        let before = order.len();
        for (i, c) in model.couplers.iter().enumerate() {
            let pending = model.couplers.iter().any(|o| o.dependent == c.independent)
                && !placed.contains(c.independent.as_str());
            if !order.contains(&i) && !pending {
                order.push(i);
                placed.insert(c.dependent.as_str());
            }
        }
        if order.len() == before {
            return Err(model.couplers[0].line);
        }
    }
    Ok(order)
}

/// How far `f`'s quartic over `range` misses, in units of the composite's threshold (0 where
/// within), so that slides and hinges compare.
pub(super) fn quartic_miss(f: &Function, [lo, hi]: [f64; 2], slide: bool) -> f64 {
    let miss = f.quartic(lo, hi).1 / polyfit::composite_above(slide);
    if miss > 1.0 { miss } else { 0.0 }
}

/// MuJoCo's limit on the degrees of freedom of one body.
const MAX_BODY_DOFS: usize = 6;

/// Which of a body's fitted joints get a composite, whose two twins are more joints on that
/// body: those whose quartic misses by more than its threshold (`misses`: the miss in units of
/// the threshold, 0 where within), the largest first, while the body stays within MuJoCo's six
/// degrees of freedom (`dofs`: what it has without twins).
pub(super) fn composite_budget(misses: &[f64], dofs: usize) -> Vec<bool> {
    let mut order: Vec<usize> = (0..misses.len()).filter(|&i| misses[i] > 0.0).collect();
    order.sort_by(|&a, &b| misses[b].total_cmp(&misses[a]));
    let mut granted = vec![false; misses.len()];
    let mut dofs = dofs;
    for i in order {
        if dofs + 2 <= MAX_BODY_DOFS {
            granted[i] = true;
            dofs += 2;
        }
    }
    granted
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composites_go_to_the_largest_misses_within_six_dofs() {
        // The knee of gait10dof18musc: a hinge and two fitted slides (0.34 and 0.12 mm, in
        // units of the 0.05 mm threshold).
        assert_eq!(composite_budget(&[6.8, 2.4], 3), vec![true, false]);
        assert_eq!(composite_budget(&[2.4, 6.8], 3), vec![false, true]);
        // A moving point with two fitted components and one within its threshold.
        assert_eq!(
            composite_budget(&[17.6, 0.0, 17.4], 2),
            vec![true, false, true]
        );
        assert_eq!(
            composite_budget(&[1.0, 1.0, 1.0], 3),
            vec![true, false, false]
        );
    }
}
