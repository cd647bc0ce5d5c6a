//! [`CausalPlanner`]: a reference ego that plans on sampled futures.
//!
//! Every [`PlannerConfig::replan_every`] steps it tries each plan of its
//! library on [`PlannerConfig::futures`] copies of the world, scores the
//! plans by how their copies end within [`PlannerConfig::horizon`] steps and
//! drives the best plan until the next decision. It knows what the drivers
//! are (their networks, their recurrent states, every car's β and trait)
//! but not what they will draw: each copy's future draws, the world's
//! (spawns, IDM noise) and the learned drivers' action samples, come from
//! the planner's own generator. So it is causal, unlike the clairvoyant
//! `oracle`, and like it a reference planner: it reads types no ego could
//! see.
//!
//! Futures share their seeds across plans (common random numbers), so two
//! plans are compared on the same draws. Every copy of every deciding world
//! steps together: one forward pass of the social drivers per simulated
//! step serves all of them. Plans that begin with the same actions share
//! those steps: on one future their copies are alike until the plans part,
//! so only the first plan of each such group is simulated, and the others
//! are copied from it at the step where they part (or take its score if it
//! has ended by then).
//!
//! Plans under a gap rule ([`PlanLibrary::gap_go`], none by default) are
//! not open-loop: [`Shield`]'s check holds their `go` short of the lower
//! lane until no car of either lane could come, read in each copy from that
//! copy's cars (and, driven, from the real ones); once in, they drive on.
//! Among drivers of unknown β such a plan goes in the futures whose cars
//! let it and waits in the others, where an open-loop plan must be safe in
//! every future at once. They share no steps.
//!
//! With [`PlannerConfig::verify_plans`] set, the few plans that scored
//! best are scored again on [`PlannerConfig::verify_futures`] fresh
//! futures, and the plan driven is the best of them over all their
//! futures. The best of many plans scored on a few futures each is often
//! one whose futures were lucky (none of its few futures held the car that
//! does not stop); its fresh futures tell.
//!
//! Scores: reaching the goal 1; a collision (or leaving the road)
//! `-collision_cost`; a deadlock (IDM traffic) `-collision_cost / 2`; still
//! driving at the horizon (or the episode's time limit) `0.2 + 0.5 ·
//! min(progress / 10 m, 1)`, so that among plans that all stay safe it
//! prefers the one that moves, except, among learned cars, standing (under
//! 0.5 m/s) inside the lanes (from where the ego's box enters the lower
//! lane's band), where an ego held by its emergency brake waits to be hit:
//! `-collision_cost / 2`. Among IDM cars standing there is a wait like any
//! other: a conservative car the ego entered in front of stops for it, and
//! the lane behind that car waits too, while the ego waits for a gap in
//! the upper lane (as the RL egos do); the deadlock rule below ends the
//! copies in which that car stopped within the brake's reach. (Scoring it
//! −cost/2 there as well, as until 2026-12-24, made the planner wait short
//! of the lane instead: 0.870 against 0.925 on the first 200 episodes.)
//!
//! Holding short ([`PlannerConfig::hold_short`], on by default): among
//! learned cars and from a decision taken with the ego's box short of the
//! lanes, a copy whose ego is inside them at the horizon scores
//! `-collision_cost / 2`, moving or not: the ego enters only on a plan that
//! crosses within the horizon (or, failing any, the least bad). Without it
//! the planner nosed into the lower lane on plans still driving there at
//! the horizon, and among A2C cars stood where a car that does not stop
//! comes, with no plan back (a third of the collisions over 100 validation
//! episodes per learned set, for the same success: the record
//! `causal-hold-short-2026-12-25`).
//!
//! A deadlock: the ego held at rest by its emergency brake beside a car at
//! rest for [`DEADLOCK_STEPS`] steps. A yielding IDM car stops for an ego
//! entering its lane ahead of it; if it stops within the brake's reach the
//! brake holds the ego, the car keeps yielding to it, and neither moves
//! again: the episode times out. Among IDM cars the copies end there (the
//! simulator's deadlock rule, switched on in them only) instead of scoring
//! as still driving or as standing like any other wait. Learned cars that
//! stop beside the ego may move again, and both rules cost them success
//! (a2c_u-1_3, 30 episodes: timeouts 0.13 to 0.33), so there the planner
//! scores as before.

