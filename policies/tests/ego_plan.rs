//! The `ego_plan`: nothing privileged reaches its decisions, its filter
//! finds a meta-policy car's β, and bad settings are refused.

#![allow(clippy::unwrap_used)]

mod common;

use common::checkpoints;
use tjunction_core::agents::plan::GapRule;
use tjunction_core::agents::{BetaFilter, BetaFilterConfig, CausalPlanner, PlannerConfig, Policy, Sampling, ego_plan};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{BetaDist, MAX_SOCIAL, ScenarioConfig, SocialMix, World};
use tjunction_policies::drivers::{learned_social_set, load_social_net, social_set};

/// A small planner, so the debug-built tests stay quick.
fn small() -> PlannerConfig {
    common::small(20)
}

fn meta_cfg(beta: BetaDist) -> ScenarioConfig {
    ScenarioConfig {
        social: SocialMix {
            learned_prob: 1.0,
            beta,
        },
        ..ScenarioConfig::default()
    }
}

/// `a` with everything the ego cannot observe changed: every car's β (and
/// every other car handed to its IDM driver), the world's future draws.
fn hidden_changed(a: &World, step: u32) -> World {
    let mut b = a.clone();
    for slot in 1..=MAX_SOCIAL {
        if b.is_present(slot) {
            if slot % 2 == 0 {
                b.set_external(slot, None).unwrap();
            } else {
                b.set_beta(slot, -2.5 + 0.37 * slot as f64).unwrap();
            }
        }
    }
    b.reseed_future(derive_seed(99, step as u64));
    b
}

/// Drives `a` for `steps` steps with the meta-policy's cars, and at every
/// step asks `pa` to act on it and `pb` on its copy with the hidden state
/// changed; returns the steps at which they disagreed (actions or scores).
fn disagreements(pa: &mut CausalPlanner, pb: &mut CausalPlanner, steps: u32) -> usize {
    let cfg = meta_cfg(BetaDist::Uniform { lo: -1.0, hi: 3.0 });
    let (_, mut real) = social_set("meta", &checkpoints(), 5).unwrap();
    let mut a = World::new(cfg, derive_seed(21, 0)).unwrap();
    let (mut x, mut y, mut acts) = ([0u8], [0u8], vec![0u8; MAX_SOCIAL]);
    let mut differ = 0;
    for _ in 0..steps {
        let b = hidden_changed(&a, a.step_count());
        pa.act(std::slice::from_ref(&a), &mut x).unwrap();
        pb.act(std::slice::from_ref(&b), &mut y).unwrap();
        let beliefs = |p: &CausalPlanner| (1..=MAX_SOCIAL).map(|s| p.beliefs(0, s)).collect::<Vec<_>>();
        if x != y || pa.last_scores(0) != pb.last_scores(0) || beliefs(pa) != beliefs(pb) {
            differ += 1;
        }
        real.act(std::slice::from_ref(&a), &mut acts).unwrap();
        if a.step(x[0], &acts).unwrap().outcome.is_some() {
            break;
        }
    }
    differ
}

/// Runs `filter` on `w` for up to `steps` steps, the cars driven by
/// `real` and the ego creeping, so the cars have someone to react to.
fn watch(filter: &mut BetaFilter, real: &mut dyn Policy, w: &mut World, steps: usize) {
    let mut acts = vec![0u8; MAX_SOCIAL];
    for _ in 0..steps {
        let ws = std::slice::from_ref(w);
        filter.update(ws);
        filter.advance(ws).unwrap();
        real.act(ws, &mut acts).unwrap();
        if w.step(1, &acts).unwrap().outcome.is_some() {
            break;
        }
    }
}

fn plan_ego() -> CausalPlanner {
    plan_ego_with(BetaFilterConfig::default())
}

fn plan_ego_with(filter: BetaFilterConfig) -> CausalPlanner {
    plan_ego_on(small(), filter)
}

fn plan_ego_on(cfg: PlannerConfig, filter: BetaFilterConfig) -> CausalPlanner {
    let meta = load_social_net(&checkpoints(), "social_meta", "social_meta").unwrap();
    ego_plan(cfg, filter, meta).unwrap()
}

/// The filter with the family of drivers that do not see the ego.
fn with_blind() -> BetaFilterConfig {
    BetaFilterConfig {
        blind_prior: 0.2,
        ..BetaFilterConfig::default()
    }
}

