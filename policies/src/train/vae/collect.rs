//! `collect`: records labelled 20-step history windows for VAE pretraining
//! (\[L\]'s data collection, `scenario.md` §9.4). A batch of default-scenario
//! worlds runs with the ego held at action 0 (waiting at the stop line) and
//! IDM social cars; every `every`-th step, every social car that the ego
//! would infer now (`infer_mask`) and that has at least `min_steps` valid
//! steps gives one window, labelled with its trait (conservative = 1).
//!
//! Whole episodes are assigned to the held-out split by a seeded draw, so
//! no held-out car ever contributes a training window.
//!
//! With `--social SET` (the mixed VAE of `method.md` §6 step 5) a share
//! `--social-episode-prob` of the episodes has every car driven by that
//! learned set (β across its range), the rest IDM; windows of learned cars
//! are flagged so the trait reports score IDM cars only.

use super::{DEFAULT_DATA, WindowSet, valid_steps};
use crate::progress;
use anyhow::{Context, Result, ensure};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;
use tjunction_core::env::BatchEnv;
use tjunction_core::obs::HIST_OBS_DIM;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{Driver, MAX_SOCIAL, ScenarioConfig, Trait};

/// Salt of the held-out draw, so it is independent of the world's own draws.
const HELD_OUT_SALT: u64 = 0x5ae4_e1d0_u64;

/// Arguments of `collect`.
#[derive(clap::Args, Clone, Debug)]
pub struct CollectArgs {
    /// Output file (safetensors).
    #[arg(long, default_value = DEFAULT_DATA)]
    pub out: PathBuf,
    /// Number of windows to collect (training and held-out together).
    #[arg(long, default_value_t = 400_000)]
    pub windows: usize,
    /// Seed of the batch of worlds.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of worlds stepped together.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// P(conservative) of each spawn draw (`[L]` `con_prob`; default 0.75,
    /// which gives about 0.38 conservative cars).
    #[arg(long, default_value_t = 0.75)]
    pub con_prob: f64,
    /// Fraction of episodes held out from training (for evaluation).
    #[arg(long, default_value_t = 0.2)]
    pub held_out: f64,
    /// Minimum number of valid steps of a window.
    #[arg(long, default_value_t = 5)]
    pub min_steps: usize,
    /// Take windows every this many steps.
    #[arg(long, default_value_t = 20)]
    pub every: u32,
    /// Social cars: `idm`, or a learned set (`meta`, ...; see
    /// `social::social_set`) in a share `--social-episode-prob` of the episodes.
    #[arg(long, default_value = "idm")]
    pub social: String,
    /// With a learned `--social` set: the probability that an episode's cars are learned.
    #[arg(long, default_value_t = 0.5)]
    pub social_episode_prob: f64,
    /// Checkpoint directory (for a learned `--social` set).
    #[arg(long, default_value = crate::checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
}

impl CollectArgs {
    fn validate(&self) -> Result<()> {
        ensure!(self.windows > 0, "--windows must be at least 1");
        ensure!(self.envs > 0, "--envs must be at least 1");
        ensure!(
            (0.0..=1.0).contains(&self.con_prob),
            "--con-prob must be in [0, 1], got {}",
            self.con_prob
        );
        ensure!(
            (0.0..1.0).contains(&self.held_out),
            "--held-out must be in [0, 1), got {}",
            self.held_out
        );
        ensure!(
            (1..=tjunction_core::obs::HIST_STEPS).contains(&self.min_steps),
            "--min-steps must be in 1..={}, got {}",
            tjunction_core::obs::HIST_STEPS,
            self.min_steps
        );
        ensure!(self.every > 0, "--every must be at least 1");
        Ok(())
    }
}

/// Whether the episode reset with `episode_seed` is held out.
pub fn is_held_out(episode_seed: u64, fraction: f64) -> bool {
    Rng::new(derive_seed(episode_seed, HELD_OUT_SALT)).uniform() < fraction
}

/// Collects windows until `args.windows` are gathered; returns them.
pub fn collect_windows(args: &CollectArgs, progress: &ProgressBar) -> Result<(WindowSet, u64)> {
    args.validate()?;
    let mut cfg = ScenarioConfig {
        con_prob: args.con_prob,
        ..ScenarioConfig::default()
    };
    let mut policy = crate::drivers::use_social_set(
        &mut cfg,
        &args.social,
        &args.checkpoints,
        args.seed,
        args.social_episode_prob,
        "the collection",
    )?;
    let n = args.envs;
    let mut env = BatchEnv::new(cfg, n, args.seed).context("building the batch of worlds")?;
    let ego = vec![0u8; n];
    let mut social = vec![0u8; n * MAX_SOCIAL];
    let mut hist = vec![0.0f32; n * MAX_SOCIAL * HIST_OBS_DIM];
    let mut infer = vec![0.0f32; n * MAX_SOCIAL];
    let mut episode: Vec<u32> = (0..n as u32).collect();
    let mut next_episode = n as u32;
    let mut set = WindowSet::default();
    let mut steps: u64 = 0;
    while set.len() < args.windows {
        if let Some(p) = policy.as_mut() {
            p.act(env.worlds(), &mut social)?;
        }
        env.step(&ego, &social).context("stepping the worlds")?;
        steps += 1;
        for e in 0..n {
            if env.ended[e].is_some() {
                episode[e] = next_episode;
                next_episode = next_episode.checked_add(1).context("more than 2^32 episodes")?;
            }
        }
        if !steps.is_multiple_of(args.every as u64) {
            continue;
        }
        env.write_history(&mut hist, &mut infer)
            .context("writing history windows")?;
        for (e, w) in env.worlds().iter().enumerate() {
            let held = is_held_out(w.seed(), args.held_out) as u8;
            for k in 0..MAX_SOCIAL {
                let i = e * MAX_SOCIAL + k;
                let row = &hist[i * HIST_OBS_DIM..(i + 1) * HIST_OBS_DIM];
                if infer[i] < 0.5 || valid_steps(row) < args.min_steps {
                    continue;
                }
                let slot = k + 1;
                let upper = (w.direction(slot) > 0.0) as u8;
                if w.driver(slot) == Driver::External {
                    set.push_learned(row, held, upper, episode[e]);
                } else {
                    let label = (w.trait_of(slot) == Trait::Conservative) as u8;
                    set.push(row, label, held, upper, episode[e]);
                }
                if set.len() >= args.windows {
                    break;
                }
            }
            if set.len() >= args.windows {
                break;
            }
        }
        progress.set_position(set.len() as u64);
    }
    Ok((set, steps * n as u64))
}

