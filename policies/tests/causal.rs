//! The causal planner (`oracle --causal`): its model of the drivers stays in
//! step with the real drivers, its decisions never depend on the future
//! draws of the world (with its second round of futures too), it scores
//! its best plans again where asked, and it drives through an empty road.

#![allow(clippy::unwrap_used)]

mod common;

use common::checkpoints;
use tjunction_core::agents::{CausalPlanner, LearnedSocial, PlannerConfig, Policy, Sampling};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{MAX_SOCIAL, Outcome, ScenarioConfig, World};
use tjunction_policies::drivers::{learned_social_set, social_set};

/// A small planner, so the debug-built tests stay quick.
fn small() -> PlannerConfig {
    common::small(30)
}

#[test]
fn its_model_of_the_drivers_keeps_their_recurrent_states() {
    let (mix, model) = learned_social_set("a2c_u-1_3", &checkpoints(), Sampling::Greedy).unwrap();
    let (_, mut real) = social_set("a2c_u-1_3", &checkpoints(), 4).unwrap();
    let cfg = ScenarioConfig {
        social: mix,
        ..ScenarioConfig::default()
    };
    let mut planner = CausalPlanner::new(small(), Some(model)).unwrap();
    let mut w = World::new(cfg, derive_seed(3, 0)).unwrap();
    let (mut ego, mut acts) = ([0u8], vec![0u8; MAX_SOCIAL]);
    let mut compared = 0;
    for _ in 0..25 {
        planner.act(std::slice::from_ref(&w), &mut ego).unwrap();
        real.act(std::slice::from_ref(&w), &mut acts).unwrap();
        for slot in 1..=MAX_SOCIAL {
            if let (Some(a), Some(b)) = (real.probs(0, slot), planner.model().unwrap().probs(0, slot)) {
                assert_eq!(a, b, "slot {slot} at step {}", w.step_count());
                compared += 1;
            }
        }
        if w.step(ego[0], &acts).unwrap().outcome.is_some() {
            break;
        }
    }
    assert!(compared > 25, "only {compared} cars compared");
}

/// A world of the `meta` set's traffic, and the planner's model of its drivers.
fn meta_world() -> (World, LearnedSocial) {
    let (mix, model) = learned_social_set("meta", &checkpoints(), Sampling::Greedy).unwrap();
    let cfg = ScenarioConfig {
        social: mix,
        ..ScenarioConfig::default()
    };
    (World::new(cfg, derive_seed(8, 1)).unwrap(), model)
}

/// The small planner scoring its best two plans again on three fresh futures.
fn verifying() -> PlannerConfig {
    PlannerConfig {
        verify_plans: 2,
        verify_futures: 3,
        ..small()
    }
}

#[test]
fn its_decisions_do_not_depend_on_the_future_draws() {
    let (a, model) = meta_world();
    // The same present, other future draws of the world.
    let mut b = a.clone();
    b.reseed_future(12345);
    // With one round of futures and with the second round too.
    for cfg in [small(), verifying()] {
        let mut pa = CausalPlanner::new(cfg.clone(), Some(model.clone())).unwrap();
        let mut pb = CausalPlanner::new(cfg, Some(model.clone())).unwrap();
        let (mut x, mut y) = ([0u8], [0u8]);
        pa.act(std::slice::from_ref(&a), &mut x).unwrap();
        pb.act(std::slice::from_ref(&b), &mut y).unwrap();
        assert_eq!(x, y);
        assert_eq!(pa.last_scores(0), pb.last_scores(0));
        assert_eq!(pa.plans().len(), pa.last_scores(0).unwrap().len());
    }
}

