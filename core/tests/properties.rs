//! Property tests over seeds, scenario mixes and random actions: the state
//! stays finite and on its lanes, observations hold no NaN, and every mask
//! matches the vehicles present.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use proptest::prelude::*;
use tjunction_core::env::BatchEnv;
use tjunction_core::obs::{
    EGO_MASK_OFFSET, EGO_OBS_DIM, HIST_MASK_OFFSET, HIST_OBS_DIM, SOCIAL_MASK_OFFSET, SOCIAL_OBS_DIM, history, social,
};
use tjunction_core::sim::{BetaDist, Lane, MAX_SOCIAL, N_SLOTS, ScenarioConfig, SocialMix};

fn config(con_prob: f64, learned_prob: f64) -> ScenarioConfig {
    ScenarioConfig {
        con_prob,
        social: SocialMix {
            learned_prob,
            beta: BetaDist::Uniform { lo: -3.0, hi: 3.0 },
        },
        ..ScenarioConfig::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn state_and_observations_stay_sane(
        seed in any::<u64>(),
        con_prob in 0.0..=1.0f64,
        learned_prob in prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0f64],
        actions in proptest::collection::vec(0u8..3, 150..400),
        social_actions in proptest::collection::vec(0u8..3, MAX_SOCIAL * 2),
    ) {
        let n = 2;
        let mut env = BatchEnv::new(config(con_prob, learned_prob), n, seed).unwrap();
        let mut ego_obs = vec![0f32; n * EGO_OBS_DIM];
        let mut soc_obs = vec![0f32; n * MAX_SOCIAL * SOCIAL_OBS_DIM];
        let mut hist = vec![0f32; n * MAX_SOCIAL * HIST_OBS_DIM];
        let mut infer = vec![0f32; n * MAX_SOCIAL];
        for (t, a) in actions.iter().enumerate() {
            let ego_actions = [*a, ((*a as usize + t) % 3) as u8];
            env.step(&ego_actions, &social_actions).unwrap();
            env.write_ego_obs(&mut ego_obs).unwrap();
            env.write_social_obs(&mut soc_obs).unwrap();
            env.write_history(&mut hist, &mut infer).unwrap();
            prop_assert!(ego_obs.iter().chain(&soc_obs).chain(&hist).all(|v| v.is_finite()));
            prop_assert!(env.reward.iter().all(|r| r.is_finite()));
            for (e, w) in env.worlds().iter().enumerate() {
                for i in 0..N_SLOTS {
                    if !w.is_present(i) {
                        continue;
                    }
                    let p = w.position(i);
                    let v = w.velocity(i);
                    prop_assert!(p.is_finite() && v.is_finite() && w.heading(i).is_finite());
                    if i > 0 {
                        let lane = Lane::of_y(p.y);
                        prop_assert!((p.y - lane.center_y()).abs() < 1e-9, "car {} off its lane centre: {}", i, p);
                        prop_assert!(p.x.abs() <= 21.0, "car {} outside the window: {}", i, p);
                        prop_assert!(v.x * lane.dir() >= -1e-9, "car {} reversing: {}", i, v);
                        prop_assert_eq!(lane == Lane::Lower, i <= MAX_SOCIAL / 2, "slot {} in the wrong lane", i);
                    }
                }
                // Ego mask: one entry per social slot.
                let row = &ego_obs[e * EGO_OBS_DIM..(e + 1) * EGO_OBS_DIM];
                for j in 1..N_SLOTS {
                    prop_assert_eq!(row[EGO_MASK_OFFSET + j - 1] == 1.0, w.is_present(j));
                }
                for k in 0..MAX_SOCIAL {
                    let slot = k + 1;
                    let base = (e * MAX_SOCIAL + k) * SOCIAL_OBS_DIM;
                    let srow = &soc_obs[base..base + SOCIAL_OBS_DIM];
                    for j in 0..N_SLOTS {
                        let expect = w.is_present(slot) && j != slot && w.is_present(j);
                        prop_assert_eq!(srow[SOCIAL_MASK_OFFSET + j] == 1.0, expect);
                    }
                    let hbase = (e * MAX_SOCIAL + k) * HIST_OBS_DIM;
                    let hrow = &hist[hbase..hbase + HIST_OBS_DIM];
                    let valid = hrow[HIST_MASK_OFFSET..].iter().filter(|m| **m == 1.0).count();
                    let expected = if w.is_present(slot) { w.history().len(slot) } else { 0 };
                    prop_assert_eq!(valid, expected);
                    prop_assert!(!w.is_present(slot) || valid >= 1);
                    prop_assert_eq!(infer[e * MAX_SOCIAL + k] == 1.0, history::infer_mask(w, slot));
                    // The single-row writers agree with the batched ones.
                    let mut one = vec![0f32; SOCIAL_OBS_DIM];
                    social::write_social_obs(w, slot, &mut one).unwrap();
                    prop_assert_eq!(&one[..], srow);
                }
            }
        }
    }
}