#[test]
fn nothing_the_ego_cannot_observe_changes_its_decisions() {
    let (mut pa, mut pb) = (plan_ego(), plan_ego());
    assert_eq!(disagreements(&mut pa, &mut pb, 30), 0);
    // It watched cars and planned on what it believes of them.
    assert!((1..=MAX_SOCIAL).any(|s| {
        pa.beliefs(0, s)
            .is_some_and(|b| b.sd > 0.0 && (0.0..=1.0).contains(&b.idm))
    }));
    assert!(pa.work().0 >= 6, "{} decisions", pa.work().0);
    // The same check catches a planner that reads the cars' types.
    let (_, model) = learned_social_set("meta", &checkpoints(), Sampling::Greedy).unwrap();
    let mut ta = CausalPlanner::new(small(), Some(model.clone())).unwrap();
    let mut tb = CausalPlanner::new(small(), Some(model)).unwrap();
    assert!(disagreements(&mut ta, &mut tb, 30) > 0);
}

#[test]
fn with_drivers_that_ignore_the_ego_nothing_privileged_reaches_it_either() {
    let (mut pa, mut pb) = (plan_ego_with(with_blind()), plan_ego_with(with_blind()));
    assert_eq!(disagreements(&mut pa, &mut pb, 30), 0);
    assert!((1..=MAX_SOCIAL).any(|s| pa.beliefs(0, s).is_some_and(|b| b.blind > 0.0 && b.blind < 1.0)));
}

#[test]
fn the_blind_family_is_a_second_grid_with_its_own_prior() {
    let meta = load_social_net(&checkpoints(), "social_meta", "social_meta").unwrap();
    let cfg = with_blind();
    let g = cfg.grid.len();
    let mut filter = BetaFilter::new(cfg.clone(), meta).unwrap();
    let (_, mut real) = social_set("meta", &checkpoints(), 3).unwrap();
    let mut w = World::new(meta_cfg(BetaDist::Fixed(1.0)), derive_seed(4, 1)).unwrap();
    filter.update(std::slice::from_ref(&w));
    // A car not yet watched has the prior.
    let p = filter.posterior(0, 1).unwrap();
    assert_eq!(p.len(), 2 * g + 2);
    assert!((p[g..2 * g].iter().sum::<f64>() - cfg.blind_prior).abs() < 1e-12);
    assert!((p[2 * g..].iter().sum::<f64>() - cfg.idm_prior).abs() < 1e-12);
    assert_eq!(
        filter.hypothesis(0, 1, g),
        tjunction_core::sim::Believed::Blind(cfg.grid[0])
    );
    assert_eq!(
        filter.hypothesis(0, 1, g - 1),
        tjunction_core::sim::Believed::Meta(cfg.grid[g - 1])
    );
    watch(&mut filter, real.as_mut(), &mut w, 40);
    let watched: Vec<usize> = (1..=MAX_SOCIAL).filter(|&s| filter.tracks(0, s)).collect();
    assert!(!watched.is_empty());
    for s in watched {
        let p = filter.posterior(0, s).unwrap();
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9 && p.iter().all(|q| *q >= 0.0));
        let blind = filter.blind_probability(0, s).unwrap();
        assert!((blind - p[g..2 * g].iter().sum::<f64>()).abs() < 1e-12);
        // Watching moved it off the prior.
        assert!((blind - cfg.blind_prior).abs() > 1e-6, "slot {s}: {blind}");
    }
}

#[test]
fn the_filter_finds_the_beta_of_meta_policy_cars() {
    // Every car at one β, far from the prior's mean: after a while of
    // watching, the posterior means lean towards it.
    let meta = load_social_net(&checkpoints(), "social_meta", "social_meta").unwrap();
    let mut errs = Vec::new();
    for beta in [-2.0, 2.5] {
        let mut filter = BetaFilter::new(BetaFilterConfig::default(), meta.clone()).unwrap();
        let (_, mut real) = social_set("meta", &checkpoints(), 3).unwrap();
        let mut w = World::new(meta_cfg(BetaDist::Fixed(beta)), derive_seed(4, 0)).unwrap();
        watch(&mut filter, real.as_mut(), &mut w, 60);
        let means: Vec<f64> = (1..=MAX_SOCIAL)
            .filter(|&s| filter.tracks(0, s))
            .map(|s| filter.mean_std(0, s).unwrap().0)
            .collect();
        assert!(!means.is_empty());
        let mean = means.iter().sum::<f64>() / means.len() as f64;
        errs.push((beta, mean));
        // A posterior is a distribution over the grid.
        let p = filter.posterior(0, 1).unwrap();
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9 && p.iter().all(|q| *q >= 0.0));
    }
    let ((lo, lo_mean), (hi, hi_mean)) = (errs[0], errs[1]);
    assert!(
        lo_mean < hi_mean,
        "β {lo}: mean {lo_mean:.2}; β {hi}: mean {hi_mean:.2}"
    );
}

