//! Who drives: the ego's driver (manual keys, a constant or random policy,
//! a learned checkpoint) and the social cars' external driver (none, so
//! every car is IDM; a built-in policy; a learned checkpoint; or a mix),
//! the preference distribution for newly spawned learned cars, their parsing
//! from command-line strings, and building the policies.
//!
//! Learned policies are built by [`load_policy`], the one place that calls
//! the core's checkpoint loader. Every failure ends in a message and a
//! fallback (IDM social cars, or the constant ego), never a panic.

use crate::checkpoints::Catalogue;
use std::fmt;
use std::str::FromStr;
use tjunction_core::agents::shield::{self, Shield, Shielded};
use tjunction_core::agents::{AgentError, BetaFilterConfig, ConstantPolicy, Policy, RandomPolicy, Role, ego_plan};
use tjunction_core::nets::checkpoint;
use tjunction_core::nets::manifest::Manifest;
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{ACTION_SPEEDS, BetaDist};

/// The ego action used when a learned ego cannot be loaded (3 m/s).
pub const FALLBACK_EGO_ACTION: u8 = 2;

/// How the ego is driven.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EgoChoice {
    /// The user picks the desired speed with the keyboard (1/2/3, ↑/↓).
    Manual,
    /// Always the same action (an index into [`ACTION_SPEEDS`]).
    Constant(u8),
    /// A uniformly random action each step.
    Random,
    /// A learned policy from the named checkpoint.
    Checkpoint(String),
    /// The `ego_plan`: it reads each car's β with the meta-policy
    /// `social_meta` and plans on what it reads.
    Plan,
}

impl fmt::Display for EgoChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EgoChoice::Manual => write!(f, "manual (keys 1/2/3, up/down)"),
            EgoChoice::Constant(a) => write!(f, "constant {}", speed_label(*a)),
            EgoChoice::Random => write!(f, "random"),
            EgoChoice::Checkpoint(name) => write!(f, "checkpoint {name}"),
            EgoChoice::Plan => write!(f, "{}", ego_plan::NAME),
        }
    }
}

impl FromStr for EgoChoice {
    type Err = String;

    /// `manual`, `constant:A` (A = 0, 1, 2 for 0, 0.5, 3 m/s), `random` or
    /// `checkpoint:NAME` (`checkpoint:NAME+shield`: with the safety
    /// layer), or `ego_plan`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (head, arg) = split_arg(s);
        match (head, arg) {
            ("manual", None) => Ok(EgoChoice::Manual),
            (ego_plan::NAME, None) => Ok(EgoChoice::Plan),
            ("random", None) => Ok(EgoChoice::Random),
            ("constant", Some(a)) => parse_action(a).map(EgoChoice::Constant),
            ("checkpoint", Some(name)) if !name.is_empty() => Ok(EgoChoice::Checkpoint(name.to_string())),
            _ => Err(format!(
                "unknown ego driver `{s}`: use manual, constant:0|1|2, random, checkpoint:NAME or ego_plan"
            )),
        }
    }
}

/// The external driver of social cars (the rest drive with IDM).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ExternalChoice {
    /// A uniformly random action each step.
    Random,
    /// Always the same action.
    Constant(u8),
    /// A learned policy from the named checkpoint.
    Checkpoint(String),
    /// A set of learned checkpoints, one per β; each car is driven by the
    /// one whose β is nearest to its own (the A2C sets).
    PerBeta(Vec<String>),
}

impl fmt::Display for ExternalChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExternalChoice::Random => write!(f, "random"),
            ExternalChoice::Constant(a) => write!(f, "constant {}", speed_label(*a)),
            ExternalChoice::Checkpoint(name) => write!(f, "checkpoint {name}"),
            ExternalChoice::PerBeta(names) => match names.as_slice() {
                [] => write!(f, "per-β (empty)"),
                [one] => write!(f, "per-β {one}"),
                [first, .., last] => write!(f, "per-β {first} … {last}"),
            },
        }
    }
}

/// How social cars are driven: `external` drives a `share` of the newly
/// spawned cars; with `external: None` every car is IDM.
#[derive(Clone, Debug, PartialEq)]
pub struct SocialChoice {
    /// The external driver, if any.
    pub external: Option<ExternalChoice>,
    /// Probability that a spawned car gets the external driver (0..=1).
    pub share: f64,
}

impl SocialChoice {
    /// Every car drives with IDM.
    pub fn idm() -> Self {
        Self {
            external: None,
            share: 1.0,
        }
    }