#[test]
fn it_scores_its_best_plans_again_on_fresh_futures() {
    let (w, model) = meta_world();
    let mut once = CausalPlanner::new(small(), Some(model.clone())).unwrap();
    let mut twice = CausalPlanner::new(verifying(), Some(model)).unwrap();
    let (mut x, mut y) = ([0u8], [0u8]);
    once.act(std::slice::from_ref(&w), &mut x).unwrap();
    twice.act(std::slice::from_ref(&w), &mut y).unwrap();
    // The first round is the same; only the two best plans' means are
    // recomputed, over 2 + 3 futures, at the cost of 2 × 3 more copies.
    let (a, b) = (once.last_scores(0).unwrap(), twice.last_scores(0).unwrap());
    let mut order: Vec<usize> = (0..a.len()).collect();
    order.sort_by(|&i, &j| a[j].total_cmp(&a[i]).then(i.cmp(&j)));
    for (p, (sa, sb)) in a.iter().zip(b).enumerate() {
        if !order[..2].contains(&p) {
            assert_eq!(sa, sb, "plan {p} was not among the best two");
        }
    }
    let (steps_once, steps_twice) = (once.work().1, twice.work().1);
    assert!(
        steps_twice > steps_once,
        "{steps_twice} copy-steps against {steps_once}"
    );
    assert!(steps_twice - steps_once <= 6 * 30, "{steps_twice} against {steps_once}");
    // It drives one of the plans it scored again (and the same for the same
    // present: `its_decisions_do_not_depend_on_the_future_draws`).
    let driven = twice
        .plans()
        .iter()
        .position(|p| Some(p) == twice.current_plan(0))
        .unwrap();
    assert!(order[..2].contains(&driven));
}

#[test]
fn it_drives_through_an_empty_road() {
    let cfg = ScenarioConfig {
        traffic: false,
        ..ScenarioConfig::default()
    };
    let mut planner = CausalPlanner::new(small(), None).unwrap();
    let mut w = World::new(cfg, 5).unwrap();
    let mut a = [0u8];
    let end = loop {
        planner.act(std::slice::from_ref(&w), &mut a).unwrap();
        if let Some(o) = w.step(a[0], &[0; MAX_SOCIAL]).unwrap().outcome {
            break o;
        }
    };
    assert_eq!(end, Outcome::Success);
    assert!(w.step_count() < 80, "took {} steps", w.step_count());
    assert_eq!(planner.current_plan(0).unwrap().describe(), "go");
}

#[test]
fn bad_settings_are_refused() {
    for cfg in [
        PlannerConfig { futures: 0, ..small() },
        PlannerConfig { horizon: 0, ..small() },
        PlannerConfig {
            replan_every: 0,
            ..small()
        },
        PlannerConfig {
            collision_cost: f64::NAN,
            ..small()
        },
    ] {
        let e = CausalPlanner::new(cfg, None).err().unwrap().to_string();
        assert!(e.contains("planner settings"), "{e}");
    }
}

#[test]
fn oracle_writes_every_episodes_ending_where_asked() {
    let dir = tempfile::tempdir().unwrap();
    let episodes = dir.path().join("episodes");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tjunction-policies"))
        .args([
            "oracle",
            "--causal",
            "--socials",
            "idm",
            "--episodes",
            "3",
            "--jobs",
            "1",
        ])
        .args(["--futures", "1", "--horizon", "10"])
        .arg("--checkpoints")
        .arg(checkpoints())
        .arg("--reports")
        .arg(dir.path().join("reports"))
        .arg("--episodes-dir")
        .arg(&episodes)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(episodes.join("causal_idm_episodes.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("episode,seed,outcome,"), "{}", lines[0]);
    assert_eq!(lines.len(), 4, "{csv}");
    // Episode k is the evaluation's episode k, in order.
    for (k, line) in lines[1..].iter().enumerate() {
        let mut f = line.split(',');
        assert_eq!(f.next(), Some(k.to_string().as_str()), "{line}");
        let seed: u64 = f.next().unwrap().parse().unwrap();
        assert_eq!(
            seed,
            derive_seed(tjunction_policies::eval::episodes::EVAL_SEED_BASE, k as u64)
        );
    }
    // And their outcomes are the rates of `oracle.csv`.
    let successes = lines[1..].iter().filter(|l| l.contains(",success,")).count();
    let rates = std::fs::read_to_string(dir.path().join("reports/oracle.csv")).unwrap();
    let row = rates.lines().find(|l| l.starts_with("causal,idm,")).unwrap();
    let p: f64 = row.split(',').nth(3).unwrap().parse().unwrap();
    assert!(
        (p - successes as f64 / 3.0).abs() < 1e-3,
        "{row} against {successes} of 3"
    );
}