/// `collect`: gathers the windows and writes them to `args.out`.
pub fn collect(args: &CollectArgs) -> Result<()> {
    let start = Instant::now();
    let bar = progress::bar(args.windows as u64);
    bar.set_style(
        ProgressStyle::with_template("collect {bar:40} {pos}/{len} windows [{elapsed_precise}, eta {eta}]")
            .context("progress bar template")?,
    );
    let (set, world_steps) = collect_windows(args, &bar)?;
    bar.finish();
    set.save(&args.out)
        .with_context(|| format!("saving windows to {}", args.out.display()))?;
    let held = set.held_out.iter().filter(|&&h| h == 1).count();
    let full = (0..set.len())
        .filter(|&i| valid_steps(set.row(i)) == tjunction_core::obs::HIST_STEPS)
        .count();
    let episodes = set.episode.iter().max().map_or(0, |m| *m as usize + 1);
    println!(
        "wrote {} windows ({} training, {held} held-out; {:.3} from learned cars; IDM cars {:.3} conservative; \
         {:.3} full 20-step; {:.3} upper lane) from {world_steps} world steps over {episodes} episodes to {} in {:.1} s",
        set.len(),
        set.len() - held,
        set.learned_fraction(),
        set.idm_only().conservative_fraction(),
        full as f64 / set.len() as f64,
        set.upper_lane.iter().map(|&u| u as f64).sum::<f64>() / set.len() as f64,
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(windows: usize) -> CollectArgs {
        CollectArgs {
            out: PathBuf::from("unused"),
            windows,
            seed: 3,
            envs: 4,
            con_prob: 0.75,
            held_out: 0.3,
            min_steps: 5,
            every: 20,
            social: "idm".into(),
            social_episode_prob: 0.5,
            checkpoints: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("checkpoints"),
        }
    }

    #[test]
    fn a_learned_set_contributes_flagged_windows_in_its_share_of_episodes() {
        let bar = ProgressBar::hidden();
        let a = CollectArgs {
            social: "meta".into(),
            ..args(1500)
        };
        let (set, _) = collect_windows(&a, &bar).unwrap();
        let f = set.learned_fraction();
        assert!(f > 0.15 && f < 0.85, "learned fraction {f}");
        // An episode's windows are all learned or all IDM.
        for i in 0..set.len() {
            for j in 0..set.len() {
                if set.episode[i] == set.episode[j] {
                    assert_eq!(set.learned[i], set.learned[j], "episode {}", set.episode[i]);
                }
            }
        }
        assert_eq!(
            set.idm_only().len() + (f * set.len() as f64).round() as usize,
            set.len()
        );
        let bad = CollectArgs {
            social: "nobody".into(),
            ..args(10)
        };
        assert!(collect_windows(&bad, &bar).is_err());
    }

    #[test]
    fn collects_labelled_windows_reproducibly() {
        let bar = ProgressBar::hidden();
        let (a, steps) = collect_windows(&args(500), &bar).unwrap();
        assert_eq!(a.len(), 500);
        assert!(steps > 0);
        for i in 0..a.len() {
            assert!(valid_steps(a.row(i)) >= 5);
        }
        let con = a.conservative_fraction();
        assert!(con > 0.1 && con < 0.9, "conservative fraction {con}");
        // Held-out is per episode: no episode is in both splits.
        for i in 0..a.len() {
            for j in 0..a.len() {
                if a.episode[i] == a.episode[j] {
                    assert_eq!(a.held_out[i], a.held_out[j]);
                }
            }
        }
        let (b, _) = collect_windows(&args(500), &bar).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn bad_arguments_are_rejected() {
        let bar = ProgressBar::hidden();
        for bad in [
            CollectArgs { envs: 0, ..args(10) },
            CollectArgs { windows: 0, ..args(10) },
            CollectArgs {
                held_out: 1.0,
                ..args(10)
            },
            CollectArgs {
                con_prob: 1.5,
                ..args(10)
            },
            CollectArgs {
                min_steps: 21,
                ..args(10)
            },
        ] {
            assert!(collect_windows(&bad, &bar).is_err());
        }
    }
}