use super::beliefs::{self, Beliefs};
use super::beta_filter::BetaFilter;
use super::learned_social::LearnedSocial;
pub use super::plan::PlanLibrary;
use super::plan::{GapRule, Plan, WAIT};
use super::plan_score::Scoring;
use super::shield::Shield;
use super::{AgentError, Belief, Policy, Role, check_out};
use crate::rng::derive_seed;
use crate::sim::geometry::Lane;
use crate::sim::{MAX_SOCIAL, Outcome, World};
use serde::Serialize;

/// How the causal planner searches.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlannerConfig {
    /// Sampled futures per plan.
    pub futures: usize,
    /// Steps between decisions.
    pub replan_every: u32,
    /// Steps each copy is simulated ahead.
    pub horizon: u32,
    /// The score of a collision is minus this.
    pub collision_cost: f64,
    /// The plans.
    pub library: PlanLibrary,
    /// Base of the planner's own random draws.
    pub seed: u64,
    /// How many of the best-scoring plans are scored again on fresh
    /// futures before one is driven (0: none; see [`CausalPlanner`]).
    pub verify_plans: usize,
    /// Fresh futures each of them is scored on.
    pub verify_futures: usize,
    /// Among learned cars, from outside the lanes, count a copy that ends
    /// inside them short of the goal as standing there (see
    /// [`CausalPlanner`]): enter only to cross. On by default (since
    /// 2026-12-25); the `ego_plan` runs without it
    /// ([`super::ego_plan::planner_config`]).
    pub hold_short: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            futures: 6,
            replan_every: 5,
            horizon: 70,
            collision_cost: 10.0,
            library: PlanLibrary::default(),
            seed: 0x0CA0_5A1E,
            verify_plans: 0,
            verify_futures: 0,
            hold_short: true,
        }
    }
}

impl PlannerConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), AgentError> {
        let bad = |what: &str| Err(AgentError::Net(format!("planner settings: {what}")));
        if self.futures == 0 {
            return bad("at least one future per plan");
        }
        if self.replan_every == 0 {
            return bad("the replanning period must be at least one step");
        }
        if self.horizon == 0 {
            return bad("the horizon must be at least one step");
        }
        if !(self.collision_cost.is_finite() && self.collision_cost >= 0.0) {
            return bad("the collision cost must be finite and not negative");
        }
        if self.verify_plans > 0 && self.verify_futures == 0 {
            return bad("plans scored again need at least one fresh future");
        }
        if !self.library.gap_go.iter().all(GapRule::is_valid) {
            return bad("a gap rule's speed and margin must be finite and not negative");
        }
        Ok(())
    }

    /// The settings in words, for reports.
    pub fn describe(&self) -> String {
        let plans: Vec<String> = self.library.plans().iter().map(Plan::describe).collect();
        let verify = if self.verify_plans > 0 {
            format!(
                ", the best {} scored again on {} fresh futures",
                self.verify_plans, self.verify_futures
            )
        } else {
            String::new()
        };
        let hold = if self.hold_short {
            ", holding short of the lanes among learned cars until a plan crosses them"
        } else {
            ""
        };
        format!(
            "{} plans ({}), {} sampled futures each{verify}, horizon {} steps, a decision every {} steps, collision cost {}{hold}",
            plans.len(),
            plans.join("; "),
            self.futures,
            self.horizon,
            self.replan_every,
            self.collision_cost
        )
    }
}

/// Steps brake-locked at rest beside a car at rest after which a copy in
/// IDM traffic ends as a deadlock (such a lock never resolves; 1 s leaves the horizon time
/// to see it).
pub const DEADLOCK_STEPS: u32 = 10;

