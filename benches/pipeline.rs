//! Throughput of the benchmark's stages (`cargo bench --bench pipeline`): retargeting ms per
//! frame onto MM240-3D and MM240-2D, kinematic replay frames per second for the rigid and the
//! elastic pipeline on MM240-2D on one core (best and median of rounds), and the speed-up of
//! two threads over one on the whole solve stage (four independent solves, best of alternating
//! rounds), all in the same run on the Free bin.

use std::time::Instant;

use musclebench::retarget::{self, fit};
use musclebench::solve::{self, InverseOptions, Pipeline};
use musclebench::{models, sim::Model};
use rayon::prelude::*;

fn model(name: &str) -> Model {
    Model::from_file(models::resolve(name).unwrap()).unwrap()
}

fn main() {
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let source = model("mm240-3d");
    let weights = fit::read_match(fit::DEFAULT_MATCH, "default").unwrap();
    let mut refs = Vec::new();
    for name in ["mm240-3d", "mm240-2d"] {
        let target = model(name);
        let t = Instant::now();
        let r = retarget::walk_reference(&source, &target, &bin, 3, 100, &weights).unwrap();
        println!(
            "retarget onto {name}: {:.2} ms/frame fitting ({:.2} s for the stride, incl. smoothing)",
            1e3 * r.fit_seconds_per_frame,
            t.elapsed().as_secs_f64()
        );
        refs.push(r);
    }
    let r2d = &refs[1];
    let options = InverseOptions::default();
    let elastic = musclebench::solve::ElasticMuscles::of(&r2d.model).unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    // Best of several rounds: noise on a shared machine only slows a round down.
    for (p, rounds) in [(Pipeline::Rigid, 21), (Pipeline::Elastic, 5)] {
        let mut rates = Vec::new();
        let mut frames = 0;
        for _ in 0..rounds {
            let res = one.install(|| solve::inverse(r2d, p, Some(&elastic), &options).unwrap());
            frames = res.activations.len();
            rates.push(frames as f64 / res.seconds);
        }
        let best = rates.iter().copied().fold(0.0, f64::max);
        let median = {
            let mut r = rates.clone();
            r.sort_by(f64::total_cmp);
            r[r.len() / 2]
        };
        println!(
            "inverse {:7} on mm240-2d, one core: {best:7.0} frames/s best, {median:7.0} median \
             of {rounds} rounds ({frames} frames)",
            p.name(),
        );
    }
    let jobs = [
        Pipeline::Rigid,
        Pipeline::Elastic,
        Pipeline::Rigid,
        Pipeline::Elastic,
    ];
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let t = Instant::now();
        pool.install(|| {
            jobs.par_iter().for_each(|&p| {
                solve::inverse(r2d, p, Some(&elastic), &options).unwrap();
            })
        });
        t.elapsed().as_secs_f64()
    };
    // Best of five alternating rounds per thread count, for the same reason as above.
    let (mut t1, mut t2) = (f64::INFINITY, f64::INFINITY);
    let mut ratios = Vec::new();
    for _ in 0..5 {
        let (a, b) = (run(1), run(2));
        (t1, t2) = (t1.min(a), t2.min(b));
        ratios.push(a / b);
    }
    ratios.sort_by(f64::total_cmp);
    println!(
        "solve stage, 4 solves: 1 thread {t1:.2} s, 2 threads {t2:.2} s (best of 5 each): \
         {:.2}x (round by round: {:.2}-{:.2}x)",
        t1 / t2,
        ratios[0],
        ratios[ratios.len() - 1]
    );
}
