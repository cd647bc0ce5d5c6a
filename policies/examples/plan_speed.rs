//! How fast the `ego_plan` decides on one core, natively: it drives
//! `STEPS` steps of episodes among the meta-policy's cars (greedy, β ~
//! U[−1, 3]) and prints decisions per second, the milliseconds per
//! decision and how many times real time that is. The browser's figure
//! comes from `web/tests/plan_speed.rs`, on the same episodes.
//!
//! `cargo run --release -p tjunction-policies --example plan_speed -- [STEPS]`

use anyhow::Result;
use std::time::Instant;
use tjunction_core::agents::{BetaFilterConfig, Policy, Sampling, ego_plan};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig, World};
use tjunction_policies::drivers::learned_social_set;
use tjunction_policies::eval::ego::plan_ego;

fn main() -> Result<()> {
    tjunction_policies::threads::own_the_threads();
    let total: u64 = std::env::args().nth(1).map_or(Ok(200), |s| s.parse())?;
    let dir = std::path::Path::new(tjunction_policies::checkpoint::DEFAULT_DIR);
    let (mix, mut social) = learned_social_set("meta", dir, Sampling::Greedy)?;
    let cfg = ScenarioConfig {
        social: mix,
        ..ScenarioConfig::default()
    };
    let mut ego = plan_ego(dir, ego_plan::planner_config(), BetaFilterConfig::default())?;
    let (mut a, mut acts) = ([0u8], vec![0u8; MAX_SOCIAL]);
    let (mut steps, mut episode) = (0u64, 0u64);
    let mut w = World::new(cfg.clone(), derive_seed(0x5BEED, 0))?;
    let t0 = Instant::now();
    while steps < total {
        ego.act(std::slice::from_ref(&w), &mut a)?;
        social.act(std::slice::from_ref(&w), &mut acts)?;
        steps += 1;
        if w.step(a[0], &acts)?.outcome.is_some() {
            episode += 1;
            w = World::new(cfg.clone(), derive_seed(0x5BEED, episode))?;
        }
    }
    let s = t0.elapsed().as_secs_f64();
    let (d, copy_steps) = ego.work();
    println!(
        "ego_plan, native, one thread: {d} decisions in {s:.2} s over {steps} steps ({episode} episodes ended): \
         {:.1} decisions/s, {:.1} ms per decision ({:.0} copy-steps each), {:.2}× real time at a decision every {} steps of 0.1 s",
        d as f64 / s,
        1e3 * s / d as f64,
        copy_steps as f64 / d as f64,
        steps as f64 * 0.1 / s,
        ego.config().replan_every
    );
    Ok(())
}