/// What the copies of one decision are doing.
#[derive(Clone, Debug, Default)]
struct Copies {
    worlds: Vec<World>,
    /// The world each copy came from (its index in the caller's slice).
    source: Vec<usize>,
    /// The plan each copy drives.
    plan: Vec<usize>,
    active: Vec<bool>,
    score: Vec<f64>,
    seeds: Vec<u64>,
    acts: Vec<u8>,
}

/// The causal planning ego (see the module's documentation).
#[derive(Clone, Debug)]
pub struct CausalPlanner {
    name: String,
    cfg: PlannerConfig,
    plans: Vec<Plan>,
    /// Per plan, the check of its gap rule (built once: it samples the ego's path).
    gaps: Vec<Option<Shield>>,
    /// The drivers' model, kept in step with the real drivers' recurrent
    /// states by running it on the real worlds (none in IDM traffic).
    model: Option<LearnedSocial>,
    /// Its copy that drives the simulated futures.
    sim: Option<LearnedSocial>,
    /// What it believes of the cars instead of knowing their types (the
    /// `ego_plan`: see [`super::ego_plan`]).
    beliefs: Option<Box<Beliefs>>,
    /// Per world: the plan driven and the step it was chosen at.
    current: Vec<Option<(usize, u32)>>,
    /// Per world: the mean score of every plan at the last decision.
    scores: Vec<Vec<f64>>,
    /// `lead[p * horizon + t]`: the first plan whose actions agree with plan
    /// `p`'s over steps `0..=t` (`p` itself where it parts from the earlier ones).
    lead: Vec<usize>,
    copies: Copies,
    scratch: Vec<u8>,
    /// How its copies still driving are scored (built once: it samples the
    /// ego's path for where the lanes begin).
    scoring: Scoring,
    /// Copy-steps simulated so far (for speed reports).
    simulated: u64,
    decisions: u64,
}

impl CausalPlanner {
    /// A planner among the drivers `model` (the same networks as the
    /// learned cars' drivers; `None` for IDM traffic). Fails on bad settings
    /// (the library always holds `go`, `creep` and `wait`).
    pub fn new(cfg: PlannerConfig, model: Option<LearnedSocial>) -> Result<Self, AgentError> {
        cfg.validate()?;
        let plans = cfg.library.plans();
        let lead = leads(&plans, cfg.horizon);
        let gaps = gap_checks(&plans);
        let scoring = Scoring::new(cfg.collision_cost, cfg.hold_short);
        Ok(Self {
            name: "causal".into(),
            plans,
            gaps,
            sim: model.clone(),
            model,
            beliefs: None,
            cfg,
            current: Vec::new(),
            scores: Vec::new(),
            lead,
            copies: Copies::default(),
            scratch: Vec::new(),
            scoring,
            simulated: 0,
            decisions: 0,
        })
    }

    /// Its settings.
    pub fn config(&self) -> &PlannerConfig {
        &self.cfg
    }

    /// Its model of the drivers, in step with the real ones (none in IDM traffic).
    pub fn model(&self) -> Option<&LearnedSocial> {
        self.model.as_ref()
    }

    /// Its β filter, if it plans on beliefs (`ego_plan`).
    pub fn filter(&self) -> Option<&BetaFilter> {
        self.beliefs.as_deref().map(|b| &b.filter)
    }

    /// Plans on beliefs instead of types: its copies' cars are driven by
    /// the model of `beliefs` with the β it infers (the `ego_plan`).
    pub(super) fn with_beliefs(mut self, name: &str, beliefs: Beliefs, sim: LearnedSocial) -> Self {
        self.name = name.into();
        self.model = None;
        self.sim = Some(sim);
        self.beliefs = Some(Box::new(beliefs));
        self
    }

    /// Its plans, in order.
    pub fn plans(&self) -> &[Plan] {
        &self.plans
    }

