//! Data's trimmed pipeline stages against libmujoco's full ones.

use super::*;
use mujoco_rs::mujoco_c::{mj_fwdPosition, mj_fwdVelocity};

/// `inverse_unconstrained` runs a subset of MuJoCo's stages; what it hands on must equal
/// libmujoco's full position and velocity stages, on MM240-2D at perturbed states.
#[test]
fn trimmed_stages_equal_libmujocos_full_pipeline() {
    let model = Model::from_file(crate::models::resolve("mm240-2d").unwrap()).unwrap();
    let (nv, nu) = (model.nv(), model.nu());
    let (mut trimmed, mut full) = (model.make_data(), model.make_data());
    let mut seed = 7_u64;
    let mut next = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for _ in 0..5 {
        let q: Vec<f64> = model.qpos0().iter().map(|q0| q0 + 0.3 * next()).collect();
        let v: Vec<f64> = (0..nv).map(|_| 2.0 * next()).collect();
        let a: Vec<f64> = (0..nv).map(|_| 10.0 * next()).collect();
        let mut tau = vec![0.0; nv];
        trimmed.inverse_unconstrained(&q, &v, &a, &mut tau).unwrap();
        full.set_state(&q, &v).unwrap();
        full.raw.qacc_mut().copy_from_slice(&a);
        let mut want = vec![0.0; nv];
        // SAFETY: model and data belong together; `want` holds nv values.
        unsafe {
            let (m, d) = (model.raw().ffi(), full.raw.ffi_mut());
            mj_fwdPosition(m, d);
            mj_fwdVelocity(m, d);
            mj_rne(m, d, 1, want.as_mut_ptr());
        }
        let (arm, passive) = (model.raw().dof_armature(), full.raw.qfrc_passive());
        for i in 0..nv {
            want[i] += arm[i] * a[i] - passive[i];
            assert!(
                (tau[i] - want[i]).abs() <= 1e-9 * (1.0 + want[i].abs()),
                "dof {i}"
            );
        }
        assert_eq!(trimmed.mtu_lengths(), full.mtu_lengths());
        assert_eq!(trimmed.tendon_lengths(), full.tendon_lengths());
        for (x, y) in trimmed.mtu_velocities().iter().zip(full.mtu_velocities()) {
            assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "{x} vs {y}");
        }
        for (x, y) in trimmed
            .tendon_velocities()
            .iter()
            .zip(full.tendon_velocities())
        {
            assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "{x} vs {y}");
        }
        let (mut lt, mut lf) = (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0));
        trimmed.length_jacobian(&mut lt);
        full.length_jacobian(&mut lf);
        assert_eq!((lt.nrows(), lt.ncols()), (nu, nv));
        assert_eq!(lt, lf);
        let (t_map, mut ltt) = (model.coupling_map(&q).1, DMatrix::zeros(0, 0));
        trimmed.length_jacobian_times(&t_map, &mut ltt);
        assert!((&ltt - &lf * &t_map).amax() <= 1e-12 * (1.0 + lf.amax()));
        assert_eq!(trimmed.raw.geom_xpos(), full.raw.geom_xpos());
        assert_eq!(trimmed.raw.subtree_com(), full.raw.subtree_com());
    }
}
