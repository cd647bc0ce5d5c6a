//! `oracle`: a clairvoyant planning ego, the ceiling of a social set.
//!
//! At the start of every episode it tries a library of open-loop plans on
//! copies of the world and of the social drivers (which carry every random
//! generator, so a copy sees the true future), commits to the first plan
//! that reaches the goal and drives it. A plan is a few phases of one
//! action each, then `go` (3 m/s) to the end. The library, in search order,
//! is four families of trunks, each a prefix and then one action held, from
//! which a `go` branches every [`BRANCH_EVERY`] steps:
//! - wait k, then go (k = 0 is "go");
//! - creep (0.5 m/s) k, then go;
//! - go 1, 2 or 3 s, wait k, then go;
//! - creep 2 or 4 s, wait k, then go.
//!
//! Its success over a set bounds from above what any ego can reach there,
//! up to the library. With no plan reaching the goal it drives the best
//! failing one: a timeout (a trunk held to the end) before a collision,
//! a later collision before an earlier one.

use super::report::Ceiling;
use crate::drivers::{SOCIAL_SETS, social_set};
use crate::eval::episodes::{EpisodeRecord, EpisodeSet, EvalResult};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;
use tjunction_core::agents::Policy;
use tjunction_core::agents::plan::{CREEP, GO, Plan, WAIT};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{MAX_SOCIAL, Outcome, ScenarioConfig, World};

/// Steps between the branch points of a trunk (0.5 s).
pub const BRANCH_EVERY: u32 = 5;

/// A trunk of the library: `prefix`, then `hold` to the end.
struct Trunk {
    prefix: Vec<(u8, u32)>,
    hold: u8,
}

/// The plan library: which trunks, and how often a `go` branches off them.
#[derive(clap::Args, Clone, Debug, PartialEq, Serialize)]
pub struct Library {
    /// Steps between the branch points of a trunk.
    #[arg(long, default_value_t = BRANCH_EVERY)]
    pub branch_every: u32,
    /// Lengths (steps) of the `go` phase of the go–wait–go trunks.
    #[arg(long, value_delimiter = ',', default_value = "10,20,30")]
    pub go_first: Vec<u32>,
    /// Lengths (steps) of the `creep` phase of the creep–wait–go trunks.
    #[arg(long, value_delimiter = ',', default_value = "20,40")]
    pub creep_first: Vec<u32>,
}

impl Default for Library {
    fn default() -> Self {
        Self {
            branch_every: BRANCH_EVERY,
            go_first: vec![10, 20, 30],
            creep_first: vec![20, 40],
        }
    }
}

impl Library {
    /// Checks the options.
    pub fn validate(&self) -> Result<()> {
        anyhow::ensure!(self.branch_every > 0, "--branch-every must be at least 1");
        Ok(())
    }

    /// The trunks, in search order.
    fn trunks(&self) -> Vec<Trunk> {
        let mut v = vec![
            Trunk {
                prefix: vec![],
                hold: WAIT,
            },
            Trunk {
                prefix: vec![],
                hold: CREEP,
            },
        ];
        v.extend(self.go_first.iter().map(|&n| Trunk {
            prefix: vec![(GO, n)],
            hold: WAIT,
        }));
        v.extend(self.creep_first.iter().map(|&n| Trunk {
            prefix: vec![(CREEP, n)],
            hold: WAIT,
        }));
        v
    }

    /// The library in words, for the report.
    pub fn describe(&self) -> String {
        let list = |v: &[u32]| v.iter().map(u32::to_string).collect::<Vec<_>>().join("/");
        format!(
            "wait k then go; creep k then go; go {} steps, wait k, go; creep {} steps, wait k, go; k every {} steps",
            list(&self.go_first),
            list(&self.creep_first),
            self.branch_every
        )
    }
}

/// A world and its learned drivers (none for IDM traffic), stepped together.
struct Sim {
    world: World,
    social: Option<Box<dyn Policy>>,
    acts: [u8; MAX_SOCIAL],
}

impl Sim {
    fn new(world: &World, social: Option<&dyn Policy>) -> Result<Self> {
        let social = match social {
            Some(p) => Some(
                p.try_clone()
                    .with_context(|| format!("the social driver `{}` cannot be copied for planning", p.name()))?,
            ),
            None => None,
        };
        Ok(Self {
            world: world.clone(),
            social,
            acts: [0; MAX_SOCIAL],
        })
    }

    fn copy(&self) -> Result<Self> {
        Self::new(&self.world, self.social.as_deref())
    }

    /// One step with ego action `a`: how the episode ended, if it did.
    fn step(&mut self, a: u8) -> Result<Option<Outcome>> {
        let social: Option<&mut dyn Policy> = match &mut self.social {
            Some(p) => Some(p.as_mut()),
            None => None,
        };
        step(&mut self.world, social, &mut self.acts, a)
    }

    /// Holds `a` until the episode ends: how and at which step.
    fn run_out(&mut self, a: u8) -> Result<(Outcome, u32)> {
        loop {
            if let Some(o) = self.step(a)? {
                return Ok((o, self.world.step_count()));
            }
        }
    }
}

