//! The runner's tests: stepping by accumulated time and by a clock,
//! episodes counted and restarted, β locks, and compare mode's worlds kept
//! alike until their egos differ.

use super::*;

fn runner() -> Runner {
    Runner::new(
        3,
        EgoChoice::Constant(0),
        SocialChoice::idm(),
        BetaDist::Fixed(0.0),
        &Catalogue::default(),
    )
    .unwrap()
}

#[test]
fn step_for_steps_until_its_clock_runs_out_across_episodes() {
    let mut r = runner();
    // A clock that moves 1/8 s (exact in binary) each time it is read:
    // 0 at the start, then once per loop, so 150 s are 1199 loops: more
    // than two episodes of a standing ego (500 steps each), each reset
    // with the next seed, and the two resets are not steps.
    let t = std::cell::Cell::new(-0.125);
    let now = || {
        t.set(t.get() + 0.125);
        t.get()
    };
    let seed = r.seed();
    let before = r.total_steps();
    let (steps, seconds) = r.step_for(150.0, &now);
    assert_eq!(steps, 1197);
    assert_eq!(seconds, 150.0, "the time of the read that ended it");
    assert_eq!(r.total_steps() - before, steps, "the count is the steps made");
    assert_eq!(
        r.seed(),
        seed + 2,
        "two finished episodes, each reset with the next seed"
    );
    assert_eq!(r.errors().count(), 0);
}

#[test]
fn steps_follow_accumulated_time_not_frames() {
    let mut r = runner();
    assert_eq!(r.advance(1.0 / 60.0), 0, "paused");
    r.playing = true;
    let mut steps = 0;
    for _ in 0..60 {
        steps += r.advance(1.0 / 60.0);
    }
    assert_eq!(steps, 10, "one second of real time at 1x is 10 steps");
    r.speed = 64.0;
    assert_eq!(r.advance(MAX_FRAME_DT), MAX_STEPS_PER_FRAME, "capped");
    assert_eq!(r.world().step_count() as usize, 10 + MAX_STEPS_PER_FRAME);
}

#[test]
fn episodes_are_counted_and_restarted() {
    let mut r = runner();
    r.set_ego(EgoChoice::Constant(2), &Catalogue::default());
    r.playing = true;
    r.speed = 64.0;
    for _ in 0..200 {
        r.advance(MAX_FRAME_DT);
        if r.stats().total() > 0 {
            break;
        }
    }
    assert_eq!(r.stats().total(), 1);
    assert!(r.world().is_done());
    r.advance(MAX_FRAME_DT);
    assert_eq!(r.seed(), 4, "restarted with the next seed");
    assert_eq!(r.world().step_count(), 0);
}

#[test]
fn beta_dist_change_spares_locked_cars() {
    let mut r = Runner::new(
        5,
        EgoChoice::Constant(0),
        "random".parse().unwrap(),
        BetaDist::Fixed(0.0),
        &Catalogue::default(),
    )
    .unwrap();
    let cars: Vec<usize> = (1..N_SLOTS).filter(|s| r.world().is_present(*s)).collect();
    assert!(cars.len() >= 2);
    r.set_locked(cars[0], true);
    r.set_beta_dist(BetaDist::Fixed(2.0));
    assert_eq!(r.world().beta(cars[0]), 0.0);
    assert_eq!(r.world().beta(cars[1]), 2.0);
    for _ in 0..100 {
        r.step_once();
    }
    for s in 1..N_SLOTS {
        if r.world().is_present(s) && !r.is_locked(s) {
            assert_eq!(r.world().beta(s), 2.0, "slot {s}");
        }
    }
}

/// The social cars of `w` (slot, position, velocity, β, driver), bit for bit.
fn traffic(w: &World) -> Vec<(usize, [u64; 5], bool)> {
    (1..N_SLOTS)
        .filter(|s| w.is_present(*s))
        .map(|s| {
            let (p, v) = (w.position(s), w.velocity(s));
            let bits = [p.x, p.y, v.x, v.y, w.beta(s)].map(f64::to_bits);
            (s, bits, w.driver(s) == Driver::External)
        })
        .collect()
}

fn compare(egos: [EgoChoice; 2], social: &str) -> Runner {
    Runner::with_egos(
        8,
        egos.to_vec(),
        social.parse().unwrap(),
        BetaDist::Uniform { lo: -1.0, hi: 3.0 },
        &Catalogue::default(),
    )
    .unwrap()
}

#[test]
fn compare_worlds_share_seed_traffic_and_beta() {
    // Two egos that wait: nothing differs, so the traffic (random
    // drivers, one copy per world from the same seed) stays the same.
    let mut r = compare([EgoChoice::Constant(0), EgoChoice::Constant(0)], "random@0.5");
    assert!(r.is_compare());
    for _ in 0..80 {
        assert!(r.step_once());
        assert_eq!(traffic(&r.worlds()[0]), traffic(&r.worlds()[1]));
    }
    assert_eq!(r.total_steps(), 80);
    let car = (1..N_SLOTS).find(|s| r.world().is_present(*s)).unwrap();
    r.set_beta(car, -2.5).unwrap();
    assert!(
        r.worlds().iter().all(|w| w.beta(car) == -2.5),
        "the same car in both worlds"
    );
    r.set_beta_dist(BetaDist::Fixed(1.5));
    assert_eq!(traffic(&r.worlds()[0]), traffic(&r.worlds()[1]));
    assert!(r.set_beta(0, 1.0).is_err() || !r.is_present_anywhere(0));
}

#[test]
fn compare_worlds_restart_together_and_count_per_ego() {
    // A waiting ego (a timeout) beside one that drives on at 3 m/s.
    let mut r = compare([EgoChoice::Constant(0), EgoChoice::Constant(2)], "idm");
    let first: Vec<_> = r.worlds().iter().map(traffic).collect();
    assert_eq!(first[0], first[1], "same seed, same cars");
    r.playing = true;
    r.speed = MAX_SPEED;
    let mut fast_done_at = None;
    for _ in 0..2000 {
        r.advance(MAX_FRAME_DT);
        if fast_done_at.is_none() && r.worlds()[1].is_done() {
            fast_done_at = Some(r.worlds()[1].step_count());
            assert!(!r.worlds()[0].is_done(), "the waiting ego is still on its way");
        }
        if r.seed() != 8 {
            break;
        }
    }
    assert!(fast_done_at.is_some());
    assert_eq!(r.seed(), 9, "both restarted with the next seed");
    assert!(r.worlds().iter().all(|w| w.step_count() == 0));
    assert_eq!(r.seats()[0].stats().total(), 1);
    assert_eq!(r.seats()[1].stats().total(), 1);
    assert_eq!(r.seats()[0].stats().timeout, 1);
    assert_eq!(r.seats()[1].stats().timeout, 0);
}

#[test]
fn a_frame_budget_cuts_the_steps_and_drops_the_rest() {
    let mut r = runner();
    r.playing = true;
    r.speed = MAX_SPEED;
    let mut calls = 0;
    let n = r.advance_within(MAX_FRAME_DT, &mut || {
        calls += 1;
        calls > 3
    });
    assert_eq!(n, 4, "stops once the budget is spent");
    assert!(r.advance(0.0) <= 1, "the rest (all but a step) was dropped");
}
