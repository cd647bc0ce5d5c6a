//! The scenario configuration: traffic density, how social cars are driven,
//! rewards and controller constants. Defaults follow `scenario.md` for the
//! \[L\] variant and `method.md` where it decides; [`ScenarioConfig::validate`]
//! checks every value on construction of a world.

use crate::error::{Result, SimError};

/// Largest |β| accepted anywhere (the app's sliders use −3..3; this bound
/// only catches garbage such as 1e30 that would swamp the rewards).
pub const BETA_LIMIT: f64 = 10.0;

/// The default simulation step (s).
pub const DEFAULT_DT: f64 = 0.1;

/// How the preference β of a newly spawned learned social car is drawn.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub enum BetaDist {
    /// Every learned car gets this β.
    Fixed(f64),
    /// Uniform over a finite set (for example the guide set {−1, 0, 1, 2, 3}).
    Set(Vec<f64>),
    /// Uniform over the interval [lo, hi].
    Uniform {
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
}

impl BetaDist {
    /// The guide preferences B̄ = {−1, 0, 1, 2, 3} of the paper.
    pub fn guide_set() -> Self {
        BetaDist::Set(vec![-1.0, 0.0, 1.0, 2.0, 3.0])
    }

    /// Refuses a β outside ±[`BETA_LIMIT`], an empty set or `lo > hi`.
    pub fn validate(&self) -> Result<()> {
        let bad = |v: f64| !v.is_finite() || v.abs() > BETA_LIMIT;
        match self {
            BetaDist::Fixed(b) if bad(*b) => Err(SimError::InvalidBeta(*b)),
            BetaDist::Set(v) if v.is_empty() => Err(SimError::InvalidConfig {
                field: "social.beta",
                value: "[]".into(),
                reason: "a beta set must not be empty",
            }),
            BetaDist::Set(v) => match v.iter().find(|b| bad(**b)) {
                Some(b) => Err(SimError::InvalidBeta(*b)),
                None => Ok(()),
            },
            BetaDist::Uniform { lo, hi } => {
                if bad(*lo) {
                    Err(SimError::InvalidBeta(*lo))
                } else if bad(*hi) {
                    Err(SimError::InvalidBeta(*hi))
                } else if lo > hi {
                    Err(SimError::InvalidConfig {
                        field: "social.beta",
                        value: format!("U[{lo}, {hi}]"),
                        reason: "lo must not exceed hi",
                    })
                } else {
                    Ok(())
                }
            }
            BetaDist::Fixed(_) => Ok(()),
        }
    }

    /// Draws one β.
    pub fn sample(&self, rng: &mut crate::rng::Rng) -> f64 {
        match self {
            BetaDist::Fixed(b) => *b,
            BetaDist::Set(v) => v[rng.below(v.len() as u64) as usize],
            BetaDist::Uniform { lo, hi } => rng.uniform_range(*lo, *hi),
        }
    }
}

/// How social cars are driven when they spawn.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct SocialMix {
    /// Probability that a spawned social car is driven by an external
    /// (learned) policy instead of its IDM trait driver.
    pub learned_prob: f64,
    /// Distribution of β for learned cars.
    pub beta: BetaDist,
}

impl Default for SocialMix {
    fn default() -> Self {
        Self {
            learned_prob: 0.0,
            beta: BetaDist::Fixed(0.0),
        }
    }
}

/// Reward constants of `method.md` §2.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct RewardConfig {
    /// Reward for reaching the goal (ego: the far lane; social: leaving the window).
    pub goal: f64,
    /// Reward for a collision (or the ego leaving the road).
    pub fail: f64,
    /// Per-step reward per m/s of speed.
    pub speed: f64,
    /// \[K\]'s anti-stall term for social agents (−0.1 when the gap ahead is
    /// ≥ 18 m and the speed < 1 m/s). It exists because a learned social car
    /// can otherwise learn to park in an empty lane when β·r⁰ outweighs its
    /// own speed reward; off by default, as `method.md` decides.
    pub anti_stall: bool,
    /// Added to the ego's reward on every non-terminal step: a time cost.
    /// 0 in `method.md`'s rewards; \[L\] used −0.013.
    pub ego_step: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            goal: 3.0,
            fail: -3.0,
            speed: 0.05 / 3.0,
            anti_stall: false,
            ego_step: 0.0,
        }
    }
}

