//! Throughput of the Millard muscle (`cargo bench --bench muscle`): state-derivative
//! evaluations per second, equilibrium solves per second, and the wall time to integrate the
//! MM240 muscle set over 140 s of gait-like MTU lengths at the default tolerance, on one core.
//!
//! `-- --json` prints one JSON object instead (read by benches/peers/opensim_equilibrium.py,
//! which times OpenSim on the same equilibrium cases in the same run and prints the ratio).

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use musclebench::io::csv::Table;
use musclebench::muscle::millard::drive::Sampled;
use musclebench::muscle::millard::{Drive, Millard, MuscleState, Tolerance, integrate_many};
use musclebench::muscle::sources::{self, LengthSource, MuscleMap, Source};
use musclebench::{models, sim::Model};

/// Synthetic gait-like drive (named so): MTU length around the optimum with a stride
/// fundamental and its second harmonic, and a bursty excitation, phase-shifted per muscle.
struct SyntheticGait {
    mtu_opt: f64,
    lopt: f64,
    phase: f64,
}

const STRIDE_HZ: f64 = 0.9;

impl Drive for SyntheticGait {
    fn path(&self, t: f64) -> (f64, f64) {
        let w = 2.0 * std::f64::consts::PI * STRIDE_HZ;
        let (a1, a2) = (0.15 * self.lopt, 0.05 * self.lopt);
        let l = self.mtu_opt
            + a1 * (w * t + self.phase).sin()
            + a2 * (2.0 * w * t + 1.3 * self.phase).sin();
        let v = a1 * w * (w * t + self.phase).cos()
            + 2.0 * a2 * w * (2.0 * w * t + 1.3 * self.phase).cos();
        (l, v)
    }
    fn excitation(&self, t: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * STRIDE_HZ;
        let s = (w * t + 0.7 * self.phase).sin().max(0.0);
        0.05 + 0.5 * s * s
    }
}

fn mm240_muscles() -> Vec<Millard> {
    let model = Model::from_file(models::myofullbody().expect("provisioned")).expect("loads");
    let osim = opensim_convert::read_muscles(sources::default_osim()).unwrap_or_default();
    let hfd = musclebench::io::hfd::read_muscles(sources::default_hfd()).unwrap_or_default();
    let map = MuscleMap::builtin().expect("map");
    let rows = sources::millard_params(&model, &osim, &hfd, &map, LengthSource::Mjcf);
    // MM240 = MyoFullBody without arms and multifidus: exactly the muscles that Rajagopal
    // (legs, 80) or H2190 (trunk groups, 160) describes.
    let mut set: Vec<Millard> = rows
        .into_iter()
        .filter(|r| r.pennation != Source::Default)
        .map(|r| Millard::new(r.params).expect("valid"))
        .collect();
    if set.len() < 240 {
        eprintln!(
            "note: ../shared/data missing; using the first 240 MyoFullBody muscles without pennation"
        );
        let rows = sources::millard_params(&model, &[], &[], &map, LengthSource::Mjcf);
        set = rows
            .into_iter()
            .take(240)
            .map(|r| Millard::new(r.params).expect("valid"))
            .collect();
    }
    set
}

fn equilibrium_cases() -> Vec<(Millard, f64, f64)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/reference/millard-opensim-4.6/static.csv");
    let table = Table::read(&path).expect("static.csv");
    let col = |n: &str| table.numbers(n).expect("column");
    let (f, lo, ts, pen, beta, lmt, a) = (
        col("max_isometric_force"),
        col("optimal_fiber_length"),
        col("tendon_slack_length"),
        col("pennation_angle_at_optimal"),
        col("fiber_damping"),
        col("mtu_length"),
        col("activation_in"),
    );
    (0..table.rows.len())
        .map(|r| {
            let mut p = musclebench::muscle::millard::MillardParams::new(
                &table.rows[r][0],
                f[r],
                lo[r],
                ts[r],
                pen[r],
            );
            p.fiber_damping = beta[r];
            (Millard::new(p).expect("valid"), lmt[r], a[r])
        })
        .collect()
}

