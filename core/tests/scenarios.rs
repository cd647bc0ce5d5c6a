//! Scripted scenarios that pin the dynamics of the simulator.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use tjunction_core::rng::derive_seed;
use tjunction_core::sim::ego_path::{START_S, goal_s};
use tjunction_core::sim::{
    AgentEvent, BetaDist, Driver, EGO, Lane, MAX_SOCIAL, N_SLOTS, Outcome, ScenarioConfig, SocialMix, Trait, World,
};

const WAIT: u8 = 0;
const FAST: u8 = 2;
const NO_SOCIAL: [u8; MAX_SOCIAL] = [0; MAX_SOCIAL];

fn run(world: &mut World, ego_action: u8) -> Outcome {
    loop {
        let out = world.step(ego_action, &NO_SOCIAL).unwrap();
        if let Some(o) = out.outcome {
            return o;
        }
    }
}

#[test]
fn waiting_ego_never_collides_and_times_out() {
    let mut world = World::new(ScenarioConfig::default(), 0).unwrap();
    for k in 0..40 {
        world.reset(derive_seed(11, k));
        assert_eq!(run(&mut world, WAIT), Outcome::Timeout, "seed index {k}");
        assert_eq!(world.step_count(), 500);
        assert!(world.social_count() > 0);
    }
}

#[test]
fn fast_ego_collides_in_dense_aggressive_traffic() {
    let cfg = ScenarioConfig {
        con_prob: 0.0,
        reset_con_prob: 0.0,
        ..ScenarioConfig::default()
    };
    let mut world = World::new(cfg, 0).unwrap();
    let n = 60;
    let mut collisions = 0;
    for k in 0..n {
        world.reset(derive_seed(12, k));
        if run(&mut world, FAST).is_failure() {
            collisions += 1;
        }
    }
    assert!(collisions * 10 >= n * 7, "only {collisions}/{n} collided");
}

/// Steps to the goal on a clear road, from the controller in closed form:
/// a = 3 (saturated) while 2(3 − v) ≥ 3, then v_{k+1} = v_k + 0.2(3 − v_k),
/// so 3 − v_k shrinks by 0.8 per step; position by the trapezoid rule.
fn expected_steps_to_goal() -> u32 {
    let dt = 0.1;
    let mut v_prev: f64 = 0.0;
    let mut s = START_S;
    let mut k = 0u32;
    // The saturated phase: while 2(3 − v) ≥ 3, i.e. v ≤ 1.5, v grows by 0.3.
    let saturated_steps = (1.5_f64 / 0.3).round() as u32 + 1; // v = 0.3 k for k ≤ 6
    loop {
        k += 1;
        let v = if k <= saturated_steps {
            0.3 * k as f64
        } else {
            3.0 - (3.0 - 0.3 * saturated_steps as f64) * 0.8_f64.powi((k - saturated_steps) as i32)
        };
        s += 0.5 * (v_prev + v) * dt;
        v_prev = v;
        if s > goal_s() {
            return k;
        }
    }
}

#[test]
fn clear_road_reaches_goal_in_expected_steps() {
    let expected = expected_steps_to_goal();
    // 16.4 m of path at up to 3 m/s: a little over 5.5 s plus the ramp-up.
    assert!((55..=75).contains(&expected), "{expected}");
    let mut world = World::new(ScenarioConfig::clear_road(), 5).unwrap();
    assert_eq!(world.social_count(), 0);
    assert_eq!(run(&mut world, FAST), Outcome::Success);
    assert_eq!(world.step_count(), expected);
    let p = world.position(EGO);
    assert!(p.x > 8.0 && (p.y - 6.0).abs() < 1e-9, "{p}");
}

#[test]
fn idm_followers_never_collide_with_each_other() {
    for (con_prob, ego) in [(0.75, WAIT), (0.0, WAIT), (1.0, WAIT), (0.75, 1), (0.4, FAST)] {
        let cfg = ScenarioConfig {
            con_prob,
            ..ScenarioConfig::default()
        };
        let mut world = World::new(cfg, 0).unwrap();
        for k in 0..20 {
            world.reset(derive_seed(13, k));
            loop {
                let out = world.step(ego, &NO_SOCIAL).unwrap().clone();
                let ego_hit = out.event[EGO] == AgentEvent::Failed;
                for i in 1..N_SLOTS {
                    assert!(
                        ego_hit || out.event[i] != AgentEvent::Failed,
                        "social collision: con_prob {con_prob}, ego {ego}, seed index {k}, step {}",
                        world.step_count()
                    );
                }
                if out.episode_done {
                    break;
                }
            }
        }
    }
}