    /// The probability a spawned car is externally driven, as the world sees it.
    pub fn learned_prob(&self) -> f64 {
        if self.external.is_some() {
            self.share.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

impl Default for SocialChoice {
    fn default() -> Self {
        Self::idm()
    }
}

impl fmt::Display for SocialChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.external {
            None => write!(f, "IDM"),
            Some(e) if self.share >= 1.0 => write!(f, "{e}"),
            Some(e) => write!(f, "{:.0}% {e}, rest IDM", self.share * 100.0),
        }
    }
}

impl FromStr for SocialChoice {
    type Err = String;

    /// `idm`, `random`, `constant:A`, `checkpoint:NAME` or
    /// `per-beta:NAME,NAME,…` (one checkpoint per β), optionally with
    /// `@P` for the share P of externally driven cars (the rest IDM), for
    /// example `checkpoint:social_meta@0.5`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (driver, share) = match s.rsplit_once('@') {
            Some((d, p)) => {
                let p: f64 = p.parse().map_err(|_| format!("share `{p}` in `{s}` is not a number"))?;
                if !(0.0..=1.0).contains(&p) {
                    return Err(format!("share {p} in `{s}` must be in [0, 1]"));
                }
                (d, p)
            }
            None => (s, 1.0),
        };
        let (head, arg) = split_arg(driver);
        let external = match (head, arg) {
            ("idm", None) => None,
            ("random", None) => Some(ExternalChoice::Random),
            ("constant", Some(a)) => Some(ExternalChoice::Constant(parse_action(a)?)),
            ("checkpoint", Some(name)) if !name.is_empty() => Some(ExternalChoice::Checkpoint(name.to_string())),
            ("per-beta", Some(names)) if names.split(',').all(|n| !n.trim().is_empty()) => Some(
                ExternalChoice::PerBeta(names.split(',').map(|n| n.trim().to_string()).collect()),
            ),
            _ => {
                return Err(format!(
                    "unknown social driver `{s}`: use idm, random, constant:0|1|2, checkpoint:NAME or per-beta:NAME,NAME,…, optionally @SHARE"
                ));
            }
        };
        Ok(Self { external, share })
    }
}

fn split_arg(s: &str) -> (&str, Option<&str>) {
    match s.split_once(':') {
        Some((h, a)) => (h, Some(a)),
        None => (s, None),
    }
}

fn parse_action(a: &str) -> Result<u8, String> {
    match a.parse::<u8>() {
        Ok(v) if (v as usize) < ACTION_SPEEDS.len() => Ok(v),
        _ => Err(format!(
            "action `{a}` must be 0, 1 or 2 (desired speed 0, 0.5 or 3 m/s)"
        )),
    }
}

/// "0.5 m/s" for an action index.
pub fn speed_label(action: u8) -> String {
    match ACTION_SPEEDS.get(action as usize) {
        Some(v) => format!("{v} m/s"),
        None => format!("action {action}"),
    }
}

/// Parses a β distribution: `fixed:B`, `set:B1,B2,…`, `uniform:LO,HI` or
/// `guide` (the paper's guide set {−1, 0, 1, 2, 3}).
pub fn parse_beta_dist(s: &str) -> Result<BetaDist, String> {
    let nums = |a: &str| -> Result<Vec<f64>, String> {
        a.split(',')
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("`{v}` in `{s}` is not a number"))
            })
            .collect()
    };
    let dist = match split_arg(s) {
        ("guide", None) => BetaDist::guide_set(),
        ("fixed", Some(a)) => BetaDist::Fixed(a.trim().parse().map_err(|_| format!("`{a}` is not a number"))?),
        ("set", Some(a)) => BetaDist::Set(nums(a)?),
        ("uniform", Some(a)) => match nums(a)?.as_slice() {
            [lo, hi] => BetaDist::Uniform { lo: *lo, hi: *hi },
            _ => return Err(format!("`{s}`: uniform needs two numbers, uniform:LO,HI")),
        },
        _ => {
            return Err(format!(
                "unknown beta distribution `{s}`: use fixed:B, set:B1,B2,..., uniform:LO,HI or guide"
            ));
        }
    };
    // The same checks as the world's config (finite, |β| ≤ 10, lo ≤ hi, non-empty).
    let cfg = tjunction_core::sim::ScenarioConfig {
        social: tjunction_core::sim::SocialMix {
            learned_prob: 0.0,
            beta: dist.clone(),
        },
        ..Default::default()
    };
    cfg.validate().map_err(|e| e.to_string())?;
    Ok(dist)
}

