//! Evaluation of an ego driver: `N` seeded episodes (seeds derived from a
//! base that training never uses) against a social set, with success,
//! collision (off-road counts) and timeout rates, 95% Wilson intervals and
//! the mean time to goal.

pub use super::episode_run::EpisodeRun;
use anyhow::{Context, Result};
use serde::Serialize;
use tjunction_core::agents::Policy;
use tjunction_core::sim::{Contact, Driver, Outcome, ScenarioConfig};

/// The base of every evaluation seed; training streams use other bases.
pub const EVAL_SEED_BASE: u64 = 0x5EED_0E7A_1000_0000;

/// The seeded episodes an evaluation runs (`eval`, `cross-eval`, `dial`).
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct EpisodeSet {
    /// Episodes (per cell, where there are cells).
    #[arg(long, default_value_t = 500)]
    pub episodes: usize,
    /// Base seed of the episodes (default: the evaluation base, which
    /// training never uses; every cell runs the same episodes).
    #[arg(long, default_value_t = EVAL_SEED_BASE)]
    pub seed: u64,
    /// P(conservative) of spawned IDM cars.
    #[arg(long, default_value_t = 0.75)]
    pub con_prob: f64,
}

impl Default for EpisodeSet {
    /// The command-line defaults.
    fn default() -> Self {
        Self {
            episodes: 500,
            seed: EVAL_SEED_BASE,
            con_prob: 0.75,
        }
    }
}

impl EpisodeSet {
    /// The default scenario with these episodes' `con_prob`.
    pub fn scenario(&self) -> ScenarioConfig {
        ScenarioConfig {
            con_prob: self.con_prob,
            ..ScenarioConfig::default()
        }
    }

    /// Runs the episodes of `cfg` with `ego` among `social` (for cars with
    /// external drivers), 50 worlds at a time.
    pub fn evaluate(
        &self,
        cfg: &ScenarioConfig,
        ego: &mut dyn Policy,
        social: &mut Option<Box<dyn Policy>>,
        progress: impl FnMut(usize),
    ) -> Result<EvalResult> {
        anyhow::ensure!(self.episodes > 0, "--episodes must be at least 1");
        let social: Option<&mut dyn Policy> = match social {
            Some(s) => Some(s.as_mut()),
            None => None,
        };
        evaluate(cfg, ego, social, self.episodes, self.seed, 50, progress)
    }
}

/// A rate with its 95% interval.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Rate {
    /// Fraction of episodes.
    pub p: f64,
    /// Lower end of the 95% Wilson interval.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Rate {
    /// The Wilson score interval of `k` out of `n`.
    pub fn wilson(k: usize, n: usize) -> Self {
        if n == 0 {
            return Self {
                p: 0.0,
                lo: 0.0,
                hi: 1.0,
            };
        }
        let (k, n, z) = (k as f64, n as f64, 1.96f64);
        let p = k / n;
        let den = 1.0 + z * z / n;
        let c = (p + z * z / (2.0 * n)) / den;
        let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / den;
        Self {
            p,
            lo: (c - h).max(0.0),
            hi: (c + h).min(1.0),
        }
    }
}

/// How one evaluation episode ended, for finding and replaying failures.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeRecord {
    /// Episode index `k`.
    pub episode: usize,
    /// Its seed, `derive_seed(base, k)`.
    pub seed: u64,
    /// How it ended.
    pub outcome: Outcome,
    /// Steps simulated.
    pub steps: u32,
    /// The ego's arclength along its path at the end (m; the goal is past
    /// about 11.4, the conflict zone starts near 0): where a timeout got stuck.
    pub ego_s: f64,
    /// The ego's speed along its path at the end (m/s).
    pub ego_v: f64,
    /// Social cars present at the end.
    pub social_cars: usize,
    /// The car the ego hit, if it did.
    pub contact: Option<Contact>,
}

impl EpisodeRecord {
    /// The CSV header of [`EpisodeRecord::csv_row`].
    pub const CSV_HEADER: &'static str =
        "episode,seed,outcome,steps,ego_s,ego_v,social_cars,hit_driver,hit_beta,hit_speed";

    /// One CSV row; the outcome as `success`, `collision`, `offroad`,
    /// `timeout` or `deadlock`.
    pub fn csv_row(&self) -> String {
        let outcome = match self.outcome {
            Outcome::Success => "success",
            Outcome::Collision => "collision",
            Outcome::OffRoad => "offroad",
            Outcome::Timeout => "timeout",
            Outcome::Deadlock => "deadlock",
        };
        let hit = match self.contact {
            Some(c) => format!("{},{:.3},{:.3}", driver_name(c.driver), c.beta, c.speed),
            None => ",,".to_string(),
        };
        format!(
            "{},{},{outcome},{},{:.3},{:.3},{},{hit}",
            self.episode, self.seed, self.steps, self.ego_s, self.ego_v, self.social_cars
        )
    }
}

