//! Plans of the ego: a few phases of one action each, then one action
//! held, open-loop unless a gap rule holds them back; and the causal
//! planner's library of them. The planners (the clairvoyant `oracle` of the
//! trainer crate and the [`super::planner::CausalPlanner`]) search
//! libraries of them.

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

/// A gap rule: while the ego's box is short of the lower lane, a plan's
/// actions other than `wait` become `wait` where the ego could no longer
/// stop before that lane and some car of either lane could reach the
/// stretch the ego sweeps through it before the ego has left it (the
/// [`super::shield::Shield`]'s check), a car taken to drive at `speed` m/s
/// at most (or its present speed, if faster), with `margin_s` seconds to
/// spare; inside the lane the plan drives on. It reads only the cars'
/// positions and velocities.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GapRule {
    /// The fastest a car is taken to drive (m/s), unless it drives faster now.
    pub speed: f64,
    /// Seconds between the ego leaving a stretch and a car arriving.
    pub margin_s: f64,
}

impl GapRule {
    /// Whether its speed and margin are finite and not negative.
    pub fn is_valid(&self) -> bool {
        self.speed.is_finite() && self.speed >= 0.0 && self.margin_s.is_finite() && self.margin_s >= 0.0
    }
}

/// A plan: each phase holds an action for so many steps, then `then`
/// holds to the end; open-loop, unless a [`GapRule`] holds it back where
/// a car could come (then its actions depend on the world it drives in).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// (action, steps) in order.
    pub phases: Vec<(u8, u32)>,
    /// The action after the phases.
    pub then: u8,
    /// The gap rule it drives under, if any.
    pub gap: Option<GapRule>,
}

impl Plan {
    /// One action held throughout.
    pub fn hold(a: u8) -> Self {
        Self {
            phases: Vec::new(),
            then: a,
            gap: None,
        }
    }

    /// `a` for `n` steps, then `then`.
    pub fn two(a: u8, n: u32, then: u8) -> Self {
        Self {
            phases: vec![(a, n)],
            then,
            gap: None,
        }
    }

    /// `go` under the gap rule `rule`: up to the lane's edge, then across
    /// where no car could come.
    pub fn gap_go(rule: GapRule) -> Self {
        Self {
            gap: Some(rule),
            ..Self::hold(GO)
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

    /// A short description, for example `go 10, wait 40, go`, or
    /// `go at a gap (cars at 4 m/s, 1 s)` under a gap rule.
    pub fn describe(&self) -> String {
        let mut parts: Vec<String> = self
            .phases
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(a, n)| format!("{} {n}", action_name(*a)))
            .collect();
        parts.push(action_name(self.then).to_string());
        let open = parts.join(", ");
        match self.gap {
            Some(g) => format!("{open} at a gap (cars at {} m/s, {} s)", g.speed, g.margin_s),
            None => open,
        }
    }

    /// The plan's shape without its lengths, for example `go-wait-go`
    /// (`gap-go` under a gap rule).
    pub fn family(&self) -> String {
        let mut parts: Vec<&str> = self
            .phases
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(a, _)| action_name(*a))
            .collect();
        parts.push(action_name(self.then));
        let open = parts.join("-");
        if self.gap.is_some() {
            format!("gap-{open}")
        } else {
            open
        }
    }
}

/// Which open-loop plans the planner tries (lengths in steps): `go`,
/// `creep`, `wait`, and the two-phase plans below.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanLibrary {
    /// Wait this long, then go.
    pub wait_then_go: Vec<u32>,
    /// Creep this long, then go.
    pub creep_then_go: Vec<u32>,
    /// Go this long, then wait.
    pub go_then_wait: Vec<u32>,
    /// Creep this long, then wait.
    pub creep_then_wait: Vec<u32>,
    /// `go` under each of these gap rules (see [`super::planner::CausalPlanner`]).
    pub gap_go: Vec<GapRule>,
}

impl Default for PlanLibrary {
    fn default() -> Self {
        Self {
            wait_then_go: vec![5, 10, 20, 40],
            creep_then_go: vec![5, 10, 20],
            go_then_wait: vec![5, 10, 20],
            creep_then_wait: vec![10, 20],
            gap_go: Vec::new(),
        }
    }
}

impl PlanLibrary {
    /// The plans in order (ties go to the earlier one).
    pub fn plans(&self) -> Vec<Plan> {
        let mut v = vec![Plan::hold(GO)];
        v.extend(self.creep_then_go.iter().map(|&n| Plan::two(CREEP, n, GO)));
        v.extend(self.wait_then_go.iter().map(|&n| Plan::two(WAIT, n, GO)));
        v.extend(self.go_then_wait.iter().map(|&n| Plan::two(GO, n, WAIT)));
        v.extend(self.creep_then_wait.iter().map(|&n| Plan::two(CREEP, n, WAIT)));
        v.push(Plan::hold(CREEP));
        v.push(Plan::hold(WAIT));
        v.extend(self.gap_go.iter().map(|&g| Plan::gap_go(g)));
        v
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
            gap: None,
        };
        let acts: Vec<u8> = (0..7).map(|t| p.action(t)).collect();
        assert_eq!(acts, vec![GO, GO, WAIT, WAIT, WAIT, GO, GO]);
        assert_eq!(p.describe(), "go 2, wait 3, go");
        assert_eq!(p.family(), "go-wait-go");
        let go = Plan::two(WAIT, 0, GO);
        assert_eq!((go.describe().as_str(), go.family().as_str()), ("go", "go"));
        assert_eq!(Plan::hold(CREEP).action(99), CREEP);
        let gap = Plan::gap_go(GapRule {
            speed: 4.0,
            margin_s: 1.0,
        });
        assert_eq!((gap.action(0), gap.family().as_str()), (GO, "gap-go"));
        assert_eq!(gap.describe(), "go at a gap (cars at 4 m/s, 1 s)");
    }
}