/// `social` borrowed again for a shorter while.
fn again<'a>(social: &'a mut Option<&mut dyn Policy>) -> Option<&'a mut dyn Policy> {
    match social {
        Some(p) => Some(&mut **p),
        None => None,
    }
}

/// One step of `world` with ego action `a`, the learned cars driven by `social`.
fn step(
    world: &mut World,
    social: Option<&mut dyn Policy>,
    acts: &mut [u8; MAX_SOCIAL],
    a: u8,
) -> Result<Option<Outcome>> {
    if let Some(s) = social {
        s.act(std::slice::from_ref(world), acts)?;
    }
    Ok(world.step(a, acts)?.outcome)
}

/// The plan an episode commits to, with the outcome its copies predicted.
#[derive(Clone, Debug)]
pub struct Planned {
    /// The plan.
    pub plan: Plan,
    /// The predicted ending and its step.
    pub predicted: (Outcome, u32),
    /// Plans simulated to find it.
    pub tried: usize,
}

/// Whether ending `a` is a better fallback than `b` (neither a success):
/// a timeout before a failure, a later failure before an earlier one.
fn better_fallback(a: (Outcome, u32), b: (Outcome, u32)) -> bool {
    match (a.0 == Outcome::Timeout, b.0 == Outcome::Timeout) {
        (true, false) => true,
        (false, true) => false,
        _ => a.1 > b.1,
    }
}

/// The state of one episode's search: plans simulated so far and the best
/// failing one.
#[derive(Default)]
struct Search {
    tried: usize,
    fallback: Option<(Plan, (Outcome, u32))>,
}

impl Search {
    /// Records a simulated plan and its ending: the plan to commit to if it
    /// reached the goal.
    fn consider(&mut self, plan: Plan, end: (Outcome, u32)) -> Option<Planned> {
        self.tried += 1;
        if end.0 == Outcome::Success {
            return Some(Planned {
                plan,
                predicted: end,
                tried: self.tried,
            });
        }
        if self.fallback.as_ref().is_none_or(|(_, b)| better_fallback(end, *b)) {
            self.fallback = Some((plan, end));
        }
        None
    }
}

/// Searches the library from the start of the episode in `world`, the
/// learned cars driven by `social` (left untouched: only copies move).
pub fn plan_episode(world: &World, social: Option<&dyn Policy>, library: &Library) -> Result<Planned> {
    let start = Sim::new(world, social)?;
    let mut search = Search::default();
    for trunk in library.trunks() {
        let held_to_the_end = Plan {
            phases: trunk.prefix.clone(),
            then: trunk.hold,
            gap: None,
        };
        let mut sim = start.copy()?;
        // The prefix, which may end the episode by itself.
        let mut ended = None;
        'prefix: for &(a, n) in &trunk.prefix {
            for _ in 0..n {
                if let Some(o) = sim.step(a)? {
                    ended = Some((o, sim.world.step_count()));
                    break 'prefix;
                }
            }
        }
        if let Some(end) = ended {
            if let Some(p) = search.consider(held_to_the_end, end) {
                return Ok(p);
            }
            continue;
        }
        let mut held = 0u32;
        loop {
            if held.is_multiple_of(library.branch_every) {
                let end = sim.copy()?.run_out(GO)?;
                let mut phases = trunk.prefix.clone();
                phases.push((trunk.hold, held));
                if let Some(p) = search.consider(
                    Plan {
                        phases,
                        then: GO,
                        gap: None,
                    },
                    end,
                ) {
                    return Ok(p);
                }
            }
            held += 1;
            if let Some(o) = sim.step(trunk.hold)? {
                // The trunk held to its end is a plan of its own.
                if let Some(p) = search.consider(held_to_the_end, (o, sim.world.step_count())) {
                    return Ok(p);
                }
                break;
            }
        }
    }
    let (plan, predicted) = search.fallback.context("the plan library is empty")?;
    Ok(Planned {
        plan,
        predicted,
        tried: search.tried,
    })
}

/// Drives `plan` in `world` with `social` (both moved on): the ending and its step.
pub fn drive(world: &mut World, mut social: Option<&mut dyn Policy>, plan: &Plan) -> Result<(Outcome, u32)> {
    let mut acts = [0u8; MAX_SOCIAL];
    loop {
        let a = plan.action(world.step_count());
        if let Some(o) = step(world, again(&mut social), &mut acts, a)? {
            return Ok((o, world.step_count()));
        }
    }
}

