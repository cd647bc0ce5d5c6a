//! The per-episode social mix of the robust ego's training (`method.md` §6
//! step 6): with `social_episode_prob` = ½ every episode's cars are either
//! all learned or all IDM, in about half the episodes each.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use tjunction_core::env::BatchEnv;
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{BetaDist, Driver, MAX_SOCIAL, ScenarioConfig, SocialMix, World};

fn mixed(p: f64) -> ScenarioConfig {
    ScenarioConfig {
        social: SocialMix {
            learned_prob: 1.0,
            beta: BetaDist::Uniform { lo: -1.0, hi: 3.0 },
        },
        social_episode_prob: p,
        ..ScenarioConfig::default()
    }
}

/// Counts (learned, idm) cars seen over `steps` steps of an episode.
fn drivers(w: &mut World, steps: u32) -> (usize, usize) {
    let (mut learned, mut idm) = (0, 0);
    let acts = [0u8; MAX_SOCIAL];
    for _ in 0..steps {
        for slot in 1..=MAX_SOCIAL {
            if w.is_present(slot) {
                match w.driver(slot) {
                    Driver::External => learned += 1,
                    Driver::Idm => idm += 1,
                }
            }
        }
        if w.is_done() {
            break;
        }
        w.step(0, &acts).unwrap();
    }
    (learned, idm)
}

#[test]
fn episodes_are_all_learned_or_all_idm_in_the_given_share() {
    let n = 400;
    let mut w = World::new(mixed(0.5), 0).unwrap();
    let mut learned_episodes = 0;
    for k in 0..n {
        w.reset(derive_seed(7, k));
        let (l, i) = drivers(&mut w, 60);
        assert!(l + i > 0, "episode {k} has no cars");
        assert!(l == 0 || i == 0, "episode {k} mixes {l} learned and {i} IDM car-steps");
        assert_eq!(l > 0, w.episode_uses_social_mix(), "episode {k}");
        learned_episodes += usize::from(l > 0);
    }
    let share = learned_episodes as f64 / n as f64;
    // Binomial(400, ½): 4.5 standard deviations is ±0.1125.
    assert!((share - 0.5).abs() < 0.11, "learned share {share}");
}

#[test]
fn the_extreme_shares_are_all_or_nothing() {
    for (p, want_learned) in [(0.0, false), (1.0, true)] {
        let mut w = World::new(mixed(p), 3).unwrap();
        for k in 0..20 {
            w.reset(derive_seed(11, k));
            let (l, i) = drivers(&mut w, 30);
            assert_eq!((l > 0, i > 0), (want_learned, !want_learned), "p {p} episode {k}");
        }
    }
}

#[test]
fn a_share_outside_zero_one_is_refused() {
    for p in [-0.1, 1.5, f64::NAN] {
        let err = World::new(mixed(p), 0).expect_err("invalid share accepted");
        assert!(err.to_string().contains("social_episode_prob"), "{err}");
    }
}

fn guide_betas(shared: f64) -> ScenarioConfig {
    ScenarioConfig {
        social: SocialMix {
            learned_prob: 1.0,
            beta: BetaDist::guide_set(),
        },
        shared_beta_prob: shared,
        ..ScenarioConfig::default()
    }
}

/// The distinct β of the learned cars seen over `steps` steps, and how many car-steps had each.
fn betas(w: &mut World, steps: u32) -> Vec<(f64, usize)> {
    let mut seen: Vec<(f64, usize)> = Vec::new();
    let acts = [0u8; MAX_SOCIAL];
    for _ in 0..steps {
        for slot in 1..=MAX_SOCIAL {
            if w.is_present(slot) && w.driver(slot) == Driver::External {
                let b = w.beta(slot);
                match seen.iter_mut().find(|(x, _)| *x == b) {
                    Some((_, n)) => *n += 1,
                    None => seen.push((b, 1)),
                }
            }
        }
        if w.is_done() {
            break;
        }
        w.step(0, &acts).unwrap();
    }
    seen
}