    /// The plan world `env` drives now, if it has one.
    pub fn current_plan(&self, env: usize) -> Option<&Plan> {
        self.current.get(env).copied().flatten().map(|(p, _)| &self.plans[p])
    }

    /// The mean score of every plan (in [`CausalPlanner::plans`] order) at
    /// world `env`'s last decision (over all its futures, for the plans
    /// scored again).
    pub fn last_scores(&self, env: usize) -> Option<&[f64]> {
        self.scores.get(env).map(Vec::as_slice).filter(|s| !s.is_empty())
    }

    /// Whether it plans among IDM cars it knows to be IDM cars.
    fn idm(&self) -> bool {
        self.model.is_none() && self.beliefs.is_none()
    }

    /// Decisions taken and copy-steps simulated so far.
    pub fn work(&self) -> (u64, u64) {
        (self.decisions, self.simulated)
    }

    /// Plans for the worlds `deciders` (indices into `worlds`): the best plan of each.
    fn decide(&mut self, worlds: &[World], deciders: &[usize]) -> Result<Vec<usize>, AgentError> {
        let (np, nf) = (self.plans.len(), self.cfg.futures);
        let every: Vec<usize> = (0..np).collect();
        let sets = vec![every; deciders.len()];
        self.make_copies(worlds, deciders, &sets, nf, None);
        self.simulate(worlds, nf, true)?;
        let mut best = self.best_plans(worlds.len(), deciders);
        let k = self.cfg.verify_plans.min(np);
        if k == 0 {
            return Ok(best);
        }
        // The best few again, on futures of their own: the plan that scored
        // best on a few futures is, among many, often one whose few futures
        // were lucky.
        let m = self.cfg.verify_futures;
        let candidates: Vec<Vec<usize>> = deciders.iter().map(|&e| top_plans(&self.scores[e], k)).collect();
        self.make_copies(worlds, deciders, &candidates, m, Some(VERIFY_SALT));
        self.simulate(worlds, m, false)?;
        for (d, &e) in deciders.iter().enumerate() {
            let means = &mut self.scores[e];
            let mut top = (best[d], f64::NEG_INFINITY);
            for (j, &p) in candidates[d].iter().enumerate() {
                let at = (d * k + j) * m;
                let fresh: f64 = self.copies.score[at..at + m].iter().sum();
                let mean = (means[p] * nf as f64 + fresh) / (nf + m) as f64;
                means[p] = mean;
                if mean > top.1 {
                    top = (p, mean);
                }
            }
            best[d] = top.0;
        }
        Ok(best)
    }