/// A short description of a β distribution.
pub fn describe_beta(dist: &BetaDist) -> String {
    match dist {
        BetaDist::Fixed(b) => format!("β = {b}"),
        BetaDist::Set(v) => {
            let items: Vec<String> = v.iter().map(|b| format!("{b}")).collect();
            format!("β in {{{}}}", items.join(", "))
        }
        BetaDist::Uniform { lo, hi } => format!("β ~ U[{lo}, {hi}]"),
    }
}

/// Builds a learned policy for `role` from a checkpoint's manifest and its
/// safetensors weight bytes.
///
/// This is the single place where the app makes learned policies. It first
/// checks that the bytes are a valid safetensors file, so a corrupt file is
/// reported as such whatever its kind, then hands over to the core's loader
/// (`tjunction_core::agents::load_policy`), which rebuilds the model the
/// manifest describes and checks every tensor's name and shape.
pub fn load_policy(manifest: &Manifest, bytes: &[u8], role: Role) -> Result<Box<dyn Policy>, AgentError> {
    checkpoint::read_tensors(bytes, &candle_core::Device::Cpu).map_err(|e| AgentError::Load {
        name: manifest.name.clone(),
        reason: e.to_string(),
    })?;
    tjunction_core::agents::load_policy(manifest, bytes, role)
}

/// Reads checkpoint `name` from the catalogue and builds its policy for
/// `role`, with every failure as a message.
pub fn load_checkpoint_policy(catalogue: &Catalogue, name: &str, role: Role) -> Result<Box<dyn Policy>, String> {
    let (manifest, bytes) = catalogue.read(name, role)?;
    load_policy(&manifest, &bytes, role).map_err(|e| e.to_string())
}

/// The checkpoint the `ego_plan` models every car with.
pub const PLAN_MODEL: &str = "social_meta";

/// Builds the `ego_plan` (the evaluated settings) on the catalogue's meta-policy.
pub fn load_plan_ego(catalogue: &Catalogue) -> Result<tjunction_core::agents::CausalPlanner, String> {
    let (manifest, bytes) = catalogue.read(PLAN_MODEL, Role::Social)?;
    checkpoint::read_tensors(&bytes, &candle_core::Device::Cpu)
        .map_err(|e| format!("checkpoint `{PLAN_MODEL}`: {e}"))?;
    let net = tjunction_core::agents::loader::social_net(&manifest, &bytes).map_err(|e| e.to_string())?;
    ego_plan::ego_plan(ego_plan::planner_config(), BetaFilterConfig::default(), net).map_err(|e| e.to_string())
}

/// Reads the checkpoints `names` from the catalogue and builds one social
/// policy from them, each car driven by the network of the nearest β.
pub fn load_per_beta(catalogue: &Catalogue, label: &str, names: &[String]) -> Result<Box<dyn Policy>, String> {
    let read = names
        .iter()
        .map(|name| {
            let (manifest, bytes) = catalogue.read(name, Role::Social)?;
            checkpoint::read_tensors(&bytes, &candle_core::Device::Cpu)
                .map_err(|e| format!("checkpoint `{name}`: {e}"))?;
            Ok((manifest, bytes))
        })
        .collect::<Result<Vec<_>, String>>()?;
    let parts: Vec<(Manifest, &[u8])> = read.iter().map(|(m, b)| (m.clone(), b.as_slice())).collect();
    tjunction_core::agents::load_social_set(label, &parts).map_err(|e| e.to_string())
}

/// The ego's driver as built: the user's keys or a policy.
pub enum EgoDriver {
    /// The action set with the keyboard.
    Manual,
    /// A policy (built-in or learned).
    Policy(Box<dyn Policy>),
}

impl EgoDriver {
    /// A short name for the UI.
    pub fn name(&self) -> String {
        match self {
            EgoDriver::Manual => "manual".into(),
            EgoDriver::Policy(p) => p.name().to_string(),
        }
    }
}

/// The result of building a driver: what is used, what was asked for, and
/// the message if it had to fall back.
pub struct Built<T> {
    /// The driver in use.
    pub driver: T,
    /// What was asked for.
    pub choice_label: String,
    /// Why the choice could not be honoured, if it could not.
    pub error: Option<String>,
}

