//! Traces the causal planner among IDM cars (or, with `SET=name` in the
//! environment, among a learned set's, whose episodes then differ from the
//! evaluation's: its drivers sample per world): runs the evaluation's episodes
//! `FROM..TO` one world at a time (the planner decides per world, so each
//! plays as in `oracle --causal`), prints each outcome, and for every
//! timed-out episode (or every episode with `all`) the steps around the
//! start of the ego's last stretch under its emergency brake, and the last: the ego's path
//! state, its plan and the plans' scores, and the cars near it.
//!
//! `cargo run --release -p tjunction-policies --example planner_trace -- FROM TO [all | range A B]`
//! (with `HOLD=0` in the environment the planner does not hold short of
//! the lanes: [`PlannerConfig::hold_short`])
//! (`range A B`: the steps A..B of every episode instead; `collisions`:
//! the last 40 steps of every episode that ends in a collision).

use anyhow::{Context, Result};
use tjunction_core::agents::{PlannerConfig, Policy};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{MAX_SOCIAL, Outcome, World};
use tjunction_policies::eval::episodes::EpisodeSet;

fn main() -> Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let from: usize = a.get(1).context("FROM")?.parse()?;
    let to: usize = a.get(2).context("TO")?.parse()?;
    let all = a.get(3).is_some_and(|s| s == "all");
    let collisions = a.get(3).is_some_and(|s| s == "collisions");
    let social_name = std::env::var("SET").unwrap_or_else(|_| "idm".into());
    let dir = std::path::Path::new(tjunction_policies::checkpoint::DEFAULT_DIR);
    let range = match a.get(3).map(String::as_str) {
        Some("range") => Some((
            a.get(4).context("range A B")?.parse::<usize>()?,
            a.get(5).context("range A B")?.parse::<usize>()?,
        )),
        _ => None,
    };
    let set = EpisodeSet::default();
    let mut cfg = set.scenario();
    let mut social = [0u8; MAX_SOCIAL];
    // Built once (it also gives the scenario its set's drivers); each
    // episode plans with a fresh clone.
    let planner_cfg = PlannerConfig {
        hold_short: std::env::var("HOLD").map_or(true, |v| v != "0"),
        ..PlannerConfig::default()
    };
    let fresh = tjunction_policies::eval::ceiling::causal::planner_for(&social_name, dir, planner_cfg, &mut cfg)?;
    let mut counts = [0usize; 3];
    for k in from..to {
        let mut planner = fresh.clone();
        let mut real = if social_name == "idm" {
            None
        } else {
            Some(tjunction_policies::drivers::social_set(&social_name, dir, derive_seed(set.seed, k as u64))?.1)
        };
        let mut w = vec![World::new(cfg.clone(), derive_seed(set.seed, k as u64))?];
        let mut lines = Vec::new();
        let mut act = [0u8; 1];
        let outcome = loop {
            planner.act(&w, &mut act)?;
            let e = w[0].ego_path_state();
            let plan = planner.current_plan(0).map(|p| p.describe()).unwrap_or_default();
            let scores: Vec<String> = planner
                .last_scores(0)
                .unwrap_or(&[])
                .iter()
                .map(|s| format!("{s:.2}"))
                .collect();
            let braked = w[0].last_step().ego_braked;
            {
                let ep = w[0].position(0);
                let mut near = String::new();
                for s in 1..=MAX_SOCIAL {
                    if !w[0].is_present(s) {
                        continue;
                    }
                    let p = w[0].position(s);
                    if (p - ep).length() < 9.0 {
                        let who = match w[0].driver(s) {
                            tjunction_core::sim::Driver::External => format!("β{:.1} a{}", w[0].beta(s), social[s - 1]),
                            _ => format!("{:?}", w[0].trait_of(s)),
                        };
                        near += &format!(
                            " [{s} {who} x{:.1} y{:.1} v{:.2} vdes{:.2}]",
                            p.x,
                            p.y,
                            w[0].velocity(s).x,
                            w[0].desired_speed(s)
                        );
                    }
                }
                lines.push((
                    braked,
                    format!(
                        "  t{:3} s{:6.2} t{:5.2} v{:5.2} brk{} act{} plan[{plan}] scores[{}]{near}",
                        w[0].step_count(),
                        e.s,
                        e.t,
                        e.v_s,
                        braked as u8,
                        act[0],
                        scores.join(" ")
                    ),
                ));
            }
            if let Some(r) = &mut real {
                r.act(&w, &mut social)?;
            }
            if let Some(o) = w[0].step(act[0], &social)?.outcome {
                break o;
            }
        };
        let i = match outcome {
            Outcome::Success => 0,
            Outcome::Timeout => 2,
            _ => 1,
        };
        counts[i] += 1;
        println!("episode {k}: {outcome:?} at step {}", w[0].step_count());
        if collisions {
            if i == 1 {
                let n = lines.len();
                lines
                    .iter()
                    .skip(n.saturating_sub(40))
                    .for_each(|(_, l)| println!("{l}"));
            }
        } else if let Some((lo, hi)) = range {
            lines
                .iter()
                .skip(lo)
                .take(hi.saturating_sub(lo))
                .for_each(|(_, l)| println!("{l}"));
        } else if all || outcome == Outcome::Timeout {
            // From 30 steps before the ego's emergency brake began to hold
            // it to the end to 15 after, then the last step.
            let mut first = lines.len();
            while first > 0 && lines[first - 1].0 {
                first -= 1;
            }
            let n = lines.len();
            for (j, (_, l)) in lines.iter().enumerate() {
                if (j + 30 >= first && j <= first + 15) || j + 1 == n {
                    println!("{l}");
                }
            }
        }
    }
    println!("success {} collision {} timeout {}", counts[0], counts[1], counts[2]);
    Ok(())
}
