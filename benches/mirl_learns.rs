//! Feature `rl`: PPO and SAC learn to track the recorded hip and knee cycle on the synthetic
//! planar leg (tests/mirl_leg): below 0.1 rad RMS and half a random policy's error
//! (`cargo bench --features rl --bench mirl_learns`; about 8 minutes on 2 cores). Fails,
//! with the best error reached, when either does not learn.

#[path = "../tests/mirl_leg/mod.rs"]
mod mirl_leg;

fn main() {
    let started = std::time::Instant::now();
    mirl_leg::ppo_learns();
    println!(
        "PPO learned to track within the bound ({:.0} s)",
        started.elapsed().as_secs_f64()
    );
    let started = std::time::Instant::now();
    mirl_leg::sac_learns();
    println!(
        "SAC learned to track within the bound ({:.0} s)",
        started.elapsed().as_secs_f64()
    );
}