/// Builds the ego's driver for an episode with `seed`; a learned ego that
/// cannot be loaded falls back to the constant ego.
pub fn build_ego(choice: &EgoChoice, catalogue: &Catalogue, seed: u64) -> Built<EgoDriver> {
    let constant = |a: u8| -> Result<EgoDriver, String> {
        ConstantPolicy::new(Role::Ego, a)
            .map(|p| EgoDriver::Policy(Box::new(p)))
            .map_err(|e| e.to_string())
    };
    let result = match choice {
        EgoChoice::Manual => Ok(EgoDriver::Manual),
        EgoChoice::Constant(a) => constant(*a),
        EgoChoice::Random => Ok(EgoDriver::Policy(Box::new(RandomPolicy::new(
            Role::Ego,
            derive_seed(seed, 0xE60),
        )))),
        EgoChoice::Checkpoint(name) => match name.strip_suffix(shield::SUFFIX) {
            // `checkpoint:NAME+shield`: the ego wearing the safety layer.
            Some(base) => load_checkpoint_policy(catalogue, base, Role::Ego)
                .and_then(|p| Shielded::new(p, Shield::default()).map_err(|e| e.to_string()))
                .map(|p| EgoDriver::Policy(Box::new(p))),
            None => load_checkpoint_policy(catalogue, name, Role::Ego).map(EgoDriver::Policy),
        },
        EgoChoice::Plan => load_plan_ego(catalogue).map(|p| EgoDriver::Policy(Box::new(p))),
    };
    match result {
        Ok(driver) => Built {
            driver,
            choice_label: choice.to_string(),
            error: None,
        },
        Err(e) => Built {
            driver: constant(FALLBACK_EGO_ACTION).unwrap_or(EgoDriver::Manual),
            choice_label: choice.to_string(),
            error: Some(format!(
                "ego: {e} — using the constant {} ego instead",
                speed_label(FALLBACK_EGO_ACTION)
            )),
        },
    }
}