fn main() {
    let json = std::env::args().any(|a| a == "--json");
    let equilibrium_only = std::env::args().any(|a| a == "--equilibrium-only");

    // Equilibrium solves on the reference's static cases.
    let cases = equilibrium_cases();
    // Best of five rounds (`--rounds N`): this shared machine's noise only ever slows a round
    // down; the peer script alternates single rounds of both sides.
    let reps = 200;
    let rounds: usize = std::env::args()
        .skip_while(|a| a != "--rounds")
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    let eq_rate = (0..rounds)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..reps {
                for (m, lmt, a) in &cases {
                    black_box(m.equilibrium(*a, *lmt, 0.0).expect("solves"));
                }
            }
            (reps * cases.len()) as f64 / t0.elapsed().as_secs_f64()
        })
        .fold(0.0, f64::max);
    if equilibrium_only {
        println!(
            "{{\"equilibrium_solves_per_s\": {eq_rate:.1}, \"cases\": {}}}",
            cases.len()
        );
        return;
    }

    // State derivatives of the damped model at equilibrium-adjacent states.
    let muscles = mm240_muscles();
    let seconds: f64 = std::env::args()
        .skip_while(|a| a != "--seconds")
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(140.0);
    let frames = (seconds * 100.0).round() as usize;
    // Sampled at 100 Hz like the pipeline's frames, interpolated between them.
    let drives: Vec<Sampled> = muscles
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let g = SyntheticGait {
                mtu_opt: m.params.optimal_fiber_length + m.params.tendon_slack_length,
                lopt: m.params.optimal_fiber_length,
                phase: 0.37 * i as f64,
            };
            let ts: Vec<f64> = (0..=frames).map(|k| k as f64 * 0.01).collect();
            Sampled {
                t0: 0.0,
                dt: 0.01,
                mtu_length: ts.iter().map(|&t| g.path(t).0).collect(),
                mtu_speed: ts.iter().map(|&t| g.path(t).1).collect(),
                excitation: ts.iter().map(|&t| g.excitation(t)).collect(),
            }
        })
        .collect();
    let initial: Vec<MuscleState> = muscles
        .iter()
        .zip(&drives)
        .map(|(m, d)| {
            let (l, _) = d.path(0.0);
            let a = d.excitation(0.0);
            MuscleState::new(
                0.0,
                a,
                m.equilibrium(a, l, 0.0).expect("initial").fiber_length,
            )
        })
        .collect();
    let mut states = initial.clone();
    let n_eval = 2_000;
    let t0 = Instant::now();
    for k in 0..n_eval {
        for ((m, s), d) in muscles.iter().zip(&states).zip(&drives) {
            let t = k as f64 * 1e-3;
            let (l, v) = d.path(t);
            black_box(
                m.derivatives(s.activation, s.fiber_length, d.excitation(t), l, v)
                    .expect("finite"),
            );
        }
    }
    let deriv_rate = (n_eval * muscles.len()) as f64 / t0.elapsed().as_secs_f64();

    // 240 muscles x 140 s of gait at the default tolerance, one core, output every 10 ms.
    let mut tol = Tolerance::default();
    if let Some(acc) = std::env::args()
        .skip_while(|a| a != "--accuracy")
        .nth(1)
        .and_then(|v| v.parse().ok())
    {
        tol.accuracy = acc;
    }
    let t0 = Instant::now();
    let mut stats = musclebench::muscle::millard::Stats::default();
    for f in 1..=frames {
        stats += integrate_many(&muscles, &mut states, &drives, f as f64 * 0.01, &tol)
            .expect("integrates");
    }
    let wall = t0.elapsed().as_secs_f64();

    // Accuracy of that setting: the first 2 s again, against the same integrator 10^5 times
    // tighter, sampled at every frame.
    let (mut err_a, mut err_f) = (0.0_f64, 0.0_f64);
    let tight = Tolerance {
        accuracy: tol.accuracy * 1e-5,
        ..tol
    };
    for ((m, d), s0) in muscles.iter().zip(&drives).zip(&initial) {
        let (mut s1, mut s2) = (*s0, *s0);
        for f in 1..=200 {
            let t = f as f64 * 0.01;
            m.integrate_to(&mut s1, t, d, &tol).expect("integrates");
            m.integrate_to(&mut s2, t, d, &tight).expect("integrates");
            let ([a1, l1], [a2, l2]) = (s1.at(t), s2.at(t));
            let (lm, vm) = d.path(t);
            let (o1, o2) = (
                m.outputs(a1, l1, lm, vm).expect("finite"),
                m.outputs(a2, l2, lm, vm).expect("finite"),
            );
            err_a = err_a.max((a1 - a2).abs());
            err_f =
                err_f.max((o1.tendon_force - o2.tendon_force).abs() / m.params.max_isometric_force);
        }
    }

    if json {
        println!(
            "{{\"derivative_evaluations_per_s\": {deriv_rate:.1}, \"equilibrium_solves_per_s\": {eq_rate:.1}, \
             \"muscles\": {}, \"simulated_s\": {seconds}, \"wall_s\": {wall:.3}, \"steps\": {}, \"rejected\": {}, \
             \"evaluations\": {}, \"accuracy\": {}, \"max_activation_error\": {err_a:e}, \"max_tendon_force_error_fiso\": {err_f:e}}}",
            muscles.len(),
            stats.steps,
            stats.rejected,
            stats.evaluations,
            tol.accuracy
        );
    } else {
        println!("Millard 2012 muscle, one core");
        println!("  state-derivative evaluations   {:>12.0} /s", deriv_rate);
        println!(
            "  equilibrium solves ({} cases)  {:>12.0} /s",
            cases.len(),
            eq_rate
        );
        println!(
            "  {} muscles x {} s gait-like    {:>12.2} s wall  ({} steps, {} rejected, {} evaluations, accuracy {})",
            muscles.len(),
            seconds,
            wall,
            stats.steps,
            stats.rejected,
            stats.evaluations,
            tol.accuracy
        );
        println!(
            "  error of that setting over 2 s (vs 1e-5 x tighter): activation {err_a:.1e}, tendon force {err_f:.1e} Fiso"
        );
    }
}