/// Writes `records` to `path` as a CSV ([`EpisodeRecord::CSV_HEADER`], one
/// [`EpisodeRecord::csv_row`] per episode), atomically: `eval
/// --episodes-csv` and `oracle --episodes-dir`.
pub fn write_episodes_csv(path: &std::path::Path, records: &[EpisodeRecord]) -> Result<()> {
    let mut csv = String::from(EpisodeRecord::CSV_HEADER);
    csv.push('\n');
    for rec in records {
        csv += &rec.csv_row();
        csv.push('\n');
    }
    crate::checkpoint::write_atomic(path, csv.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// `idm` or `learned`.
fn driver_name(d: Driver) -> &'static str {
    match d {
        Driver::Idm => "idm",
        Driver::External => "learned",
    }
}

/// The collisions of `records` by the car the ego hit: `idm`, or `learned β=B`
/// with β rounded to an integer, most frequent first (ties by name).
pub fn collisions_by_car(records: &[EpisodeRecord]) -> Vec<(String, usize)> {
    let mut v: Vec<(String, usize)> = Vec::new();
    for r in records.iter().filter(|r| r.outcome == Outcome::Collision) {
        let key = match r.contact {
            Some(c) if c.driver == Driver::External => format!("learned β={}", c.beta.round() as i64),
            Some(_) => "idm".to_string(),
            None => "unknown".to_string(),
        };
        match v.iter_mut().find(|(k, _)| *k == key) {
            Some((_, n)) => *n += 1,
            None => v.push((key, 1)),
        }
    }
    v.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    v
}

/// Result of an evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct EvalResult {
    /// Episodes run.
    pub episodes: usize,
    /// Base seed (episode k uses `derive_seed(seed, k)`).
    pub seed: u64,
    /// Success rate.
    pub success: Rate,
    /// Collision rate (off-road included).
    pub collision: Rate,
    /// Timeout rate.
    pub timeout: Rate,
    /// Mean time to goal over successful episodes (s).
    pub mean_time_to_goal_s: f64,
    /// Every episode's ending, in episode order (not part of the JSON).
    #[serde(skip)]
    pub records: Vec<EpisodeRecord>,
}

impl EvalResult {
    /// A printable table; its last line is `success: X collision: Y timeout: Z`.
    pub fn table(&self, ego: &str, social: &str) -> String {
        let row = |name: &str, r: &Rate| format!("{name:<10} {:>7.3}   [{:.3}, {:.3}]\n", r.p, r.lo, r.hi);
        let mut s = format!(
            "ego {ego} vs {social}: {} episodes, seed {:#x}\n",
            self.episodes, self.seed
        );
        s += "outcome       rate   95% interval\n";
        s += &row("success", &self.success);
        s += &row("collision", &self.collision);
        s += &row("timeout", &self.timeout);
        s += &format!("mean time to goal: {:.2} s\n", self.mean_time_to_goal_s);
        s += &format!(
            "success: {:.3} collision: {:.3} timeout: {:.3}",
            self.success.p, self.collision.p, self.timeout.p
        );
        s
    }
}

impl EvalResult {
    /// Success, collision and timeout rates as `0.900,0.050,0.050`.
    pub fn rates_csv(&self) -> String {
        format!("{:.3},{:.3},{:.3}", self.success.p, self.collision.p, self.timeout.p)
    }

    /// A progress line for the `f`-th finished of `n` cells, `label` naming
    /// it, `elapsed_s` after the start: its rates and the time left.
    pub fn progress_line(&self, f: usize, n: usize, label: &str, elapsed_s: f64) -> String {
        format!(
            "[{f}/{n}] {label}  success {:.3} collision {:.3} timeout {:.3}   ({elapsed_s:.0} s, about {:.0} s left)",
            self.success.p,
            self.collision.p,
            self.timeout.p,
            elapsed_s / f.max(1) as f64 * n.saturating_sub(f) as f64
        )
    }
}