    /// Simulates the copies of [`Self::make_copies`] (`nf` futures per
    /// plan) to their ends or the horizon and scores them. With `share`
    /// (every plan of the library, in order, per decider) the plans that
    /// begin alike share their first steps.
    fn simulate(&mut self, worlds: &[World], nf: usize, share: bool) -> Result<(), AgentError> {
        let n = self.copies.plan.len();
        let scoring = self.scoring;
        let c = &mut self.copies;
        let h = self.cfg.horizon as usize;
        let lead = &self.lead;
        // Only the first plan of each group that begins alike starts.
        c.active.clear();
        c.active.extend(c.plan.iter().map(|&p| !share || lead[p * h] == p));
        c.score.clear();
        c.score.resize(n, f64::NAN);
        c.acts.resize(n * MAX_SOCIAL, 0);
        if let (Some(b), Some(sim)) = (&self.beliefs, &mut self.sim) {
            sim.set_copies(&b.copy_hidden, &b.copy_live, &c.seeds)?;
        } else if let (Some(model), Some(sim)) = (&self.model, &mut self.sim) {
            sim.sync_copies(model, &c.source, &c.seeds)?;
        }
        // The step whose groups the copies not simulated follow at the end.
        let mut last = h - 1;
        for t in 0..h {
            if share && t > 0 {
                for i in 0..n {
                    let p = c.plan[i];
                    let was = lead[p * h + t - 1];
                    if lead[p * h + t] != p || was == p {
                        continue;
                    }
                    // Plan p parts from plan `was` here: copy its copy on this future.
                    let j = i - (p - was) * nf;
                    if c.active[j] {
                        let (done, rest) = c.worlds.split_at_mut(i);
                        rest[0].clone_from(&done[j]);
                        if let Some(sim) = &mut self.sim {
                            sim.copy_copy(j, i)?;
                        }
                        c.active[i] = true;
                    } else {
                        c.score[i] = c.score[j];
                    }
                }
            }
            if !c.active.iter().any(|a| *a) {
                last = t;
                break;
            }
            if let Some(sim) = &mut self.sim {
                sim.act_active(&c.worlds, &c.active, &mut c.acts)?;
            }
            for i in 0..n {
                if !c.active[i] {
                    continue;
                }
                let a = plan_action(&self.plans, &self.gaps, c.plan[i], t as u32, &c.worlds[i]);
                let acts = &c.acts[i * MAX_SOCIAL..(i + 1) * MAX_SOCIAL];
                self.simulated += 1;
                if let Some(o) = c.worlds[i].step(a, acts)?.outcome {
                    c.active[i] = false;
                    c.score[i] = match o {
                        Outcome::Success => 1.0,
                        Outcome::Timeout => scoring.still_driving(&c.worlds[i], &worlds[c.source[i]]),
                        Outcome::Deadlock => -self.cfg.collision_cost / 2.0,
                        _ => -self.cfg.collision_cost,
                    };
                }
            }
        }
        for i in 0..n {
            if c.active[i] {
                c.score[i] = scoring.still_driving(&c.worlds[i], &worlds[c.source[i]]);
            }
        }
        // The copies never simulated end as their group's first (an earlier one).
        if share {
            for i in 0..n {
                if c.score[i].is_nan() {
                    let p = c.plan[i];
                    c.score[i] = c.score[i - (p - lead[p * h + last]) * nf];
                }
            }
        }
        Ok(())
    }

    /// For every decider `deciders[d]`, one copy of its world per plan of
    /// `sets[d]` and per future (`nf` of them), in (decider, plan, future)
    /// order, each reseeded with the future's draws (the same for every
    /// plan), and the drivers' samplers' seeds. `salt` keys the draws of a
    /// second round apart from the first's.
    fn make_copies(&mut self, worlds: &[World], deciders: &[usize], sets: &[Vec<usize>], nf: usize, salt: Option<u64>) {
        let n: usize = sets.iter().map(|s| s.len() * nf).sum();
        let idm = self.idm();
        if let Some(b) = &mut self.beliefs {
            b.prepare(n);
        }
        let c = &mut self.copies;
        c.worlds.truncate(n);
        c.source.clear();
        c.plan.clear();
        c.seeds.clear();
        let mut k = 0;
        for (&e, set) in deciders.iter().zip(sets) {
            let w = &worlds[e];
            // A believing ego keys its draws to what it sees, never to the episode's seed.
            let key = match &self.beliefs {
                Some(_) => beliefs::observed_key(w),
                None => w.seed(),
            };
            let mut decision = derive_seed(derive_seed(self.cfg.seed, key), w.step_count() as u64);
            if let Some(salt) = salt {
                decision = derive_seed(decision, salt);
            }
            if let Some(b) = &mut self.beliefs {
                b.draw_futures(e, nf, decision);
            }
            for &p in set {
                for f in 0..nf as u64 {
                    if k < c.worlds.len() {
                        c.worlds[k].clone_from(w);
                    } else {
                        c.worlds.push(w.clone());
                    }
                    c.worlds[k].set_history(false);
                    if idm {
                        c.worlds[k].cfg.deadlock_steps = DEADLOCK_STEPS;
                    }
                    if let Some(b) = &mut self.beliefs {
                        b.believe(&mut c.worlds[k], k, e, f as usize);
                    }
                    // The same draws for future f of every plan.
                    c.worlds[k].reseed_future(derive_seed(decision, 2 * f));
                    c.seeds.push(derive_seed(decision, 2 * f + 1));
                    c.source.push(e);
                    c.plan.push(p);
                    k += 1;
                }
            }
        }
    }