/// The oracle over `episodes` episodes of `cfg` from seed base `seed`
/// (episode k from `derive_seed(seed, k)`, as every evaluation), the
/// learned cars driven by `social`: the outcomes, the plans and how many
/// predicted outcomes the drive did not reproduce (0 unless copies leak).
pub fn evaluate(
    cfg: &ScenarioConfig,
    mut social: Option<&mut dyn Policy>,
    library: &Library,
    episodes: usize,
    seed: u64,
    mut progress: impl FnMut(usize),
) -> Result<(EvalResult, Vec<Planned>, usize)> {
    anyhow::ensure!(episodes > 0, "need at least one episode");
    let mut world = World::new(cfg.clone(), derive_seed(seed, 0)).context("building the evaluation world")?;
    let mut records = Vec::with_capacity(episodes);
    let mut plans = Vec::with_capacity(episodes);
    let mut mismatches = 0;
    for k in 0..episodes {
        if k > 0 {
            world.reset(derive_seed(seed, k as u64));
        }
        let planned = plan_episode(&world, social.as_deref().map(|p| p as &dyn Policy), library)?;
        let end = drive(&mut world, again(&mut social), &planned.plan)?;
        if end != planned.predicted {
            mismatches += 1;
        }
        let path = world.ego_path_state();
        records.push(EpisodeRecord {
            episode: k,
            seed: world.seed(),
            outcome: end.0,
            steps: end.1,
            ego_s: path.s,
            ego_v: path.v_s,
            social_cars: world.social_count(),
            contact: world.ego_contact(),
        });
        plans.push(planned);
        progress(k + 1);
    }
    Ok((EvalResult::from_records(records, seed, cfg.dt), plans, mismatches))
}

/// The clairvoyant ceiling of set `social` over the episodes of `set`,
/// with `library`'s plans and the social drivers in `checkpoints`.
pub fn ceiling(set: &EpisodeSet, library: &Library, checkpoints: &Path, social: &str) -> Result<Ceiling> {
    let t0 = Instant::now();
    let mut cfg = set.scenario();
    let mut policy: Option<Box<dyn Policy>> = None;
    if social != "idm" {
        anyhow::ensure!(
            SOCIAL_SETS.contains(&social),
            "unknown social set `{social}` (available: idm, {})",
            SOCIAL_SETS.join(", ")
        );
        let (mix, p) = social_set(social, checkpoints, set.seed)?;
        cfg.social = mix;
        policy = Some(p);
    }
    let social_policy: Option<&mut dyn Policy> = match &mut policy {
        Some(p) => Some(p.as_mut()),
        None => None,
    };
    let (result, plans, mismatches) = evaluate(&cfg, social_policy, library, set.episodes, set.seed, |_| {})
        .with_context(|| format!("planning against {social}"))?;
    let mut committed: Vec<(String, usize)> = Vec::new();
    for (p, r) in plans.iter().zip(&result.records) {
        if r.outcome == Outcome::Success {
            let f = p.plan.family();
            match committed.iter_mut().find(|(k, _)| *k == f) {
                Some((_, n)) => *n += 1,
                None => committed.push((f, 1)),
            }
        }
    }
    Ok(Ceiling {
        kind: "clairvoyant".into(),
        social: social.into(),
        plans_tried_mean: plans.iter().map(|p| p.tried as f64).sum::<f64>() / plans.len().max(1) as f64,
        copy_steps_mean: 0.0,
        mismatches,
        committed,
        result,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn fallbacks_prefer_timeouts_then_late_failures() {
        let t = (Outcome::Timeout, 500);
        let early = (Outcome::Collision, 40);
        let late = (Outcome::Collision, 90);
        assert!(better_fallback(t, late) && !better_fallback(late, t));
        assert!(better_fallback(late, early) && !better_fallback(early, late));
    }

    /// The committed plan's predicted ending is the one that happens, and
    /// planning leaves the world and the drivers as they were.
    fn predictions_hold(cfg: &ScenarioConfig, mut social: Option<Box<dyn Policy>>, episodes: u64) -> usize {
        let mut successes = 0;
        for k in 0..episodes {
            let mut world = World::new(cfg.clone(), derive_seed(77, k)).unwrap();
            let planned = plan_episode(&world, social.as_deref(), &Library::default()).unwrap();
            let s: Option<&mut dyn Policy> = match &mut social {
                Some(p) => Some(p.as_mut()),
                None => None,
            };
            let end = drive(&mut world, s, &planned.plan).unwrap();
            assert_eq!(end, planned.predicted, "episode {k}: {}", planned.plan.describe());
            successes += usize::from(end.0 == Outcome::Success);
        }
        successes
    }

    #[test]
    fn the_committed_plan_ends_as_predicted_in_idm_traffic() {
        let ok = predictions_hold(&ScenarioConfig::default(), None, 6);
        assert!(ok >= 4, "the oracle reached the goal in {ok} of 6 IDM episodes");
    }

    #[test]
    fn the_committed_plan_ends_as_predicted_among_learned_cars() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("checkpoints");
        let (mix, policy) = social_set("meta", &dir, 5).unwrap();
        let cfg = ScenarioConfig {
            social: mix,
            ..ScenarioConfig::default()
        };
        predictions_hold(&cfg, Some(policy), 3);
        // A set of drivers, one network per β.
        let (mix, policy) = social_set("a2c_u-1_3", &dir, 6).unwrap();
        let cfg = ScenarioConfig {
            social: mix,
            ..ScenarioConfig::default()
        };
        predictions_hold(&cfg, Some(policy), 2);
    }
}