/// The ego stands still in the upper lane, 11 m ahead of a car at 3 m/s.
fn car_behind_ego(tr: Trait) -> (World, usize) {
    let mut world = World::new(ScenarioConfig::clear_road(), 0).unwrap();
    // s = 3π: the end of the turn, (6, 6), heading east, inside the upper lane.
    world.place_ego(goal_s() - 2.0, 0.0).unwrap();
    let slot = world
        .place_social(Lane::Upper, -5.0, 3.0, tr, Driver::Idm, 0.0)
        .unwrap();
    (world, slot)
}

#[test]
fn conservative_car_brakes_for_ego_ahead_and_aggressive_does_not() {
    let (mut cons, c) = car_behind_ego(Trait::Conservative);
    let (mut aggr, a) = car_behind_ego(Trait::Aggressive);
    cons.step(WAIT, &NO_SOCIAL).unwrap();
    aggr.step(WAIT, &NO_SOCIAL).unwrap();
    let vc = cons.velocity(c).x;
    let va = aggr.velocity(a).x;
    assert!(vc < 2.5, "conservative car should brake hard, speed {vc}");
    assert!((va - 3.0).abs() < 1e-9, "aggressive car should keep 3 m/s, speed {va}");
    // And keeping on, the aggressive car runs into the waiting ego.
    let mut outcome = None;
    for _ in 0..60 {
        outcome = aggr.step(WAIT, &NO_SOCIAL).unwrap().outcome;
        if outcome.is_some() {
            break;
        }
    }
    assert_eq!(outcome, Some(Outcome::Collision));
    // While the conservative one stops behind it.
    for _ in 0..60 {
        assert!(cons.step(WAIT, &NO_SOCIAL).unwrap().outcome.is_none());
    }
    assert!(cons.velocity(c).x.abs() < 0.05);
    assert!(cons.position(EGO).x - cons.position(c).x > 5.0);
}

#[test]
fn ego_waiting_at_the_stub_does_not_trigger_yielding() {
    // A conservative car passing the waiting ego keeps its speed (scenario.md §5.5).
    let mut world = World::new(ScenarioConfig::clear_road(), 0).unwrap();
    let slot = world
        .place_social(Lane::Lower, 10.0, 2.4, Trait::Conservative, Driver::Idm, 0.0)
        .unwrap();
    for _ in 0..30 {
        world.step(WAIT, &NO_SOCIAL).unwrap();
        assert!((world.velocity(slot).x + 2.4).abs() < 1e-9);
    }
}

fn lane_cars(world: &World, lane: Lane) -> Vec<usize> {
    (1..N_SLOTS)
        .filter(|&i| world.is_present(i) && Lane::of_y(world.position(i).y) == lane)
        .collect()
}

#[test]
fn spawning_keeps_the_gap_ranges() {
    let mut world = World::new(ScenarioConfig::default(), 0).unwrap();
    let mut spawns = 0;
    for k in 0..30 {
        world.reset(derive_seed(14, k));
        // At reset, each car's gap to the car ahead of it is in its own trait's range.
        for lane in Lane::ALL {
            let mut xs: Vec<(f64, Trait)> = lane_cars(&world, lane)
                .into_iter()
                .map(|i| (world.position(i).x * lane.dir(), world.trait_of(i)))
                .collect();
            xs.sort_by(|a, b| b.0.total_cmp(&a.0)); // leader first
            assert!(xs.len() >= 3, "{} cars in {lane:?}", xs.len());
            for w in xs.windows(2) {
                let gap = w[0].0 - w[1].0 - 5.0;
                let (lo, hi) = w[1].1.gap_range();
                assert!(
                    gap >= lo - 1e-9 && gap <= hi + 1e-9,
                    "reset gap {gap} outside {lo}..{hi}"
                );
            }
        }
        for _ in 0..300 {
            let out = world.step(WAIT, &NO_SOCIAL).unwrap().clone();
            for i in 1..N_SLOTS {
                if !out.spawned[i] {
                    continue;
                }
                spawns += 1;
                let lane = Lane::of_y(world.position(i).y);
                assert_eq!(world.position(i).x, lane.entry_x());
                let gap = lane_cars(&world, lane)
                    .into_iter()
                    .filter(|&j| j != i)
                    .map(|j| (world.position(j).x - world.position(i).x).abs() - 5.0)
                    .fold(f64::INFINITY, f64::min);
                let (lo, _) = world.trait_of(i).gap_range();
                // At least the drawn gap, at most the largest gap plus one step of travel.
                assert!(
                    gap > lo && gap < 6.0 + 0.5,
                    "spawn gap {gap}, trait {:?}",
                    world.trait_of(i)
                );
            }
        }
    }
    assert!(spawns > 300, "{spawns}");
}

