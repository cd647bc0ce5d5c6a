//! Probe: an ego that never stands inside the lower lane. While its box is
//! in the lower lane's band and short of the upper lane's, `wait` and
//! `creep` become `go`. Prints success / collision / timeout of an ego with
//! and without the rule on episodes of a seed base of its own (never the
//! evaluation's).
//!
//! `cargo run --release -p tjunction-policies --example commit_probe -- EGO SET EPISODES`
//! (EGO a checkpoint such as `ego_ours`; the seed base `derive_seed(0xC01117, 1)`).

use anyhow::Result;
use tjunction_core::agents::plan::{CREEP, GO, WAIT};
use tjunction_core::agents::{AgentError, Policy, Role, Shield};
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::World;
use tjunction_core::sim::geometry::Lane;
use tjunction_policies::eval::ego::ego_policy;

struct Commit {
    inner: Box<dyn Policy>,
    lower: f64,
    upper: f64,
    overrides: u64,
}

impl Policy for Commit {
    fn name(&self) -> &str {
        "commit"
    }
    fn role(&self) -> Role {
        Role::Ego
    }
    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        self.inner.act(worlds, out)?;
        for (w, a) in worlds.iter().zip(out.iter_mut()) {
            let s = w.ego_path_state().s;
            if s >= self.lower && s < self.upper && (*a == WAIT || *a == CREEP) {
                *a = GO;
                self.overrides += 1;
            }
        }
        Ok(())
    }
}

fn main() -> Result<()> {
    tjunction_policies::threads::own_the_threads();
    let a: Vec<String> = std::env::args().skip(1).collect();
    let [ego, set, n] = a.as_slice() else {
        anyhow::bail!("usage: commit_probe EGO SET EPISODES (for example ego_ours a2c_u-1_3 300)");
    };
    let (ego, set, n) = (ego.as_str(), set.as_str(), n.parse::<usize>()?);
    let dir = std::path::Path::new(tjunction_policies::checkpoint::DEFAULT_DIR);
    let seed = derive_seed(0xC0_11_17, 1);
    let sh = Shield::default();
    for commit in [false, true] {
        let mut cfg = tjunction_core::sim::ScenarioConfig::default();
        let mut social = tjunction_policies::drivers::use_social_set(&mut cfg, set, dir, seed, 1.0, "the probe")?;
        let inner = ego_policy(ego, dir, seed)?;
        let mut p: Box<dyn Policy> = if commit {
            Box::new(Commit {
                inner,
                lower: sh.entry_s(Lane::Lower),
                upper: sh.entry_s(Lane::Upper),
                overrides: 0,
            })
        } else {
            inner
        };
        let r = tjunction_policies::eval::episodes::evaluate(
            &cfg,
            p.as_mut(),
            social.as_mut().map(|b| b.as_mut() as &mut dyn Policy),
            n,
            seed,
            50,
            |_| {},
        )?;
        println!(
            "{ego} {set} commit={commit}: success {:.3} collision {:.3} timeout {:.3}",
            r.success.p, r.collision.p, r.timeout.p
        );
    }
    Ok(())
}
