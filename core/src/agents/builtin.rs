//! Policies that need no network: a constant action and a uniformly random
//! one (seeded). IDM social driving is not a policy here: cars whose driver
//! is [`Driver::Idm`] drive themselves.

use super::policy_state::PolicyState;
use super::{AgentError, Policy, Role, check_out};
use crate::rng::Rng;
use crate::sim::{Driver, MAX_SOCIAL, N_ACTIONS, World};

/// Always the same action.
#[derive(Clone, Debug)]
pub struct ConstantPolicy {
    role: Role,
    action: u8,
    name: String,
}

impl ConstantPolicy {
    /// A constant policy; fails if `action` is not in the action space.
    pub fn new(role: Role, action: u8) -> Result<Self, AgentError> {
        if action as usize >= N_ACTIONS {
            return Err(AgentError::Sim(crate::error::SimError::InvalidAction {
                agent: "constant policy".into(),
                action,
                n: N_ACTIONS,
            }));
        }
        let speed = crate::sim::ACTION_SPEEDS[action as usize];
        Ok(Self {
            role,
            action,
            name: format!("constant {speed} m/s"),
        })
    }
}

fn fill(role: Role, worlds: &[World], out: &mut [u8], mut pick: impl FnMut() -> u8) {
    match role {
        Role::Ego => out.iter_mut().for_each(|a| *a = pick()),
        Role::Social => {
            for (w, acts) in worlds.iter().zip(out.chunks_exact_mut(MAX_SOCIAL)) {
                for (k, a) in acts.iter_mut().enumerate() {
                    let slot = k + 1;
                    *a = if w.is_present(slot) && w.driver(slot) == Driver::External {
                        pick()
                    } else {
                        0
                    };
                }
            }
        }
    }
}

impl Policy for ConstantPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn role(&self) -> Role {
        self.role
    }

    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        check_out(self.role, worlds.len(), out)?;
        let a = self.action;
        fill(self.role, worlds, out, || a);
        Ok(())
    }

    fn probs(&self, _env: usize, _slot: usize) -> Option<[f32; N_ACTIONS]> {
        let mut p = [0.0; N_ACTIONS];
        p[self.action as usize] = 1.0;
        Some(p)
    }

    fn state(&self) -> Option<PolicyState> {
        Some(PolicyState::Stateless)
    }

    fn set_state(&mut self, state: PolicyState) -> Result<(), AgentError> {
        match state {
            PolicyState::Stateless => Ok(()),
            other => Err(AgentError::State {
                name: self.name.clone(),
                reason: other.wrong_kind(),
            }),
        }
    }
}

/// A uniformly random action each step, from its own seeded generator.
#[derive(Clone, Debug)]
pub struct RandomPolicy {
    role: Role,
    rng: Rng,
}

impl RandomPolicy {
    /// A random policy seeded with `seed`.
    pub fn new(role: Role, seed: u64) -> Self {
        Self {
            role,
            rng: Rng::new(seed),
        }
    }
}

impl Policy for RandomPolicy {
    fn name(&self) -> &str {
        "uniform random"
    }

    fn role(&self) -> Role {
        self.role
    }

    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        check_out(self.role, worlds.len(), out)?;
        let rng = &mut self.rng;
        fill(self.role, worlds, out, || rng.below(N_ACTIONS as u64) as u8);
        Ok(())
    }

    fn probs(&self, _env: usize, _slot: usize) -> Option<[f32; N_ACTIONS]> {
        Some([1.0 / N_ACTIONS as f32; N_ACTIONS])
    }

    fn state(&self) -> Option<PolicyState> {
        Some(PolicyState::Random(self.rng.clone()))
    }

    fn set_state(&mut self, state: PolicyState) -> Result<(), AgentError> {
        match state {
            PolicyState::Random(rng) => {
                self.rng = rng;
                Ok(())
            }
            other => Err(AgentError::State {
                name: self.name().to_string(),
                reason: other.wrong_kind(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::ScenarioConfig;

    #[test]
    fn constant_and_random_fill_their_role() {
        let w = World::new(ScenarioConfig::default(), 1).unwrap();
        let worlds = vec![w.clone(), w];
        let mut out = [9u8; 2];
        ConstantPolicy::new(Role::Ego, 2)
            .unwrap()
            .act(&worlds, &mut out)
            .unwrap();
        assert_eq!(out, [2, 2]);
        assert!(ConstantPolicy::new(Role::Ego, 3).is_err());
        let mut bad = [0u8; 3];
        assert!(
            ConstantPolicy::new(Role::Ego, 1)
                .unwrap()
                .act(&worlds, &mut bad)
                .is_err()
        );
        // IDM-driven cars get 0: no external drivers in the default scenario.
        let mut social = [7u8; 24];
        RandomPolicy::new(Role::Social, 3).act(&worlds, &mut social).unwrap();
        assert!(social.iter().all(|a| *a == 0));
        let mut ego = [0u8; 2];
        let mut r = RandomPolicy::new(Role::Ego, 3);
        let mut seen = [false; 3];
        for _ in 0..50 {
            r.act(&worlds, &mut ego).unwrap();
            ego.iter().for_each(|a| seen[*a as usize] = true);
        }
        assert_eq!(seen, [true; 3]);
    }
}