    /// The best plan of each decider: the highest mean score over its
    /// futures, the first on ties; the means are kept for [`Self::last_scores`].
    fn best_plans(&mut self, n_worlds: usize, deciders: &[usize]) -> Vec<usize> {
        let (np, nf) = (self.plans.len(), self.cfg.futures);
        let c = &self.copies;
        self.decisions += deciders.len() as u64;
        let mut best = Vec::with_capacity(deciders.len());
        self.scores.resize(n_worlds, Vec::new());
        for (d, &e) in deciders.iter().enumerate() {
            let mut top = (0, f64::NEG_INFINITY);
            let means = &mut self.scores[e];
            means.clear();
            for p in 0..np {
                let at = (d * np + p) * nf;
                let mean = c.score[at..at + nf].iter().sum::<f64>() / nf as f64;
                means.push(mean);
                if mean > top.1 {
                    top = (p, mean);
                }
            }
            best.push(top.0);
        }
        best
    }
}

/// Per plan, the check of its gap rule, if it has one.
fn gap_checks(plans: &[Plan]) -> Vec<Option<Shield>> {
    plans
        .iter()
        .map(|p| p.gap.map(|g| Shield::new(g.speed, g.margin_s)))
        .collect()
}

/// The action of plan `p` at its step `t` in `world`: its own, or `wait`
/// where its gap rule (`gaps[p]`) holds it back short of the lower lane.
/// Once the ego's box is in that lane it has committed (entering asked
/// both lanes clear) and drives on: braking there, for a car that has
/// moved since, would leave it standing in one lane or the other.
fn plan_action(plans: &[Plan], gaps: &[Option<Shield>], p: usize, t: u32, world: &World) -> u8 {
    let a = plans[p].action(t);
    match &gaps[p] {
        Some(shield) if world.ego_path_state().s < shield.entry_s(Lane::Lower) => shield.filter(world, a),
        _ => a,
    }
}

/// For every plan `p` and step `t < horizon`, `lead[p * horizon + t]`: the
/// first plan whose actions agree with `p`'s over steps `0..=t` (a plan
/// under a gap rule, whose actions depend on its world, leads itself).
fn leads(plans: &[Plan], horizon: u32) -> Vec<usize> {
    let h = horizon as usize;
    let mut lead = vec![0; plans.len() * h];
    let open = |q: usize| plans[q].gap.is_none();
    for t in 0..h {
        for p in 0..plans.len() {
            let a = plans[p].action(t as u32);
            // Groups only split: the first of p's group at t - 1 that acts as p does at t.
            lead[p * h + t] = if open(p) {
                (0..=p)
                    .find(|&q| {
                        open(q)
                            && (t == 0 || lead[q * h + t - 1] == lead[p * h + t - 1])
                            && plans[q].action(t as u32) == a
                    })
                    .unwrap_or(p)
            } else {
                p
            };
        }
    }
    lead
}

/// Keys the draws of the second round (the best plans scored again) apart from the first's.
const VERIFY_SALT: u64 = 0x005E_C00D;

/// The `k` plans of highest mean score `means`, best first (the earlier one on ties).
fn top_plans(means: &[f64], k: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..means.len()).collect();
    order.sort_by(|&a, &b| means[b].total_cmp(&means[a]).then(a.cmp(&b)));
    order.truncate(k);
    order
}

impl Policy for CausalPlanner {
    fn name(&self) -> &str {
        &self.name
    }