#[test]
fn spawned_trait_share_follows_con_prob() {
    // con_prob 0.75 gives about 0.376 conservative among the cars placed at
    // reset and spawned (scenario.md §6.4, §13.6 count both).
    let mut world = World::new(ScenarioConfig::default(), 0).unwrap();
    let (mut cons, mut all) = (0u32, 0u32);
    for k in 0..60 {
        world.reset(derive_seed(15, k));
        for i in 1..N_SLOTS {
            if world.is_present(i) {
                all += 1;
                cons += (world.trait_of(i) == Trait::Conservative) as u32;
            }
        }
        for _ in 0..500 {
            let out = world.step(WAIT, &NO_SOCIAL).unwrap().clone();
            for i in 1..N_SLOTS {
                if out.spawned[i] {
                    all += 1;
                    cons += (world.trait_of(i) == Trait::Conservative) as u32;
                }
            }
        }
    }
    let share = cons as f64 / all as f64;
    assert!((share - 0.376).abs() < 0.025, "conservative share {share} of {all}");
}

fn learned_world(beta: f64, seed: u64) -> World {
    let cfg = ScenarioConfig {
        social: SocialMix {
            learned_prob: 1.0,
            beta: BetaDist::Fixed(beta),
        },
        ..ScenarioConfig::default()
    };
    World::new(cfg, seed).unwrap()
}

#[test]
fn social_rewards_change_with_beta_exactly_as_the_formula_says() {
    let mut a = learned_world(0.0, 3);
    let mut b = learned_world(2.0, 3);
    let social = [2u8; MAX_SOCIAL];
    let mut checked = 0;
    for _ in 0..200 {
        let oa = a.step(FAST, &social).unwrap().clone();
        let ob = b.step(FAST, &social).unwrap().clone();
        assert_eq!(oa.base_reward, ob.base_reward, "β must not change the dynamics");
        for i in 1..N_SLOTS {
            if !ob.active[i] {
                continue;
            }
            assert_eq!(oa.reward[i], oa.base_reward[i]);
            assert_eq!(ob.reward[i], ob.base_reward[i] + 2.0 * ob.base_reward[EGO]);
            checked += 1;
        }
        if oa.episode_done {
            break;
        }
    }
    assert!(checked > 100);
    // A β changed mid-episode applies from the next step, to that car only.
    let mut w = learned_world(1.0, 4);
    let slot = (1..N_SLOTS).find(|&i| w.is_present(i)).unwrap();
    w.set_beta(slot, -3.0).unwrap();
    let out = w.step(WAIT, &social).unwrap();
    for i in 1..N_SLOTS {
        if out.active[i] {
            let beta = if i == slot { -3.0 } else { 1.0 };
            assert_eq!(out.reward[i], out.base_reward[i] + beta * out.base_reward[EGO]);
        }
    }
    assert!(w.set_beta(slot, f64::NAN).is_err());
    assert!(w.set_beta(0, 1.0).is_err());
}

#[test]
fn terminal_rewards_and_done_flags() {
    let mut world = World::new(ScenarioConfig::clear_road(), 0).unwrap();
    let out = loop {
        let out = world.step(FAST, &NO_SOCIAL).unwrap().clone();
        if out.episode_done {
            break out;
        }
        assert!(out.reward[EGO] >= 0.0 && out.reward[EGO] <= 0.05 + 1e-12);
    };
    assert_eq!(out.reward[EGO], 3.0);
    assert!(out.done[EGO]);
    assert!(
        world.step(FAST, &NO_SOCIAL).is_err(),
        "stepping a finished episode is refused"
    );

    let (mut aggr, a) = car_behind_ego(Trait::Aggressive);
    aggr.set_external(a, Some(0.5)).unwrap();
    let fast = [2u8; MAX_SOCIAL];
    loop {
        let out = aggr.step(WAIT, &fast).unwrap().clone();
        if out.episode_done {
            assert_eq!(out.outcome, Some(Outcome::Collision));
            assert_eq!(out.base_reward[EGO], -3.0);
            assert_eq!(out.base_reward[a], -3.0);
            assert_eq!(out.reward[a], -3.0 + 0.5 * -3.0);
            assert!(out.done[a] && out.done[EGO]);
            break;
        }
    }
}

#[test]
fn bad_input_gives_errors_not_panics() {
    let mut world = World::new(ScenarioConfig::default(), 0).unwrap();
    assert!(world.step(3, &NO_SOCIAL).is_err());
    assert!(world.step(0, &[0u8; 5]).is_err());
    assert!(
        World::new(
            ScenarioConfig {
                dt: -0.1,
                ..ScenarioConfig::default()
            },
            0
        )
        .is_err()
    );
    let mut learned = learned_world(0.0, 1);
    let mut bad = [0u8; MAX_SOCIAL];
    bad.iter_mut().for_each(|a| *a = 7);
    assert!(learned.step(0, &bad).is_err());
    assert!(learned.step(0, &[1u8; MAX_SOCIAL]).is_ok());
}