#[test]
fn bad_filter_settings_and_models_are_refused() {
    let meta = load_social_net(&checkpoints(), "social_meta", "social_meta").unwrap();
    for cfg in [
        BetaFilterConfig {
            grid: vec![],
            ..BetaFilterConfig::default()
        },
        BetaFilterConfig {
            grid: vec![1.0, 0.0],
            ..BetaFilterConfig::default()
        },
        BetaFilterConfig {
            grid: vec![f64::NAN],
            ..BetaFilterConfig::default()
        },
        BetaFilterConfig {
            uniform_mix: 0.0,
            ..BetaFilterConfig::default()
        },
        BetaFilterConfig {
            speed_noise: -1.0,
            ..BetaFilterConfig::default()
        },
        BetaFilterConfig {
            blind_prior: 1.0,
            idm_prior: 0.0,
            ..BetaFilterConfig::default()
        },
        BetaFilterConfig {
            blind_prior: 0.5,
            idm_prior: 0.5,
            ..BetaFilterConfig::default()
        },
        BetaFilterConfig {
            blind_prior: -0.1,
            ..BetaFilterConfig::default()
        },
    ] {
        let e = ego_plan(small(), cfg, meta.clone()).err().unwrap().to_string();
        assert!(e.contains("β filter settings"), "{e}");
    }
    // An A2C driver is no model of the dial.
    let a2c = load_social_net(&checkpoints(), "social_a2c_b0", "social_a2c").unwrap();
    let e = ego_plan(small(), BetaFilterConfig::default(), a2c)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("conditioned on β"), "{e}");
}

/// The filter taking each episode's cars to be all of one kind.
fn by_episode() -> BetaFilterConfig {
    BetaFilterConfig {
        episode_types: true,
        ..BetaFilterConfig::default()
    }
}

#[test]
fn with_episodes_of_one_kind_nothing_privileged_reaches_it_either() {
    let (mut pa, mut pb) = (plan_ego_with(by_episode()), plan_ego_with(by_episode()));
    assert_eq!(disagreements(&mut pa, &mut pb, 30), 0);
}

#[test]
fn with_a_gap_plan_nothing_privileged_reaches_it_either() {
    // The gap rule reads the cars of each copy and of the real world: their
    // positions and velocities only.
    let gap = || {
        let mut cfg = small();
        cfg.library.gap_go = vec![GapRule {
            speed: 0.0,
            margin_s: 1.0,
        }];
        plan_ego_on(cfg, BetaFilterConfig::default())
    };
    let (mut pa, mut pb) = (gap(), gap());
    assert_eq!(disagreements(&mut pa, &mut pb, 30), 0);
    let plans = pa.plans();
    assert!(plans.last().is_some_and(|p| p.gap.is_some()));
    assert_eq!(pa.last_scores(0).map(<[f64]>::len), Some(plans.len()));
}

#[test]
fn episodes_of_one_kind_pool_every_cars_evidence() {
    let meta = load_social_net(&checkpoints(), "social_meta", "social_meta").unwrap();
    let idm_world = ScenarioConfig {
        social: SocialMix {
            learned_prob: 0.0,
            beta: BetaDist::Fixed(0.0),
        },
        ..ScenarioConfig::default()
    };
    let mut learned = Vec::new();
    for (cfg, seed) in [(meta_cfg(BetaDist::Uniform { lo: -1.0, hi: 3.0 }), 0), (idm_world, 1)] {
        let mut filter = BetaFilter::new(by_episode(), meta.clone()).unwrap();
        let (_, mut real) = social_set("meta", &checkpoints(), 3).unwrap();
        let mut w = World::new(cfg, derive_seed(5, seed)).unwrap();
        filter.update(std::slice::from_ref(&w));
        assert!(
            (filter.learned_probability(0) - 0.5).abs() < 1e-12,
            "the prior before any car is seen"
        );
        watch(&mut filter, real.as_mut(), &mut w, 80);
        let p_learned = filter.learned_probability(0);
        let watched: Vec<usize> = (1..=MAX_SOCIAL).filter(|&s| filter.tracks(0, s)).collect();
        assert!(watched.len() >= 2, "{watched:?}");
        for s in watched {
            // Every car present takes the episode's odds.
            let p = filter.posterior(0, s).unwrap();
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9 && p.iter().all(|q| *q >= 0.0));
            assert!((filter.idm_probability(0, s).unwrap() - (1.0 - p_learned)).abs() < 1e-9);
        }
        learned.push(p_learned);
    }
    assert!(learned[0] > 0.9 && learned[1] < 0.1, "P(learned episode): {learned:?}");
    // Pooling needs an IDM hypothesis to weigh against.
    let cfg = BetaFilterConfig {
        episode_types: true,
        idm_prior: 0.0,
        ..BetaFilterConfig::default()
    };
    assert!(cfg.validate().is_err());
}