/// Runs `episodes` seeded episodes of `cfg` with `ego` (and `social` for
/// cars with external drivers), `parallel` worlds at a time: the steps of
/// an [`EpisodeRun`], each with the ego's actions on every world.
pub fn evaluate(
    cfg: &ScenarioConfig,
    ego: &mut dyn Policy,
    social: Option<&mut dyn Policy>,
    episodes: usize,
    seed: u64,
    parallel: usize,
    mut progress: impl FnMut(usize),
) -> Result<EvalResult> {
    let mut run = EpisodeRun::new(cfg, episodes, seed, parallel)?;
    let mut ego_actions = vec![0u8; run.worlds().len()];
    let mut social = social;
    while !run.is_done() {
        ego.act(run.worlds(), &mut ego_actions)?;
        let before = run.finished();
        run.step(&ego_actions, social.as_deref_mut())?;
        if run.finished() > before {
            progress(run.finished());
        }
    }
    Ok(run.result())
}

impl EvalResult {
    /// The rates and intervals of `records` (one per episode, any order),
    /// episodes from seed base `seed`, steps of `dt` seconds.
    pub fn from_records(mut records: Vec<EpisodeRecord>, seed: u64, dt: f64) -> Self {
        records.sort_by_key(|r| r.episode);
        let episodes = records.len();
        let count = |f: fn(Outcome) -> bool| records.iter().filter(|r| f(r.outcome)).count();
        let success = count(|o| o == Outcome::Success);
        let collision = count(Outcome::is_failure);
        let timeout = count(|o| o == Outcome::Timeout);
        let goal_steps: u64 = records
            .iter()
            .filter(|r| r.outcome == Outcome::Success)
            .map(|r| r.steps as u64)
            .sum();
        EvalResult {
            episodes,
            seed,
            success: Rate::wilson(success, episodes),
            collision: Rate::wilson(collision, episodes),
            timeout: Rate::wilson(timeout, episodes),
            mean_time_to_goal_s: if success > 0 {
                goal_steps as f64 * dt / success as f64
            } else {
                f64::NAN
            },
            records,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tjunction_core::agents::{ConstantPolicy, Role};
    use tjunction_core::rng::derive_seed;
    use tjunction_core::sim::MAX_SOCIAL;

    #[test]
    fn wilson_interval_contains_the_rate() {
        let r = Rate::wilson(45, 50);
        assert!(r.lo < 0.9 && 0.9 < r.hi && r.hi <= 1.0);
        assert_eq!(Rate::wilson(0, 10).lo, 0.0);
    }

    #[test]
    fn a_collision_records_the_car_the_ego_hit() {
        // Full speed into IDM traffic collides often; a learned set's cars are
        // named by their β.
        let mut ego = ConstantPolicy::new(Role::Ego, 2).unwrap();
        let r = evaluate(&ScenarioConfig::default(), &mut ego, None, 30, 3, 5, |_| {}).unwrap();
        let hits = r.records.iter().filter(|x| x.outcome == Outcome::Collision).count();
        assert!(hits > 0, "a fast ego hits someone in 30 episodes");
        for rec in &r.records {
            assert_eq!(rec.contact.is_some(), rec.outcome == Outcome::Collision, "{rec:?}");
            if let Some(c) = rec.contact {
                assert_eq!(c.driver, Driver::Idm);
                assert!((1..=MAX_SOCIAL).contains(&c.slot));
            }
        }
        assert_eq!(collisions_by_car(&r.records), vec![("idm".to_string(), hits)]);
        let row = r.records.iter().find(|x| x.contact.is_some()).unwrap().csv_row();
        assert_eq!(row.split(',').count(), EpisodeRecord::CSV_HEADER.split(',').count());
        assert!(row.contains(",collision,") && row.contains(",idm,"), "{row}");
        let mut rec = r.records[0].clone();
        rec.outcome = Outcome::Collision;
        rec.contact = Some(Contact {
            slot: 1,
            driver: Driver::External,
            beta: -2.6,
            speed: 3.0,
        });
        assert_eq!(
            collisions_by_car(&[rec.clone(), rec]),
            vec![("learned β=-3".to_string(), 2)]
        );
    }

    #[test]
    fn waiting_ego_times_out_everywhere() {
        let mut ego = ConstantPolicy::new(Role::Ego, 0).unwrap();
        let r = evaluate(&ScenarioConfig::default(), &mut ego, None, 6, 1, 3, |_| {}).unwrap();
        assert_eq!(r.timeout.p, 1.0);
        // One record per episode, in order, each with its derived seed.
        assert_eq!(r.records.len(), 6);
        for (k, rec) in r.records.iter().enumerate() {
            assert_eq!(
                (rec.episode, rec.seed, rec.outcome),
                (k, derive_seed(1, k as u64), Outcome::Timeout)
            );
            assert!(rec.ego_v.abs() < 1e-9, "a waiting ego ends at rest");
        }
        assert!(
            r.table("wait", "idm")
                .ends_with("success: 0.000 collision: 0.000 timeout: 1.000")
        );
    }
}