/// Builds the social cars' external policy (None: every car IDM); a
/// learned policy that cannot be loaded falls back to IDM.
pub fn build_social(choice: &SocialChoice, catalogue: &Catalogue, seed: u64) -> Built<Option<Box<dyn Policy>>> {
    let result: Result<Option<Box<dyn Policy>>, String> = match &choice.external {
        None => Ok(None),
        Some(ExternalChoice::Random) => Ok(Some(Box::new(RandomPolicy::new(
            Role::Social,
            derive_seed(seed, 0x50C),
        )))),
        Some(ExternalChoice::Constant(a)) => ConstantPolicy::new(Role::Social, *a)
            .map(|p| Some(Box::new(p) as Box<dyn Policy>))
            .map_err(|e| e.to_string()),
        Some(ExternalChoice::Checkpoint(name)) => load_checkpoint_policy(catalogue, name, Role::Social).map(Some),
        Some(set @ ExternalChoice::PerBeta(names)) => load_per_beta(catalogue, &set.to_string(), names).map(Some),
    };
    match result {
        Ok(driver) => Built {
            driver,
            choice_label: choice.to_string(),
            error: None,
        },
        Err(e) => Built {
            driver: None,
            choice_label: choice.to_string(),
            error: Some(format!("social cars: {e} — using IDM instead")),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_parse() {
        assert_eq!("manual".parse::<EgoChoice>(), Ok(EgoChoice::Manual));
        assert_eq!("constant:1".parse::<EgoChoice>(), Ok(EgoChoice::Constant(1)));
        assert_eq!(
            "checkpoint:ego_x".parse::<EgoChoice>(),
            Ok(EgoChoice::Checkpoint("ego_x".into()))
        );
        assert!("constant:3".parse::<EgoChoice>().is_err());
        assert!("fly".parse::<EgoChoice>().is_err());
        let s: SocialChoice = "random@0.25".parse().unwrap();
        assert_eq!(s.external, Some(ExternalChoice::Random));
        assert_eq!(s.learned_prob(), 0.25);
        assert_eq!("idm".parse::<SocialChoice>().unwrap().learned_prob(), 0.0);
        assert!("random@2".parse::<SocialChoice>().is_err());
        assert!("random@x".parse::<SocialChoice>().is_err());
        let set: SocialChoice = "per-beta:social_a2c_b0, social_a2c_b1@0.5".parse().unwrap();
        assert_eq!(
            set.external,
            Some(ExternalChoice::PerBeta(vec![
                "social_a2c_b0".into(),
                "social_a2c_b1".into()
            ]))
        );
        assert_eq!(set.learned_prob(), 0.5);
        assert!("per-beta:".parse::<SocialChoice>().is_err());
        assert!("per-beta:a,,b".parse::<SocialChoice>().is_err());
    }

    #[test]
    fn the_ego_plan_is_chosen_by_name_and_reads_the_cars() {
        assert_eq!("ego_plan".parse::<EgoChoice>(), Ok(EgoChoice::Plan));
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/checkpoints");
        let built = build_ego(&EgoChoice::Plan, &Catalogue::scan(&dir), 1);
        assert!(built.error.is_none(), "{:?}", built.error);
        let EgoDriver::Policy(mut p) = built.driver else {
            panic!("a policy")
        };
        assert_eq!(p.name(), "ego_plan");
        let cfg = tjunction_core::sim::ScenarioConfig {
            social: tjunction_core::sim::SocialMix {
                learned_prob: 1.0,
                beta: BetaDist::Fixed(1.0),
            },
            ..Default::default()
        };
        let mut w = tjunction_core::sim::World::new(cfg, 3).unwrap();
        let mut a = [0u8];
        for _ in 0..3 {
            p.act(std::slice::from_ref(&w), &mut a).unwrap();
            w.step(a[0], &[0; tjunction_core::sim::MAX_SOCIAL]).unwrap();
        }
        p.act(std::slice::from_ref(&w), &mut a).unwrap();
        assert!((1..tjunction_core::sim::N_SLOTS).any(|s| p.beliefs(0, s).is_some()));
        // Without the meta-policy it falls back, and says why.
        let empty = Catalogue::scan(std::path::Path::new("/nonexistent-tjunction-checkpoints"));
        let e = build_ego(&EgoChoice::Plan, &empty, 1).error.expect("a message");
        assert!(e.contains("social_meta"), "{e}");
    }

    #[test]
    fn a_per_beta_set_with_a_missing_network_falls_back_to_idm_and_says_which() {
        let empty = Catalogue::scan(std::path::Path::new("/nonexistent-tjunction-checkpoints"));
        let choice = SocialChoice {
            external: Some(ExternalChoice::PerBeta(vec!["social_a2c_b0".into()])),
            share: 1.0,
        };
        let built = build_social(&choice, &empty, 1);
        assert!(built.driver.is_none(), "IDM instead");
        let e = built.error.expect("a message");
        assert!(e.contains("social_a2c_b0") && e.contains("using IDM"), "{e}");
    }

    #[test]
    fn beta_dists_parse_and_validate() {
        assert_eq!(parse_beta_dist("fixed:1.5"), Ok(BetaDist::Fixed(1.5)));
        assert_eq!(parse_beta_dist("guide"), Ok(BetaDist::guide_set()));
        assert_eq!(
            parse_beta_dist("uniform:-3,3"),
            Ok(BetaDist::Uniform { lo: -3.0, hi: 3.0 })
        );
        assert_eq!(parse_beta_dist("set:-1, 2"), Ok(BetaDist::Set(vec![-1.0, 2.0])));
        assert!(parse_beta_dist("uniform:3,-3").is_err());
        assert!(parse_beta_dist("fixed:1e9").is_err());
        assert!(parse_beta_dist("fixed:nan").is_err());
        assert!(parse_beta_dist("gauss:0,1").is_err());
    }

    #[test]
    fn corrupt_weights_and_unbuildable_models_are_errors() {
        let mut manifest = Manifest {
            name: "m".into(),
            kind: "social_meta".into(),
            model: serde_json::Value::Null,
            command: String::new(),
            git_rev: String::new(),
            seed: 0,
            samples: 0,
            wall_time_s: 0.0,
            evaluation: serde_json::Value::Null,
            notes: serde_json::Value::Null,
        };
        let err = |m: &Manifest, bytes: &[u8], role| load_policy(m, bytes, role).err().map(|e| e.to_string());
        let e = err(&manifest, b"garbage", Role::Social).unwrap();
        assert!(
            e.contains("cannot load checkpoint `m`") && e.contains("not a valid safetensors"),
            "{e}"
        );
        // A valid (empty) safetensors file passes the byte check; the model
        // must then be one the core can build.
        let empty = b"\x02\x00\x00\x00\x00\x00\x00\x00{}";
        let e = err(&manifest, empty, Role::Social).unwrap();
        assert!(e.contains("cannot load checkpoint `m`"), "{e}");
        manifest.kind = "ego".into();
        let e = err(&manifest, empty, Role::Ego).unwrap();
        assert!(e.contains("cannot load checkpoint `m`"), "{e}");
    }
}