impl RewardConfig {
    /// The ego reward of Liu et al. 2022 (\[L\], `scenario.md` §7.1): goal
    /// +2.5, collision or off-road −2, and 0.05·|v|/3 − 0.013 per other step.
    pub fn liu2022() -> Self {
        Self {
            goal: 2.5,
            fail: -2.0,
            speed: 0.05 / 3.0,
            anti_stall: false,
            ego_step: -0.013,
        }
    }
}

/// The full scenario configuration.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct ScenarioConfig {
    /// Simulation step in seconds ([`DEFAULT_DT`]).
    pub dt: f64,
    /// Episode length limit in steps (500).
    pub time_limit: u32,
    /// P(conservative) of the trait drawn for every spawn attempt (\[L\] `con_prob`).
    pub con_prob: f64,
    /// P(conservative) for the cars placed at reset (\[L\]: 0.5 unless con_prob is 0.67).
    pub reset_con_prob: f64,
    /// Whether cars are placed at reset and spawned during the episode.
    /// Off gives the clear road of the scripted tests.
    pub traffic: bool,
    /// Std-dev of the IDM acceleration noise (\[L\]: 0).
    pub idm_noise: f64,
    /// Ego emergency brake: the distance within which a car is of concern.
    pub brake_concern: f64,
    /// Ego emergency brake: the distance below which the state is unsafe.
    pub brake_safe: f64,
    /// Whether the ego's emergency brake is active at all.
    pub brake_enabled: bool,
    /// How spawned social cars are driven.
    pub social: SocialMix,
    /// Probability that an episode uses `social` at all: otherwise every car
    /// of that episode is an IDM trait driver. The robust ego trains with ½
    /// (`method.md` §6 step 6: each episode's cars are IDM or meta-policy).
    /// At 1 (the default) no draw is made, so existing seeds are unchanged.
    pub social_episode_prob: f64,
    /// Probability that an episode's learned cars all share one β, drawn from
    /// `social.beta` at reset; otherwise each learned car draws its own. Each
    /// car's β keeps the distribution `social.beta` either way. A trainer may
    /// raise it so that a cooperative driver also meets episodes in which its
    /// yielding decides the ego's outcome, as in the dial check (every car at
    /// one β), instead of only mixes in which an aggressive car usually
    /// decides it. At 0 (the default) no draw is made, so existing seeds are
    /// unchanged.
    pub shared_beta_prob: f64,
    /// Reward constants.
    pub reward: RewardConfig,
    /// End the episode as an ego failure ([`crate::sim::Outcome::Deadlock`],
    /// reward `reward.fail`) once the ego has been held at rest by its
    /// emergency brake, beside a car that is also at rest, for this many
    /// steps; 0 (the default, as \[L\]) never does. Such a state never
    /// resolves: the other car yields to the ego and the brake holds the
    /// ego, so the episode would run to its time limit. \[K\] counts a
    /// similar configuration as a collision in training; a trainer may
    /// switch this on so the ego learns to avoid the trap and no samples
    /// are spent in it. Evaluations keep it off.
    pub deadlock_steps: u32,
    /// Probability that a learned car ignores the ego: its observation
    /// leaves the ego out, so it drives as if the ego were not there and
    /// stops for it only by chance. Beyond the paper, for training an ego
    /// that must not count on a learned car stopping for it (the A2C
    /// drivers, held out of every ego's training, do not). Drawn per learned
    /// car at its spawn; at 0 (the default) no draw is made, so existing
    /// seeds are unchanged.
    #[serde(default)]
    pub blind_prob: f64,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            dt: DEFAULT_DT,
            time_limit: 500,
            con_prob: 0.75,
            reset_con_prob: 0.5,
            traffic: true,
            idm_noise: 0.0,
            brake_concern: 1.0,
            brake_safe: 0.8,
            brake_enabled: true,
            social: SocialMix::default(),
            social_episode_prob: 1.0,
            shared_beta_prob: 0.0,
            reward: RewardConfig::default(),
            deadlock_steps: 0,
            blind_prob: 0.0,
        }
    }
}

fn check(ok: bool, field: &'static str, value: f64, reason: &'static str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(SimError::InvalidConfig {
            field,
            value: value.to_string(),
            reason,
        })
    }
}