/// The brake trap of `ScenarioConfig::deadlock_steps`: the ego stands in the
/// lower lane, curving toward the upper one, with a conservative car at rest
/// just beside its front; the car yields to the ego and the ego's brake holds
/// it, so neither moves again. Off (the default) the episode runs on with the
/// ego frozen; on, it ends as a deadlock after the set number of steps.
#[test]
fn brake_trap_freezes_the_ego_unless_deadlocks_end_it() {
    let trap = |deadlock_steps: u32| {
        let cfg = ScenarioConfig {
            traffic: false,
            deadlock_steps,
            ..ScenarioConfig::default()
        };
        let mut world = World::new(cfg, 3).unwrap();
        world.place_ego(3.16, 0.0).unwrap();
        world
            .place_social(Lane::Lower, 5.2, 0.0, Trait::Conservative, Driver::Idm, 0.0)
            .unwrap();
        world
    };
    let mut off = trap(0);
    for _ in 0..200 {
        let out = off.step(FAST, &NO_SOCIAL).unwrap();
        assert!(out.ego_braked && out.outcome.is_none());
    }
    assert!(off.ego_path_state().v_s.abs() < 1e-9 && (off.ego_path_state().s - 3.16).abs() < 1e-9);

    let mut on = trap(10);
    for k in 1..=10 {
        let out = on.step(FAST, &NO_SOCIAL).unwrap();
        let expected = (k == 10).then_some(Outcome::Deadlock);
        assert_eq!(out.outcome, expected, "step {k}");
        if k == 10 {
            assert_eq!(out.event[EGO], AgentEvent::Failed);
            assert_eq!(out.reward[EGO], ScenarioConfig::default().reward.fail);
        }
    }
    // A car that moves on releases the ego: no deadlock however long it waits.
    let mut passing = trap(10);
    passing.clear_traffic();
    passing
        .place_social(Lane::Lower, 5.2, 3.0, Trait::Aggressive, Driver::Idm, 0.0)
        .unwrap();
    assert_ne!(run(&mut passing, FAST), Outcome::Deadlock);
}

/// [L]'s ego reward carries a time cost on every non-terminal step; the
/// paper's has none, so a waiting ego earns exactly 0 there.
#[test]
fn liu2022_reward_charges_the_waiting_ego() {
    use tjunction_core::sim::RewardConfig;
    for (reward, expected) in [(RewardConfig::default(), 0.0), (RewardConfig::liu2022(), -0.013)] {
        let cfg = ScenarioConfig {
            traffic: false,
            reward,
            ..ScenarioConfig::default()
        };
        let mut world = World::new(cfg, 5).unwrap();
        for _ in 0..20 {
            let out = world.step(WAIT, &NO_SOCIAL).unwrap();
            assert!((out.reward[EGO] - expected).abs() < 1e-12, "{}", out.reward[EGO]);
        }
    }
}

/// \[K\]'s anti-stall term: with it on, a learned car's own reward drops by
/// exactly 0.1 on the steps where it is slower than 1 m/s with 18 m or more
/// free ahead, and nothing else changes (the dynamics ignore rewards).
#[test]
fn the_anti_stall_term_fines_slow_cars_with_an_empty_lane_ahead_and_nothing_else() {
    let cfg = |anti_stall: bool| ScenarioConfig {
        social: SocialMix {
            learned_prob: 1.0,
            beta: BetaDist::Fixed(1.0),
        },
        reward: tjunction_core::sim::RewardConfig {
            anti_stall,
            ..Default::default()
        },
        ..ScenarioConfig::default()
    };
    let (mut on, mut off) = (World::new(cfg(true), 11).unwrap(), World::new(cfg(false), 11).unwrap());
    // Every learned car asks for 0 m/s, the ego waits: the cars slow down
    // and the lane ahead of the leading ones is empty.
    let stop = [0u8; MAX_SOCIAL];
    let (mut fined, mut steps) = (0, 0);
    for _ in 0..120 {
        let a = on.step(WAIT, &stop).unwrap().clone();
        let b = off.step(WAIT, &stop).unwrap().clone();
        for slot in 1..N_SLOTS {
            if !a.active[slot] {
                continue;
            }
            let d = a.base_reward[slot] - b.base_reward[slot];
            assert!(d == 0.0 || (d + 0.1).abs() < 1e-12, "slot {slot}: difference {d}");
            assert_eq!(a.reward[slot] - b.reward[slot], d, "β·r⁰ is the same");
            fined += usize::from(d != 0.0);
        }
        assert_eq!(a.base_reward[EGO], b.base_reward[EGO]);
        steps += 1;
        if a.episode_done {
            break;
        }
    }
    assert!(steps > 60 && fined > 0, "{fined} fines in {steps} steps");
}