#[test]
fn a_shared_beta_episode_gives_every_learned_car_one_beta_in_the_given_share() {
    let n = 400;
    let mut w = World::new(guide_betas(0.5), 0).unwrap();
    let (mut shared, mut counts, mut mixed) = (0, [0usize; 5], 0);
    for k in 0..n {
        w.reset(derive_seed(11, k));
        let seen = betas(&mut w, 60);
        assert!(!seen.is_empty(), "episode {k} has no learned cars");
        match w.episode_beta() {
            Some(b) => {
                shared += 1;
                assert_eq!(seen.len(), 1, "episode {k} shares β {b} but its cars have {seen:?}");
                assert_eq!(seen[0].0, b, "episode {k}");
                counts[(b + 1.0) as usize] += 1;
            }
            None => mixed += usize::from(seen.len() > 1),
        }
    }
    let share = shared as f64 / n as f64;
    assert!((share - 0.5).abs() < 0.11, "shared share {share}");
    // Every car draws its own β in the other episodes: with several cars and five values, most mix.
    assert!(
        mixed as f64 > 0.8 * (n - shared) as f64,
        "{mixed} of {} own-β episodes mix",
        n - shared
    );
    // Each of the five guide values is drawn for some shared episode (≈ 40 each).
    assert!(counts.iter().all(|&c| c >= 15), "shared β counts {counts:?}");
}

#[test]
fn no_shared_beta_is_drawn_at_zero_and_every_episode_shares_one_at_one() {
    let mut none = World::new(guide_betas(0.0), 0).unwrap();
    let mut all = World::new(guide_betas(1.0), 0).unwrap();
    for k in 0..50 {
        none.reset(derive_seed(13, k));
        assert_eq!(none.episode_beta(), None, "episode {k}");
        all.reset(derive_seed(13, k));
        let b = all.episode_beta();
        assert!(b.is_some(), "episode {k}");
        assert!(betas(&mut all, 60).iter().all(|(x, _)| Some(*x) == b), "episode {k}");
    }
    let mut bad = guide_betas(1.5);
    assert!(World::new(bad.clone(), 0).is_err(), "a share above 1 is refused");
    bad.shared_beta_prob = f64::NAN;
    assert!(World::new(bad, 0).is_err(), "NaN is refused");
}

fn blind(p: f64, episode_prob: f64) -> ScenarioConfig {
    ScenarioConfig {
        blind_prob: p,
        ..mixed(episode_prob)
    }
}

/// Counts (blind, seeing) learned car-steps and the IDM car-steps that were
/// blind over `steps` steps, checking that each blind car's observation has
/// no ego and each seeing car's has one.
fn blindness(w: &mut World, steps: u32) -> (usize, usize, usize) {
    use tjunction_core::obs::{SOCIAL_MASK_OFFSET, SOCIAL_OBS_DIM, social::write_social_obs};
    use tjunction_core::sim::EGO;
    let (mut blind, mut seeing, mut idm_blind) = (0, 0, 0);
    let acts = [0u8; MAX_SOCIAL];
    let mut row = [0f32; SOCIAL_OBS_DIM];
    for _ in 0..steps {
        for slot in 1..=MAX_SOCIAL {
            if !w.is_present(slot) {
                continue;
            }
            write_social_obs(w, slot, &mut row).unwrap();
            let sees = row[SOCIAL_MASK_OFFSET + EGO] == 1.0;
            assert_eq!(sees, !w.ignores_ego(slot), "slot {slot}");
            match (w.driver(slot), w.ignores_ego(slot)) {
                (Driver::External, true) => blind += 1,
                (Driver::External, false) => seeing += 1,
                (Driver::Idm, b) => idm_blind += usize::from(b),
            }
        }
        if w.is_done() {
            break;
        }
        w.step(0, &acts).unwrap();
    }
    (blind, seeing, idm_blind)
}

