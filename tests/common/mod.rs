//! Models written for the tests (synthetic, named so) and shared helpers.
#![allow(dead_code)]

pub mod opensim;

/// A planar two-link arm (hinges about z) with two spatial tendons, each driven by a muscle:
/// `shoulder_muscle` from world site w=(0, H, 0) to site a on the upper arm at (A1, 0, 0), and
/// `elbow_flexor` from a to site b on the forearm at (B, 0, 0). `hand` sits at the forearm's tip.
pub const SYNTHETIC_ARM: &str = r#"
<mujoco model="synthetic_two_link_arm">
  <compiler angle="radian"/>
  <option gravity="0 0 0" timestep="0.001"/>
  <worldbody>
    <site name="w" pos="0 0.05 0" size="0.005"/>
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-3 3" limited="true"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1" contype="0" conaffinity="0"/>
      <site name="a" pos="0.1 0 0" size="0.005"/>
      <body name="fore" pos="0.3 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.02" mass="1" contype="0" conaffinity="0"/>
        <site name="b" pos="0.08 0 0" size="0.005"/>
        <site name="hand" pos="0.25 0 0" size="0.005"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="elbow_flexor"><site site="a"/><site site="b"/></spatial>
    <spatial name="shoulder_muscle"><site site="w"/><site site="a"/></spatial>
  </tendon>
  <actuator>
    <muscle name="m_elbow" tendon="elbow_flexor" lengthrange="0.13 0.28"/>
    <muscle name="m_shoulder" tendon="shoulder_muscle" lengthrange="0.06 0.14"/>
  </actuator>
</mujoco>
"#;
pub const H: f64 = 0.05;
pub const A1: f64 = 0.1;
pub const L1: f64 = 0.3;
pub const B: f64 = 0.08;
pub const L2: f64 = 0.25;

/// A pendulum: hinge about y at the origin, mass M at distance L below it, inertia IYY about
/// the hinge axis at the centre of mass.
pub const SYNTHETIC_PENDULUM: &str = r#"
<mujoco model="synthetic_pendulum">
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="bob">
      <joint name="swing" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 -0.5" mass="2" diaginertia="0.01 0.02 0.03"/>
    </body>
  </worldbody>
</mujoco>
"#;
pub const M: f64 = 2.0;
pub const L: f64 = 0.5;
pub const IYY: f64 = 0.02;
pub const G: f64 = 9.81;

/// A free body with no contacts, for integrating a fall.
pub const SYNTHETIC_FREE_BODY: &str = r#"
<mujoco model="synthetic_free_body">
  <option gravity="0 0 -9.81" timestep="0.002" integrator="Euler"/>
  <worldbody>
    <body name="ball" pos="0 0 1">
      <freejoint name="root"/>
      <geom type="sphere" size="0.1" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"#;

pub fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, want {want} (tol {tol})"
    );
}

/// SplitMix64: a small deterministic generator, so "random" test states are the same on
/// every run.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Fits every frame from the default pose (no warm start, no smoothing) and returns the
/// largest error of any hinge or slide against `want`.
pub fn worst_refit(
    m: &musclebench::sim::Model,
    w: &std::collections::BTreeMap<String, musclebench::retarget::fit::Weights>,
    targets: &[Vec<musclebench::retarget::fit::SitePose>],
    want: &[Vec<f64>],
) -> f64 {
    use musclebench::retarget::fit;
    let fitter = fit::Fitter::new(
        m,
        w,
        fit::FitOptions {
            smoothness: 0.0,
            ..Default::default()
        },
    )
    .unwrap();
    let mut d = m.make_data();
    let mut worst = 0.0_f64;
    for (k, t) in targets.iter().enumerate() {
        let f = fitter
            .fit_frame(&mut d, t, &[], m.qpos0(), None, k as f64)
            .unwrap();
        for j in m.index().joints.iter().filter(|j| j.kind.nq() == 1) {
            worst = worst.max((f.qpos[j.qpos_adr] - want[k][j.qpos_adr]).abs());
        }
    }
    worst
}

/// A file of the shared data sets (../shared/data, as CI has it beside the checkout).
pub fn shared_data(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(rel)
}

/// A file of OpenSim 4.6's own numbers committed for the converter's tests.
pub fn opensim_reference(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/opensim-4.6")
        .join(name)
}

/// Runs `compare` with `args` and `--out out`, asserts that it fails, and returns its stderr.
pub fn compare_refuses(args: &[&str], out: &std::path::Path) -> String {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_compare"))
        .args(args)
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success(), "{args:?} succeeded");
    String::from_utf8_lossy(&o.stderr).into_owned()
}
