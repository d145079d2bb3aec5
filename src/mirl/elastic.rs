//! The `elastic` option's muscles: Millard 2012 tendon forces along the model's tendons,
//! -L_q' F through `qfrc_applied`, each muscle's activation and fiber length integrated over every
//! MuJoCo step along the path that step took (as `solve::track`). Buffers are made once.

use nalgebra::DMatrix;

use super::MirlError;
use crate::muscle::millard::drive::Sampled;
use crate::muscle::millard::{Millard, MuscleState, Tolerance};
use crate::sim::{Data, Model};

/// Elastic muscles' state and buffers.
pub(super) struct ElasticState {
    pub(super) activation: Vec<f64>,
    pub(super) fiber: Vec<f64>,
    pub(super) tension: Vec<f64>,
    lq: DMatrix<f64>,
    qfrc: Vec<f64>,
    /// Each muscle's MTU length and speed at the start of the MuJoCo step.
    start: Vec<[f64; 2]>,
    drive: Sampled,
}

impl ElasticState {
    pub(super) fn new(muscles: usize, m: &Model) -> ElasticState {
        ElasticState {
            activation: vec![0.0; muscles],
            fiber: vec![0.0; muscles],
            tension: vec![0.0; muscles],
            lq: DMatrix::zeros(m.nu(), m.nv()),
            qfrc: vec![0.0; m.nv()],
            start: vec![[0.0; 2]; muscles],
            drive: Sampled {
                t0: 0.0,
                dt: m.timestep(),
                mtu_length: vec![0.0; 2],
                mtu_speed: vec![0.0; 2],
                excitation: vec![0.0; 2],
            },
        }
    }

    /// One MuJoCo step under Millard tendon forces, then the muscles' states along the path the
    /// step took. False when the physics went non-finite.
    pub(super) fn substep(
        &mut self,
        data: &mut Data,
        ms: &[Millard],
        outputs: &[usize],
        u: &[f64],
    ) -> Result<bool, MirlError> {
        let e = self;
        let h = data.model().timestep();
        // Lengths and moments are current: `forward` at reset, `kinematics` after each step.
        data.length_jacobian(&mut e.lq);
        e.qfrc.fill(0.0);
        for (m, mu) in ms.iter().enumerate() {
            let o = outputs[m];
            let (l, v) = (data.mtu_lengths()[o], data.mtu_velocities()[o]);
            let tension = mu.outputs(e.activation[m], e.fiber[m], l, v)?.tendon_force;
            e.tension[m] = tension;
            for (x, g) in e.qfrc.iter_mut().zip(e.lq.row(o).iter()) {
                *x -= g * tension;
            }
            e.start[m] = [l, v];
        }
        data.set_qfrc_applied(&e.qfrc)?;
        data.step();
        if data.instability_resets() > 0 || !data.qpos().iter().all(|x| x.is_finite()) {
            return Ok(false);
        }
        data.kinematics();
        for (m, mu) in ms.iter().enumerate() {
            let o = outputs[m];
            let d = &mut e.drive;
            [d.mtu_length[0], d.mtu_speed[0]] = e.start[m];
            d.mtu_length[1] = data.mtu_lengths()[o];
            d.mtu_speed[1] = data.mtu_velocities()[o];
            d.excitation[0] = u[m];
            d.excitation[1] = u[m];
            let mut st = MuscleState::new(0.0, e.activation[m], e.fiber[m]);
            mu.integrate_to(&mut st, h, &*d, &Tolerance::default())?;
            let [a, l] = st.at(h);
            (e.activation[m], e.fiber[m]) = (a.clamp(mu.min_activation, 1.0), l);
        }
        Ok(true)
    }
}
