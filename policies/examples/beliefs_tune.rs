//! How well the β filter alone reads meta-policy cars, for a few settings:
//! the mean absolute error of its posterior means after 1, 2 and 5 s and
//! how often the true β lies within one standard deviation, with the ego
//! creeping into the junction so that the cars have someone to react to.
//! `cargo run --release -p tjunction-policies --example beliefs_tune -- [SET] [EPISODES]`

use anyhow::Result;
use tjunction_core::agents::{BetaFilter, BetaFilterConfig};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig, World};
use tjunction_policies::drivers::{load_social_net, social_set};

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let set = args.next().unwrap_or_else(|| "meta".into());
    let episodes: u64 = args.next().map_or(Ok(10), |s| s.parse())?;
    let dir = std::path::Path::new("policies/checkpoints");
    let meta = load_social_net(dir, "social_meta", "social_meta")?;
    let (mix, _) = social_set(&set, dir, 7)?;
    let cfg = ScenarioConfig {
        social: mix,
        ..ScenarioConfig::default()
    };
    let marks = [10u32, 20, 50];
    for (tau, eps) in [(1.0, 0.1), (0.5, 0.1), (0.25, 0.1), (0.1, 0.1), (0.25, 0.3)] {
        let fc = BetaFilterConfig {
            temperature: tau,
            uniform_mix: eps,
            // The meta-policy's hypotheses only, as when τ was chosen.
            idm_prior: 0.0,
            ..BetaFilterConfig::default()
        };
        let mut filter = BetaFilter::new(fc, meta.clone())?;
        let (_, mut social) = social_set(&set, dir, 7)?;
        // Per mark: error sum, within one sd, cars.
        let mut err = [(0.0, 0usize, 0usize); 3];
        for ep in 0..episodes {
            let mut w = World::new(cfg.clone(), derive_seed(0xB17A, ep))?;
            let mut age = [0u32; MAX_SOCIAL];
            let mut acts = vec![0u8; MAX_SOCIAL];
            for t in 0..150 {
                let ws = std::slice::from_ref(&w);
                filter.update(ws);
                for k in 0..MAX_SOCIAL {
                    let slot = k + 1;
                    age[k] = if filter.tracks(0, slot) { age[k] + 1 } else { 0 };
                    if let Some(m) = marks.iter().position(|&a| a == age[k]) {
                        let (mean, sd) = filter.mean_std(0, slot).unwrap_or((0.0, 0.0));
                        let d = (mean - w.beta(slot)).abs();
                        err[m].0 += d;
                        err[m].1 += usize::from(d <= sd);
                        err[m].2 += 1;
                    }
                }
                filter.advance(ws)?;
                social.act(ws, &mut acts)?;
                // Wait 3 s, then creep: the cars meet an ego at the junction.
                let ego = if t < 30 { 0 } else { 1 };
                if w.step(ego, &acts)?.outcome.is_some() {
                    break;
                }
            }
        }
        let cells: Vec<String> = marks
            .iter()
            .zip(err)
            .map(|(m, (e, c, n))| {
                format!(
                    "{:.0} s: {:.3} ({:.0}% within 1 sd, {n} cars)",
                    *m as f64 / 10.0,
                    e / n.max(1) as f64,
                    100.0 * c as f64 / n.max(1) as f64
                )
            })
            .collect();
        println!("τ {tau} ε {eps}: {}", cells.join("; "));
    }
    Ok(())
}