    fn role(&self) -> Role {
        Role::Ego
    }

    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        check_out(Role::Ego, worlds.len(), out)?;
        self.current.resize(worlds.len(), None);
        let every = self.cfg.replan_every;
        let deciders: Vec<usize> = (0..worlds.len())
            .filter(|&e| {
                let w = &worlds[e];
                !w.is_done() && (w.step_count().is_multiple_of(every) || self.current[e].is_none())
            })
            .collect();
        if let Some(b) = &mut self.beliefs {
            b.filter.update(worlds);
        }
        // Plan from the drivers' states before they see this step, as the
        // copies' first step will show it to them.
        if !deciders.is_empty() {
            let best = self.decide(worlds, &deciders)?;
            for (&e, p) in deciders.iter().zip(best) {
                self.current[e] = Some((p, worlds[e].step_count()));
            }
        }
        for (e, w) in worlds.iter().enumerate() {
            out[e] = match self.current[e] {
                Some((p, since)) if !w.is_done() => plan_action(&self.plans, &self.gaps, p, w.step_count() - since, w),
                _ => WAIT,
            };
        }
        if let Some(model) = &mut self.model {
            self.scratch.resize(worlds.len() * MAX_SOCIAL, 0);
            model.act(worlds, &mut self.scratch)?;
        }
        if let Some(b) = &mut self.beliefs {
            b.filter.advance(worlds)?;
        }
        Ok(())
    }

    fn beliefs(&self, env: usize, slot: usize) -> Option<Belief> {
        let f: &BetaFilter = &self.beliefs.as_ref()?.filter;
        if !f.tracks(env, slot) {
            return None;
        }
        let (mean, sd) = f.mean_std(env, slot)?;
        Some(Belief {
            mean,
            sd,
            idm: f.idm_probability(env, slot)?,
            blind: f.blind_probability(env, slot)?,
        })
    }

    fn try_clone(&self) -> Option<Box<dyn Policy>> {
        Some(Box::new(self.clone()))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::agents::plan::{CREEP, GO};
    use crate::agents::shield::Shield;
    use crate::sim::ScenarioConfig;

    #[test]
    fn from_rest_at_the_lanes_edge_go_crosses_within_the_default_horizon() {
        // Holding short asks a plan from outside to cross within the
        // horizon: on an empty road it must be able to.
        let lane_s = Shield::default().entry_s(Lane::Lower);
        let cfg = ScenarioConfig {
            traffic: false,
            ..ScenarioConfig::default()
        };
        let mut w = World::new(cfg, 3).unwrap();
        while w.ego_path_state().s < lane_s - 0.3 {
            w.step(CREEP, &[WAIT; MAX_SOCIAL]).unwrap();
        }
        for _ in 0..30 {
            w.step(WAIT, &[WAIT; MAX_SOCIAL]).unwrap();
        }
        assert!(w.ego_path_state().v_s < 0.05, "{:?}", w.ego_path_state());
        assert!(w.ego_path_state().s < lane_s);
        let h = PlannerConfig::default().horizon;
        let mut steps = 0;
        let outcome = loop {
            steps += 1;
            if let Some(o) = w.step(GO, &[WAIT; MAX_SOCIAL]).unwrap().outcome {
                break o;
            }
            assert!(steps < h, "still driving after the horizon");
        };
        assert_eq!(outcome, Outcome::Success);
        assert!(steps + 10 < h, "{steps} steps of {h}: too tight to cross");
    }

    #[test]
    fn the_plans_scored_again_are_the_best_first() {
        assert_eq!(top_plans(&[0.2, 0.9, -5.0, 0.9, 0.5], 3), vec![1, 3, 4]);
        assert_eq!(top_plans(&[0.2, 0.9], 5), vec![1, 0]);
        assert!(top_plans(&[0.2], 0).is_empty());
    }

    #[test]
    fn a_gap_plan_leads_itself_and_waits_for_an_oncoming_car() {
        use crate::sim::Driver;
        use crate::sim::geometry::CAR_LENGTH;
        use crate::sim::traits::Trait;
        let rule = GapRule {
            speed: 0.0,
            margin_s: 1.0,
        };
        let library = PlanLibrary {
            gap_go: vec![rule],
            ..PlanLibrary::default()
        };
        let plans = library.plans();
        let g = plans.len() - 1;
        assert_eq!(plans[g], Plan::gap_go(rule));
        let h = 70;
        let lead = leads(&plans, h);
        for t in 0..h as usize {
            // Its actions depend on its world: no plan shares its steps.
            assert_eq!(lead[g * h as usize + t], g);
            assert!((0..g).all(|p| lead[p * h as usize + t] != g));
        }
        // Without it, the open plans share as before.
        assert_eq!(&lead[..g * h as usize], &leads(&plans[..g], h)[..]);
        let gaps = gap_checks(&plans);
        let mut w = World::new(ScenarioConfig::default(), 1).unwrap();
        w.clear_traffic();
        w.place_ego(-2.6, 0.0).unwrap();
        assert_eq!(plan_action(&plans, &gaps, g, 0, &w), GO, "an empty road");
        // A car 6 m to the right in the lower lane, coming at 3 m/s: wait;
        // the same car at rest (a car yielding) lets it go.
        w.place_social(Lane::Lower, 6.0 + CAR_LENGTH, 3.0, Trait::Aggressive, Driver::Idm, 0.0)
            .unwrap();
        assert_eq!(plan_action(&plans, &gaps, g, 0, &w), WAIT);
        assert_eq!(plan_action(&plans, &gaps, 0, 0, &w), GO, "the open `go` goes");
        let mut still = World::new(ScenarioConfig::default(), 1).unwrap();
        still.clear_traffic();
        still.place_ego(-2.6, 0.0).unwrap();
        still
            .place_social(Lane::Lower, 6.0 + CAR_LENGTH, 0.0, Trait::Aggressive, Driver::Idm, 0.0)
            .unwrap();
        assert_eq!(plan_action(&plans, &gaps, g, 0, &still), GO);
        // Inside the lower lane it has committed: it drives on past a car
        // coming in the upper lane, where the shield alone would brake.
        // (Just short of the upper lane at 3 m/s, it could no longer stop before it.)
        let up_s = Shield::default().entry_s(Lane::Upper) - 0.3;
        assert!(up_s > Shield::default().entry_s(Lane::Lower));
        let mut inside = World::new(ScenarioConfig::default(), 1).unwrap();
        inside.clear_traffic();
        inside.place_ego(up_s, 3.0).unwrap();
        inside
            .place_social(Lane::Upper, -4.0, 3.0, Trait::Aggressive, Driver::Idm, 0.0)
            .unwrap();
        assert_eq!(Shield::new(rule.speed, rule.margin_s).filter(&inside, GO), WAIT);
        assert_eq!(plan_action(&plans, &gaps, g, 0, &inside), GO);
        let bad = PlannerConfig {
            library: PlanLibrary {
                gap_go: vec![GapRule {
                    speed: -1.0,
                    margin_s: 1.0,
                }],
                ..PlanLibrary::default()
            },
            ..PlannerConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn plans_share_their_steps_until_they_part() {
        let plans = PlanLibrary::default().plans();
        let h = 70;
        let lead = leads(&plans, h);
        let at = |p: usize, t: usize| lead[p * h as usize + t];
        let first_of = |a: u8| plans.iter().position(|q| q.action(0) == a).unwrap_or(usize::MAX);
        for (p, plan) in plans.iter().enumerate() {
            // At the first step each plan follows the first plan of its first action.
            assert_eq!(at(p, 0), first_of(plan.action(0)), "{}", plan.describe());
            for t in 0..h as usize {
                let q = at(p, t);
                assert!(q <= p && (0..=t as u32).all(|s| plans[q].action(s) == plan.action(s)));
            }
            // By the horizon the default plans have all parted.
            assert_eq!(at(p, h as usize - 1), p, "{}", plan.describe());
        }
    }
}
