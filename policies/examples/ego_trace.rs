//! Traces an ego among IDM cars on the evaluation's episode K (as
//! `planner_trace` does the causal planner's): every step's ego path state,
//! action and emergency brake, and the cars within 10 m. Used to see how
//! `ma2020` gets through where the planner waited (it enters in front of a
//! conservative car, which stops for it, and waits inside the lane).
//!
//! `cargo run --release -p tjunction-policies --example ego_trace -- EGO K` (EGO such as `ego_ma2020`)
use anyhow::{Context, Result};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{MAX_SOCIAL, World};
use tjunction_policies::eval::ego::ego_policy;
use tjunction_policies::eval::episodes::EpisodeSet;

fn main() -> Result<()> {
    tjunction_policies::threads::own_the_threads();
    let a: Vec<String> = std::env::args().collect();
    let ego = a.get(1).context("EGO")?;
    let k: u64 = a.get(2).context("K")?.parse()?;
    let set = EpisodeSet::default();
    let dir = std::path::Path::new(tjunction_policies::checkpoint::DEFAULT_DIR);
    let mut p = ego_policy(ego, dir, set.seed)?;
    let mut w = vec![World::new(set.scenario(), derive_seed(set.seed, k))?];
    let social = [0u8; MAX_SOCIAL];
    let mut act = [0u8; 1];
    loop {
        p.act(&w, &mut act)?;
        let e = w[0].ego_path_state();
        let ep = w[0].position(0);
        let mut near = String::new();
        for s in 1..=MAX_SOCIAL {
            if w[0].is_present(s) && (w[0].position(s) - ep).length() < 10.0 {
                let q = w[0].position(s);
                near += &format!(
                    " [{s} {:?} x{:.1} y{:.1} v{:.2}]",
                    w[0].trait_of(s),
                    q.x,
                    q.y,
                    w[0].velocity(s).x
                );
            }
        }
        println!(
            "t{} s{:.2} v{:.2} act{} brk{}{near}",
            w[0].step_count(),
            e.s,
            e.v_s,
            act[0],
            w[0].last_step().ego_braked as u8
        );
        if let Some(o) = w[0].step(act[0], &social)?.outcome {
            println!("{o:?} at {}", w[0].step_count());
            break;
        }
    }
    Ok(())
}