#[test]
fn learned_cars_ignore_the_ego_in_the_given_share_and_idm_cars_never() {
    let mut w = World::new(blind(0.3, 0.5), 0).unwrap();
    let (mut b, mut s, mut idm) = (0, 0, 0);
    for k in 0..200 {
        w.reset(derive_seed(17, k));
        let (bk, sk, ik) = blindness(&mut w, 80);
        (b, s, idm) = (b + bk, s + sk, idm + ik);
    }
    assert_eq!(idm, 0, "an IDM car was drawn blind");
    // Car-steps, not cars, so the share is noisier than a binomial of the steps.
    let share = b as f64 / (b + s) as f64;
    assert!(
        (share - 0.3).abs() < 0.08,
        "blind share {share} of {} learned car-steps",
        b + s
    );
}

#[test]
fn no_car_ignores_the_ego_at_zero_and_every_learned_car_at_one() {
    let mut with = World::new(blind(0.0, 0.5), 0).unwrap();
    let mut one = World::new(blind(1.0, 0.5), 0).unwrap();
    for k in 0..30 {
        with.reset(derive_seed(19, k));
        let (b, _, _) = blindness(&mut with, 60);
        assert_eq!(b, 0, "episode {k}");
        one.reset(derive_seed(19, k));
        let (_, s, _) = blindness(&mut one, 60);
        assert_eq!(s, 0, "episode {k}: at 1 every learned car ignores the ego");
    }
    let err = World::new(blind(1.5, 0.5), 0).expect_err("a probability above 1 is accepted");
    assert!(err.to_string().contains("blind_prob"), "{err}");
}

#[test]
fn a_moved_beta_range_reaches_the_cars_spawned_after_it_and_keeps_the_stream() {
    // The batch's worlds draw β from [-1, 3]; moved to [-3, -2], every car
    // of the episodes that follow has a β in it.
    let mut env = BatchEnv::new(mixed(1.0), 4, 5).unwrap();
    let (ego, social) = ([0u8; 4], [0u8; 4 * MAX_SOCIAL]);
    env.set_beta_dist(&BetaDist::Uniform { lo: -3.0, hi: -2.0 }).unwrap();
    for e in 0..4 {
        let w = env.world_mut(e).unwrap();
        w.reset(derive_seed(13, e as u64));
    }
    let mut seen = 0;
    for _ in 0..80 {
        for w in env.worlds() {
            for slot in 1..=MAX_SOCIAL {
                if w.is_present(slot) && w.driver(slot) == Driver::External {
                    let b = w.beta(slot);
                    assert!((-3.0..=-2.0).contains(&b), "β {b} outside the moved range");
                    seen += 1;
                }
            }
        }
        env.step(&ego, &social).unwrap();
    }
    assert!(seen > 0, "no learned car seen");
    // A uniform range takes one draw per car whatever its width: the same
    // episode under two ranges spawns the same cars at the same steps.
    let spawns = |lo: f64, hi: f64| {
        let mut w = World::new(mixed(1.0), 21).unwrap();
        w.set_beta_dist(BetaDist::Uniform { lo, hi }).unwrap();
        w.reset(21);
        let mut at = Vec::new();
        for t in 0..120 {
            for slot in 1..=MAX_SOCIAL {
                if w.is_present(slot) {
                    at.push((t, slot, format!("{:?} {:?}", w.trait_of(slot), w.position(slot))));
                }
            }
            if w.is_done() {
                break;
            }
            w.step(0, &[0u8; MAX_SOCIAL]).unwrap();
        }
        at
    };
    assert_eq!(spawns(-1.0, 3.0), spawns(-3.0, 0.0));
    // A bad range is refused and changes nothing.
    let err = env.set_beta_dist(&BetaDist::Uniform { lo: 1.0, hi: -1.0 }).unwrap_err();
    assert!(err.to_string().contains("social.beta"), "{err}");
    assert!(
        env.worlds()
            .iter()
            .all(|w| w.config().social.beta == BetaDist::Uniform { lo: -3.0, hi: -2.0 })
    );
    assert!(env.set_beta_dist(&BetaDist::Fixed(f64::NAN)).is_err());
}