fn prob(field: &'static str, p: f64) -> Result<()> {
    check((0.0..=1.0).contains(&p), field, p, "must be a probability in [0, 1]")
}

impl ScenarioConfig {
    /// Checks every value; a world is only ever built from a valid config.
    pub fn validate(&self) -> Result<()> {
        check(
            self.dt.is_finite() && self.dt > 0.0 && self.dt <= 1.0,
            "dt",
            self.dt,
            "must be in (0, 1] seconds",
        )?;
        check(
            self.time_limit > 0,
            "time_limit",
            self.time_limit as f64,
            "must be at least 1 step",
        )?;
        prob("con_prob", self.con_prob)?;
        prob("reset_con_prob", self.reset_con_prob)?;
        prob("social.learned_prob", self.social.learned_prob)?;
        prob("social_episode_prob", self.social_episode_prob)?;
        prob("shared_beta_prob", self.shared_beta_prob)?;
        prob("blind_prob", self.blind_prob)?;
        check(
            self.idm_noise.is_finite() && self.idm_noise >= 0.0,
            "idm_noise",
            self.idm_noise,
            "must be finite and >= 0",
        )?;
        check(
            self.brake_concern.is_finite() && self.brake_concern >= 0.0,
            "brake_concern",
            self.brake_concern,
            "must be finite and >= 0",
        )?;
        check(
            self.brake_safe.is_finite() && self.brake_safe >= 0.0,
            "brake_safe",
            self.brake_safe,
            "must be finite and >= 0",
        )?;
        for (field, v) in [
            ("reward.goal", self.reward.goal),
            ("reward.fail", self.reward.fail),
            ("reward.speed", self.reward.speed),
            ("reward.ego_step", self.reward.ego_step),
        ] {
            check(v.is_finite(), field, v, "must be finite")?;
        }
        self.social.beta.validate()
    }

    /// A config with no traffic at all (the clear road).
    pub fn clear_road() -> Self {
        Self {
            traffic: false,
            ..Self::default()
        }
    }
}

/// Checks one β value given by a caller (a slider, a script).
pub fn validate_beta(beta: f64) -> Result<()> {
    if beta.is_finite() && beta.abs() <= BETA_LIMIT {
        Ok(())
    } else {
        Err(SimError::InvalidBeta(beta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        assert_eq!(ScenarioConfig::default().validate(), Ok(()));
    }

    #[test]
    fn bad_values_are_rejected_with_the_field_named() {
        let cases: Vec<(ScenarioConfig, &str)> = vec![
            (
                ScenarioConfig {
                    dt: 0.0,
                    ..Default::default()
                },
                "dt",
            ),
            (
                ScenarioConfig {
                    dt: f64::NAN,
                    ..Default::default()
                },
                "dt",
            ),
            (
                ScenarioConfig {
                    con_prob: 1.5,
                    ..Default::default()
                },
                "con_prob",
            ),
            (
                ScenarioConfig {
                    reset_con_prob: -0.1,
                    ..Default::default()
                },
                "reset_con_prob",
            ),
            (
                ScenarioConfig {
                    time_limit: 0,
                    ..Default::default()
                },
                "time_limit",
            ),
            (
                ScenarioConfig {
                    idm_noise: -1.0,
                    ..Default::default()
                },
                "idm_noise",
            ),
        ];
        for (cfg, field) in cases {
            let err = cfg.validate().unwrap_err();
            assert!(err.to_string().contains(field), "{err} should name {field}");
        }
    }

    #[test]
    fn non_finite_beta_is_rejected() {
        let mut cfg = ScenarioConfig::default();
        cfg.social.beta = BetaDist::Fixed(f64::INFINITY);
        assert!(matches!(cfg.validate(), Err(SimError::InvalidBeta(_))));
        cfg.social.beta = BetaDist::Set(vec![0.0, f64::NAN]);
        assert!(matches!(cfg.validate(), Err(SimError::InvalidBeta(_))));
        cfg.social.beta = BetaDist::Uniform { lo: 3.0, hi: -1.0 };
        assert!(cfg.validate().is_err());
        cfg.social.beta = BetaDist::Set(vec![]);
        assert!(cfg.validate().is_err());
        assert!(validate_beta(2.5).is_ok());
        assert!(validate_beta(f64::NAN).is_err());
        assert!(validate_beta(1e9).is_err());
    }
}
