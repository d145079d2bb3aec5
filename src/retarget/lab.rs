//! The lab frame of recorded data (OpenSim's ground: x forward, y up, z right; markers, IK
//! pelvis translations, force-plate forces and centres of pressure) in a model's world frame.
//!
//! - MyoSuite models (MyoFullBody, MM240; a free joint `root`): forward is -y, up z, right -x,
//!   so lab (x, y, z) is world (-z, -x, y), and the IK's pelvis translation is added to the
//!   root's default horizontal position (the `Full Body` body sits at x -0.025, y 0.1).
//! - Models with OpenSim's pelvis coordinates (converted by `mjcf from-osim`, whose ground is
//!   OpenSim's turned +90 degrees about x; MM240-2D's planar root): lab x and y are where
//!   `pelvis_tx` and `pelvis_ty` move the pelvis, z their cross product, the origin where the
//!   pelvis is with its translations at zero (read off the model, so any such model works).

use nalgebra::{Matrix3, Vector3};

use crate::sim::{JointKind, Model};

/// A rigid map from lab coordinates to a model's world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabFrame {
    pub rotation: Matrix3<f64>,
    pub offset: Vector3<f64>,
}

impl LabFrame {
    /// The lab frame of `model`'s recorded motion (see the module doc).
    pub fn of(model: &Model) -> LabFrame {
        let index = model.index();
        match index
            .joint("root")
            .filter(|&j| index.joints[j].kind == JointKind::Free)
        {
            Some(j) => {
                let a = index.joints[j].qpos_adr;
                let q0 = model.qpos0();
                LabFrame {
                    rotation: Matrix3::new(0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0),
                    offset: Vector3::new(q0[a], q0[a + 1], 0.0),
                }
            }
            None => Self::from_pelvis(model).unwrap_or(LabFrame {
                rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0),
                offset: Vector3::zeros(),
            }),
        }
    }

    /// The frame `pelvis_tx` and `pelvis_ty` span: each moved by 1 m from zero.
    fn from_pelvis(model: &Model) -> Option<LabFrame> {
        let index = model.index();
        let tx = index.joint("pelvis_tx")?;
        let ty = index.joint("pelvis_ty")?;
        let body = index.joints[tx].body;
        let mut q = model.qpos0().to_vec();
        let translations: Vec<usize> = ["pelvis_tx", "pelvis_ty", "pelvis_tz"]
            .iter()
            .filter_map(|n| index.joint(n))
            .map(|j| index.joints[j].qpos_adr)
            .collect();
        translations.iter().for_each(|&a| q[a] = 0.0);
        let mut d = model.make_data();
        let mut at = |q: &[f64]| -> Option<Vector3<f64>> {
            d.set_pose(q).ok()?;
            Some(Vector3::from(d.body_pos(body)))
        };
        let origin = at(&q)?;
        let mut along = |j: usize| -> Option<Vector3<f64>> {
            let mut moved = q.clone();
            moved[index.joints[j].qpos_adr] = 1.0;
            Some(at(&moved)? - origin)
        };
        let (x, y) = (along(tx)?, along(ty)?);
        Some(LabFrame {
            rotation: Matrix3::from_columns(&[x, y, x.cross(&y)]),
            offset: origin,
        })
    }

    /// Whether `model` can move sideways (a free root, or `pelvis_tz`): a planar model cannot.
    pub fn lateral(model: &Model) -> bool {
        let index = model.index();
        index
            .joint("root")
            .is_some_and(|j| index.joints[j].kind == JointKind::Free)
            || index.joint("pelvis_tz").is_some()
    }

    /// The same rotation without the offset (markers, which carry no pelvis default).
    pub fn rotation_only(&self) -> LabFrame {
        LabFrame {
            rotation: self.rotation,
            offset: Vector3::zeros(),
        }
    }

    /// A lab position in world coordinates.
    pub fn point(&self, p: [f64; 3]) -> [f64; 3] {
        (self.rotation * Vector3::from(p) + self.offset).into()
    }

    /// A lab vector (force, torque) in world coordinates.
    pub fn vector(&self, v: [f64; 3]) -> [f64; 3] {
        (self.rotation * Vector3::from(v)).into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_converted_models_pelvis_spans_the_converters_turned_frame() {
        // A minimal model in the converter's layout: the pelvis turned +90 deg about x, its
        // translations along its own x and y.
        let xml = r#"<mujoco><worldbody><body name="pelvis" quat="0.7071067811865476 0.7071067811865475 0 0">
            <joint name="pelvis_tx" type="slide" axis="1 0 0"/>
            <joint name="pelvis_ty" type="slide" axis="0 1 0"/>
            <joint name="pelvis_tilt" type="hinge" axis="0 0 1"/>
            <geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#;
        let model = Model::from_xml_str(xml, "synthetic pelvis").unwrap();
        let f = LabFrame::of(&model);
        let want = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
        assert!((f.rotation - want).norm() < 1e-12, "{}", f.rotation);
        assert!(f.offset.norm() < 1e-12);
        assert!(!LabFrame::lateral(&model));
    }

    #[test]
    fn both_maps_are_rotations_that_send_lab_up_to_world_up() {
        let up = [0.0, 1.0, 0.0];
        for r in [
            Matrix3::new(0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0),
            Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0),
        ] {
            let f = LabFrame {
                rotation: r,
                offset: Vector3::zeros(),
            };
            assert_eq!(f.vector(up), [0.0, 0.0, 1.0]);
            assert!((r.determinant() - 1.0).abs() < 1e-15);
            assert!((r * r.transpose() - Matrix3::identity()).norm() < 1e-15);
        }
    }
}
