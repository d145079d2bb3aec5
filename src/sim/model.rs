//! A compiled model shared across threads.

use std::path::Path;
use std::sync::Arc;

use mujoco_rs::mujoco_c::{_mjtObjBase as mjtObj, mjtEq};
use mujoco_rs::prelude::{MjModel, MjModelError};

use super::{Data, Index, SimError};

/// MuJoCo's muscle parameters of one actuator, as compiled (lengthrange computed).
///
/// `gainprm` is (range0, range1, force, scale, lmin, lmax, vmax, fpmax, fvmax) and `dynprm` is
/// (tau_act, tau_deact, tausmooth); see MuJoCo's `mju_muscleGain`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MuscleParams {
    pub gainprm: [f64; 9],
    pub biasprm: [f64; 9],
    pub dynprm: [f64; 3],
    /// Actuator length range (m) over which `range` is normalised.
    pub lengthrange: [f64; 2],
    /// Acceleration from unit force at qpos0; `force < 0` means `scale / acc0`.
    pub acc0: f64,
    /// Control range, when the actuator is control-limited.
    pub ctrlrange: Option<[f64; 2]>,
}

/// MuJoCo's own warning handler also appends every warning to MUJOCO_LOG.TXT in the working
/// directory; ours prints it to stderr only, so a run leaves no files where it was started.
fn quiet_warning_log() {
    unsafe extern "C" fn to_stderr(message: *const std::os::raw::c_char) {
        // SAFETY: MuJoCo passes a NUL-terminated message.
        let text = unsafe { std::ffi::CStr::from_ptr(message) }.to_string_lossy();
        eprintln!("MuJoCo warning: {text}");
    }
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: set once, before the first model is loaded; MuJoCo only reads the pointer.
    ONCE.call_once(|| unsafe {
        mujoco_rs::mujoco_c::mju_user_warning = Some(to_stderr);
    });
}

/// An equality constraint, as far as the stages need it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EqualityInfo {
    pub name: String,
    /// MuJoCo's type: connect, weld, joint, tendon, flex, distance.
    pub kind: &'static str,
    pub obj1: usize,
    pub obj2: Option<usize>,
    pub active: bool,
}

/// A compiled `mjModel`, immutable and shared (`Arc`), plus its name maps.
#[derive(Clone)]
pub struct Model {
    raw: Arc<MjModel>,
    index: Arc<Index>,
    label: String,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("label", &self.label)
            .field("nq", &self.nq())
            .finish()
    }
}

fn load_error(label: &str, e: MjModelError) -> SimError {
    let message = match e {
        MjModelError::LoadFailed(m) => m,
        other => other.to_string(),
    };
    SimError::Compile {
        file: label.to_owned(),
        message: message.trim().to_owned(),
    }
}

