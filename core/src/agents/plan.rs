//! Open-loop plans of the ego: a few phases of one action each, then one
//! action held. The planners (the clairvoyant `oracle` of the trainer crate
//! and the [`super::planner::CausalPlanner`]) search libraries of them.

use serde::Serialize;

/// Ego action: stop.
pub const WAIT: u8 = 0;
/// Ego action: creep (0.5 m/s).
pub const CREEP: u8 = 1;
/// Ego action: go (3 m/s).
pub const GO: u8 = 2;

/// The name of an ego action in a plan's description.
pub fn action_name(a: u8) -> &'static str {
    match a {
        WAIT => "wait",
        CREEP => "creep",
        _ => "go",
    }
}

/// An open-loop plan: each phase holds an action for so many steps, then
/// `then` holds to the end.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Plan {
    /// (action, steps) in order.
    pub phases: Vec<(u8, u32)>,
    /// The action after the phases.
    pub then: u8,
}

impl Plan {
    /// One action held throughout.
    pub fn hold(a: u8) -> Self {
        Self {
            phases: Vec::new(),
            then: a,
        }
    }

    /// `a` for `n` steps, then `then`.
    pub fn two(a: u8, n: u32, then: u8) -> Self {
        Self {
            phases: vec![(a, n)],
            then,
        }
    }

    /// The action at step `t` of the plan.
    pub fn action(&self, mut t: u32) -> u8 {
        for &(a, n) in &self.phases {
            if t < n {
                return a;
            }
            t -= n;
        }
        self.then
    }

    /// A short description, for example `go 10, wait 40, go`.
    pub fn describe(&self) -> String {
        let mut parts: Vec<String> = self
            .phases
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(a, n)| format!("{} {n}", action_name(*a)))
            .collect();
        parts.push(action_name(self.then).to_string());
        parts.join(", ")
    }

    /// The plan's shape without its lengths, for example `go-wait-go`.
    pub fn family(&self) -> String {
        let mut parts: Vec<&str> = self
            .phases
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(a, _)| action_name(*a))
            .collect();
        parts.push(action_name(self.then));
        parts.join("-")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_is_its_phases_then_its_last_action() {
        let p = Plan {
            phases: vec![(GO, 2), (WAIT, 3)],
            then: GO,
        };
        let acts: Vec<u8> = (0..7).map(|t| p.action(t)).collect();
        assert_eq!(acts, vec![GO, GO, WAIT, WAIT, WAIT, GO, GO]);
        assert_eq!(p.describe(), "go 2, wait 3, go");
        assert_eq!(p.family(), "go-wait-go");
        let go = Plan::two(WAIT, 0, GO);
        assert_eq!((go.describe().as_str(), go.family().as_str()), ("go", "go"));
        assert_eq!(Plan::hold(CREEP).action(99), CREEP);
    }
}
