//! Does a learned social driver yield to the ego where a yielding car must?
//! Drives `ego_liu2022` among cars all at one β (as `dial` does) and counts,
//! over the car-steps where the ego is 3–8 m ahead of a car along its lane
//! (where a scripted yielder that lets the baseline ego through 0.86 of the time asks for 0 m/s), which
//! desired speed the learned car chose; then the same episodes with that
//! rule forced on the learned cars, to see whether yielding there is enough.
//! At each ego collision it prints how far along the lane and how fast the
//! nearest car was.
//!
//! `cargo run --release -p tjunction-policies --example yield_probe -- POLICY BETA EPISODES [CHECKPOINTS]`

use anyhow::{Context, Result};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{Driver, MAX_SOCIAL, Outcome, World};
use tjunction_policies::eval::dial::fixed_beta_driver;
use tjunction_policies::eval::ego::ego_policy;
use tjunction_policies::eval::episodes::EpisodeSet;

fn main() -> Result<()> {
    tjunction_policies::threads::own_the_threads();
    let a: Vec<String> = std::env::args().collect();
    let policy = a.get(1).context("POLICY")?.clone();
    let beta: f64 = a.get(2).context("BETA")?.parse()?;
    let episodes: usize = a.get(3).context("EPISODES")?.parse()?;
    let dir = std::path::PathBuf::from(a.get(4).cloned().unwrap_or_else(|| "policies/checkpoints".into()));
    for force in [false, true] {
        run(&policy, beta, episodes, &dir, force)?;
    }
    Ok(())
}

fn run(policy: &str, beta: f64, episodes: usize, dir: &std::path::Path, force: bool) -> Result<()> {
    let set = EpisodeSet::default();
    let seed = set.seed;
    let (mix, mut social) = fixed_beta_driver(policy, beta, dir, derive_seed(seed, 0xD1A1))?.context("no driver")?;
    let mut cfg = set.scenario();
    cfg.social = mix;
    let mut ego = ego_policy("ego_liu2022", dir, seed)?;
    let mut outcomes = [0usize; 3];
    let mut in_zone = [0usize; 3];
    let mut out_zone = [0usize; 3];
    let mut coll_delta = Vec::new();
    let mut w = vec![World::new(cfg.clone(), derive_seed(seed, 0))?];
    for k in 0..episodes {
        w[0].reset(derive_seed(seed, k as u64));
        let mut ea = [0u8; 1];
        let mut sa = [0u8; MAX_SOCIAL];
        loop {
            ego.act(&w, &mut ea)?;
            social.act(&w, &mut sa)?;
            let world = &w[0];
            let ex = world.position(0).x;
            for s in 1..=MAX_SOCIAL {
                if !world.is_present(s) || world.driver(s) != Driver::External {
                    continue;
                }
                let d = (ex - world.position(s).x) * world.direction(s);
                let zone = (3.0..=8.0).contains(&d);
                if zone {
                    in_zone[sa[s - 1] as usize] += 1;
                    if force {
                        sa[s - 1] = 0;
                    }
                } else {
                    out_zone[sa[s - 1] as usize] += 1;
                }
            }
            let out = w[0].step(ea[0], &sa)?.outcome;
            if let Some(o) = out {
                let i = match o {
                    Outcome::Success => 0,
                    Outcome::Timeout => 2,
                    _ => 1,
                };
                outcomes[i] += 1;
                if i == 1 {
                    let world = &w[0];
                    let e = world.position(0);
                    let near = (1..=MAX_SOCIAL).filter(|&s| world.is_present(s)).min_by(|&p, &q| {
                        (world.position(p) - e)
                            .length()
                            .total_cmp(&(world.position(q) - e).length())
                    });
                    if let Some(s) = near {
                        let d = (e.x - world.position(s).x) * world.direction(s);
                        coll_delta.push((
                            d,
                            world.velocity(s).length(),
                            world.ego_path_state().s,
                            world.step_count(),
                        ));
                    }
                }
                break;
            }
        }
    }
    let pct = |h: &[usize; 3]| {
        let n = h.iter().sum::<usize>().max(1) as f64;
        format!(
            "0: {:.2}  0.5: {:.2}  3: {:.2}  (n {})",
            h[0] as f64 / n,
            h[1] as f64 / n,
            h[2] as f64 / n,
            h.iter().sum::<usize>()
        )
    };
    println!(
        "{policy} β {beta:+} forced-yield {force}: success {:.3} collision {:.3} timeout {:.3}",
        outcomes[0] as f64 / episodes as f64,
        outcomes[1] as f64 / episodes as f64,
        outcomes[2] as f64 / episodes as f64
    );
    println!("  actions with the ego 3–8 m ahead along the lane: {}", pct(&in_zone));
    println!("  actions elsewhere:                               {}", pct(&out_zone));
    let mut buckets = std::collections::BTreeMap::new();
    for (d, v, _, _) in &coll_delta {
        let b = if *d < -2.0 {
            "ego behind the car (<-2 m)"
        } else if *d < 3.0 {
            "ego beside or just ahead (-2..3 m)"
        } else {
            "ego 3+ m ahead"
        };
        let e = buckets.entry(b).or_insert((0usize, 0.0f64));
        e.0 += 1;
        e.1 += v;
    }
    for (b, (n, v)) in buckets {
        println!(
            "  collisions, {b}: {n}, nearest car's mean speed {:.2} m/s",
            v / n as f64
        );
    }
    Ok(())
}