impl Model {
    /// Compiles an MJCF (or MJB) file. MuJoCo's compile error is passed on verbatim, prefixed
    /// by the file name.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Model, SimError> {
        quiet_warning_log();
        let path = path.as_ref();
        if !path.is_file() {
            return Err(SimError::MissingFile(path.to_path_buf()));
        }
        let label = path.display().to_string();
        let raw = if path.extension().is_some_and(|e| e == "mjb") {
            MjModel::from_mjb(path)
        } else {
            MjModel::from_xml(path)
        }
        .map_err(|e| load_error(&label, e))?;
        Ok(Model::wrap(raw, label))
    }

    /// Compiles MJCF text; `label` names it in errors (e.g. the test or recipe it came from).
    pub fn from_xml_str(xml: &str, label: &str) -> Result<Model, SimError> {
        quiet_warning_log();
        let raw = MjModel::from_xml_string(xml).map_err(|e| load_error(label, e))?;
        Ok(Model::wrap(raw, label.to_owned()))
    }

    fn wrap(raw: MjModel, label: String) -> Model {
        let index = Arc::new(Index::build(&raw));
        Model {
            raw: Arc::new(raw),
            index,
            label,
        }
    }

    /// The same model with MuJoCo's actuator forces switched off (`mjDSBL_ACTUATION`): for
    /// simulations whose muscle forces come from a muscle model outside MuJoCo, applied
    /// through `qfrc_applied`. Actuator lengths, moments and activations are still computed.
    pub fn with_actuation_disabled(&self) -> Model {
        let mut raw = (*self.raw).clone();
        // SAFETY: a flag in the model's own options; the copy is ours alone.
        unsafe {
            raw.ffi_mut().opt.disableflags |=
                mujoco_rs::mujoco_c::mjtDisableBit::mjDSBL_ACTUATION as i32;
        }
        Model {
            raw: Arc::new(raw),
            index: Arc::clone(&self.index),
            label: format!("{} (actuation disabled)", self.label),
        }
    }

    /// The same model with MuJoCo's contacts switched off (`mjDSBL_CONTACT`): for simulations
    /// whose ground reaction is applied from measured loads, as OpenSim's CMC applies them.
    pub fn with_contacts_disabled(&self) -> Model {
        let mut raw = (*self.raw).clone();
        // SAFETY: a flag in the model's own options; the copy is ours alone.
        unsafe {
            raw.ffi_mut().opt.disableflags |=
                mujoco_rs::mujoco_c::mjtDisableBit::mjDSBL_CONTACT as i32;
        }
        Model {
            raw: Arc::new(raw),
            index: Arc::clone(&self.index),
            label: self.label.clone(),
        }
    }

    /// The same model with every actuator's force computed from its activation after the step
    /// (MuJoCo's `actearly`): a control then acts on the step it is applied in, as a controller
    /// that plans the step's force from its own activation target assumes.
    pub fn with_early_activation(&self) -> Model {
        let mut raw = (*self.raw).clone();
        let n = self.nu();
        // SAFETY: `actuator_actearly` holds nu flags; the copy is ours alone.
        unsafe {
            let m = raw.ffi_mut();
            std::slice::from_raw_parts_mut(m.actuator_actearly, n).fill(true);
        }
        Model {
            raw: Arc::new(raw),
            index: Arc::clone(&self.index),
            label: self.label.clone(),
        }
    }

    /// The same model with another integration timestep (s), e.g. one that divides a
    /// reference's frame period.
    pub fn with_timestep(&self, timestep: f64) -> Model {
        let mut raw = (*self.raw).clone();
        // SAFETY: a field of the model's own options; the copy is ours alone.
        unsafe {
            raw.ffi_mut().opt.timestep = timestep;
        }
        Model {
            raw: Arc::new(raw),
            index: Arc::clone(&self.index),
            label: self.label.clone(),
        }
    }

    /// A fresh `mjData` for this model (one per thread).
    pub fn make_data(&self) -> Data {
        Data::new(self.clone())
    }

    pub(crate) fn raw(&self) -> &Arc<MjModel> {
        &self.raw
    }

    /// Where the model came from (file path or label).
    pub fn label(&self) -> &str {
        &self.label
    }
    pub fn index(&self) -> &Index {
        &self.index
    }
    pub fn nq(&self) -> usize {
        self.raw.ffi().nq as usize
    }
    pub fn nv(&self) -> usize {
        self.raw.ffi().nv as usize
    }
    pub fn nu(&self) -> usize {
        self.raw.ffi().nu as usize
    }
    pub fn ntendon(&self) -> usize {
        self.raw.ffi().ntendon as usize
    }
    pub fn nbody(&self) -> usize {
        self.raw.ffi().nbody as usize
    }
    pub fn nsite(&self) -> usize {
        self.raw.ffi().nsite as usize
    }
    /// Number of activation states (`na`).
    pub fn act_len(&self) -> usize {
        self.raw.ffi().na as usize
    }
    /// Simulation time step (s).
    pub fn timestep(&self) -> f64 {
        self.raw.opt().timestep
    }
    /// Sum of body masses (kg), as `mj_getTotalmass`.
    pub fn total_mass(&self) -> f64 {
        self.raw.totalmass()
    }
    /// The default configuration `qpos0`.
    pub fn qpos0(&self) -> &[f64] {
        self.raw.qpos0()
    }
    /// Tendon lengths at `qpos0` (m).
    pub fn tendon_length0(&self) -> &[f64] {
        self.raw.tendon_length0()
    }

    /// The equality constraints.
    pub fn equalities(&self) -> Vec<EqualityInfo> {
        let m = &*self.raw;
        (0..m.ffi().neq as usize)
            .map(|e| {
                let (kind, obj) = match m.eq_type()[e] {
                    mjtEq::mjEQ_CONNECT => ("connect", mjtObj::mjOBJ_BODY),
                    mjtEq::mjEQ_WELD => ("weld", mjtObj::mjOBJ_BODY),
                    mjtEq::mjEQ_JOINT => ("joint", mjtObj::mjOBJ_JOINT),
                    mjtEq::mjEQ_TENDON => ("tendon", mjtObj::mjOBJ_TENDON),
                    mjtEq::mjEQ_FLEX => ("flex", mjtObj::mjOBJ_FLEX),
                    _ => ("other", mjtObj::mjOBJ_UNKNOWN),
                };
                let obj2 = m.eq_obj2id()[e];
                EqualityInfo {
                    name: m
                        .id_to_name(mjtObj::mjOBJ_EQUALITY, e)
                        .map(str::to_owned)
                        .unwrap_or_else(|| format!("#{e} ({kind})")),
                    kind,
                    obj1: m.eq_obj1id()[e] as usize,
                    obj2: (obj2 >= 0 && obj != mjtObj::mjOBJ_UNKNOWN).then_some(obj2 as usize),
                    active: m.eq_active0()[e],
                }
            })
            .collect()
    }

    /// Degrees of freedom left once the active joint-equality constraints (e.g. the knee's
    /// patella and tibia couplings) fix their dependent joints: nv minus one per such joint.
    pub fn independent_dofs(&self) -> usize {
        let mut dependent = vec![false; self.index.joints.len()];
        for eq in self.equalities() {
            if eq.kind == "joint" && eq.active {
                dependent[eq.obj1] = true;
            }
        }
        let coupled: usize = self
            .index
            .joints
            .iter()
            .zip(&dependent)
            .filter(|(_, d)| **d)
            .map(|(j, _)| j.kind.nv())
            .sum();
        self.nv() - coupled
    }

    /// MuJoCo's muscle parameters of actuator `a`, or `None` when it is not a muscle.
    pub fn muscle_params(&self, a: usize) -> Option<MuscleParams> {
        let info = self.index.actuators.get(a)?;
        if !info.is_muscle {
            return None;
        }
        let m = &*self.raw;
        let mut dynprm = [0.0; 3];
        dynprm.copy_from_slice(&m.actuator_dynprm()[a][..3]);
        let mut gainprm = [0.0; 9];
        gainprm.copy_from_slice(&m.actuator_gainprm()[a][..9]);
        let mut biasprm = [0.0; 9];
        biasprm.copy_from_slice(&m.actuator_biasprm()[a][..9]);
        Some(MuscleParams {
            gainprm,
            biasprm,
            dynprm,
            lengthrange: m.actuator_lengthrange()[info.output],
            acc0: m.actuator_acc0()[info.output],
            ctrlrange: m.actuator_ctrllimited()[a].then(|| m.actuator_ctrlrange()[a]),
        })
    }

    /// Index of the joint named `name`, or an error naming the model and the joint.
    pub fn joint_id(&self, name: &str) -> Result<usize, SimError> {
        self.index
            .joint(name)
            .ok_or_else(|| self.unknown("joint", name))
    }
    /// Index of the actuator named `name`.
    pub fn actuator_id(&self, name: &str) -> Result<usize, SimError> {
        self.index
            .actuator(name)
            .ok_or_else(|| self.unknown("actuator", name))
    }
    /// Index of the tendon named `name`.
    pub fn tendon_id(&self, name: &str) -> Result<usize, SimError> {
        self.index
            .tendon(name)
            .ok_or_else(|| self.unknown("tendon", name))
    }
    /// Index of the site named `name`.
    pub fn site_id(&self, name: &str) -> Result<usize, SimError> {
        self.index
            .site(name)
            .ok_or_else(|| self.unknown("site", name))
    }
    /// Index of the body named `name`.
    pub fn body_id(&self, name: &str) -> Result<usize, SimError> {
        self.index
            .body(name)
            .ok_or_else(|| self.unknown("body", name))
    }

    fn unknown(&self, kind: &'static str, name: &str) -> SimError {
        SimError::UnknownName {
            model: self.label.clone(),
            kind,
            name: name.to_owned(),
        }
    }
}
