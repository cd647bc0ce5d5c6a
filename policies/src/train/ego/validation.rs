//! The greedy evaluations of a training run: the validation episodes of
//! checkpoint selection, drawn from the ego's own training distribution
//! ([`validation_set`]), and the held-out IDM evaluation of the shipped
//! weights.

use super::args::TrainEgoArgs;
use super::ma2020;
use super::trainer::EgoTrainer;
use crate::eval::episodes as eval;
use crate::train::selection::VALIDATION_SEED_BASE;
use anyhow::Result;
use tjunction_core::agents::{LearnedEgo, Policy, Sampling};
use tjunction_core::sim::ScenarioConfig;

/// The scenario of evaluations: IDM traffic, as [L] reports (`cross-eval`
/// covers the learned sets), with a deadlock counted as the timeout it
/// would become.
pub(crate) fn idm_eval_config(cfg: &ScenarioConfig) -> ScenarioConfig {
    ScenarioConfig {
        social: Default::default(),
        social_episode_prob: 1.0,
        deadlock_steps: 0,
        ..cfg.clone()
    }
}

/// The greedy policy of `tr` over `episodes` episodes of `cfg` from seed
/// base `seed`. A label-inferring ego runs on its inferred labels, and the
/// classifier's accuracy on these episodes comes back beside the result.
pub(crate) fn greedy_eval(
    args: &TrainEgoArgs,
    tr: &EgoTrainer,
    cfg: &ScenarioConfig,
    episodes: usize,
    seed: u64,
) -> Result<(eval::EvalResult, Option<f64>)> {
    greedy_eval_with(args, tr, cfg, None, episodes, seed)
}

/// [`greedy_eval`] with learned social cars driven by `social` where `cfg`
/// makes them.
pub(crate) fn greedy_eval_with(
    args: &TrainEgoArgs,
    tr: &EgoTrainer,
    cfg: &ScenarioConfig,
    social: Option<&mut dyn Policy>,
    episodes: usize,
    seed: u64,
) -> Result<(eval::EvalResult, Option<f64>)> {
    let mut ego = LearnedEgo::from_model(&args.name, tr.cfg.clone(), tr.model.clone(), Sampling::Greedy);
    if tr.labels.is_some() {
        anyhow::ensure!(
            social.is_none(),
            "the label baseline trains and validates on IDM traffic only"
        );
        let (r, a) = ma2020::evaluate_with_accuracy(cfg, &mut ego, episodes, seed)?;
        Ok((r, Some(a)))
    } else {
        Ok((eval::evaluate(cfg, &mut ego, social, episodes, seed, 50, |_| {})?, None))
    }
}

/// The validation episodes of checkpoint selection: drawn from the ego's own
/// training distribution (`cfg`: IDM traffic for the baselines, the IDM /
/// learned mix of `--social` for the robust egos), ended by the evaluation's
/// rules (no deadlock cut), with the learned cars' actions sampled from a
/// generator of the validation's own, fresh for every candidate so that all
/// candidates meet the same cars. An IDM-trained ego gets exactly the
/// episodes of the IDM evaluation scenario.
pub fn validation_set(args: &TrainEgoArgs, cfg: &ScenarioConfig) -> Result<(ScenarioConfig, Option<Box<dyn Policy>>)> {
    if args.social == "idm" {
        return Ok((idm_eval_config(cfg), None));
    }
    let vcfg = ScenarioConfig {
        deadlock_steps: 0,
        ..cfg.clone()
    };
    // The training scenario keeps its mix (`--learned-car-prob` included);
    // only the driver, with a sampler seeded for validation, is new.
    let driver = crate::drivers::social_driver(
        &args.social,
        args.inputs_dir(),
        VALIDATION_SEED_BASE,
        "the validation episodes",
    )?;
    Ok((vcfg, driver.map(|(_, policy)| policy)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::ego::args::validation_note;
    use tjunction_core::sim::BetaDist;

    #[derive(clap::Parser)]
    struct Wrap {
        #[command(flatten)]
        args: TrainEgoArgs,
    }

    fn parse(extra: &[&str]) -> TrainEgoArgs {
        use clap::Parser;
        let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/checkpoints");
        let argv = ["train-ego", "--deadlock-steps", "40", "--inputs", shipped];
        Wrap::try_parse_from(argv.iter().chain(extra)).unwrap().args
    }

    /// The training scenario of `args`, as `train_ego` builds it.
    fn training_config(args: &TrainEgoArgs) -> ScenarioConfig {
        super::super::run::training_scenario(args).unwrap().0
    }

    #[test]
    fn validation_episodes_come_from_the_egos_own_training_distribution() {
        // A robust ego: the IDM / learned mix it trained on, learned cars
        // driven by a policy of the validation's own, no deadlock cut.
        let robust = parse(&["--social", "meta", "--social-episode-prob", "0.5"]);
        let train = training_config(&robust);
        assert!(train.social.learned_prob > 0.0 && train.deadlock_steps == 40);
        let (v, policy) = validation_set(&robust, &train).unwrap();
        assert!(policy.is_some(), "learned cars need their driver");
        assert_eq!(v.social, train.social);
        assert_eq!(v.social_episode_prob, 0.5);
        assert_eq!(v.deadlock_steps, 0);
        assert_eq!(
            ScenarioConfig {
                deadlock_steps: 40,
                ..v
            },
            train,
            "nothing else differs"
        );
        assert!(validation_note(&robust).contains("`meta` cars in a share 0.5"));
        // A baseline: IDM traffic, exactly the IDM evaluation scenario.
        let baseline = parse(&[]);
        let train = training_config(&baseline);
        let (v, policy) = validation_set(&baseline, &train).unwrap();
        assert!(policy.is_none());
        assert_eq!(v, idm_eval_config(&train));
        assert_eq!(v.social, ScenarioConfig::default().social);
        assert!(validation_note(&baseline).starts_with("IDM traffic"));
    }

    #[test]
    fn learned_car_prob_and_fail_reward_reach_training_and_validation() {
        let mixed = parse(&["--social", "meta", "--learned-car-prob", "0.7"]);
        let (train, _) = super::super::run::training_scenario(&mixed).unwrap();
        assert_eq!(train.social.learned_prob, 0.7);
        let (v, _) = validation_set(&mixed, &train).unwrap();
        assert_eq!(v.social, train.social);
        assert!(validation_note(&mixed).contains("learned with probability 0.7"));
        // Without it, every car of a learned episode is learned, as before.
        let (plain, _) = super::super::run::training_scenario(&parse(&["--social", "meta"])).unwrap();
        assert_eq!(plain.social.learned_prob, 1.0);
        for bad in [
            &["--social", "meta", "--learned-car-prob", "1.5"][..],
            &["--learned-car-prob", "0.5"],
        ] {
            let err = super::super::run::training_scenario(&parse(bad))
                .err()
                .map(|e| format!("{e:#}"));
            assert!(err.is_some_and(|e| e.contains("--learned-car-prob")), "{bad:?}");
        }
        let (priced, _) = super::super::run::training_scenario(&parse(&["--fail-reward=-15"])).unwrap();
        assert_eq!(priced.reward.fail, -15.0);
        assert_eq!(plain.reward.fail, -3.0, "the paper's failure reward by default");
        let err = super::super::run::training_scenario(&parse(&["--fail-reward", "inf"]))
            .err()
            .map(|e| format!("{e:#}"));
        assert!(err.is_some_and(|e| e.contains("--fail-reward")));
    }

    #[test]
    fn blind_car_prob_reaches_training_and_validation() {
        let blind = parse(&["--social", "meta", "--blind-car-prob", "0.4"]);
        let (train, _) = super::super::run::training_scenario(&blind).unwrap();
        assert_eq!(train.blind_prob, 0.4);
        let (v, _) = validation_set(&blind, &train).unwrap();
        assert_eq!(v.blind_prob, 0.4, "validation keeps the training mix");
        assert!(validation_note(&blind).contains("ignoring the ego with probability 0.4"));
        let (plain, _) = super::super::run::training_scenario(&parse(&["--social", "meta"])).unwrap();
        assert_eq!(plain.blind_prob, 0.0);
        for bad in [
            &["--social", "meta", "--blind-car-prob=-0.1"][..],
            &["--social", "meta", "--blind-car-prob", "1.5"],
            &["--blind-car-prob", "0.5"],
        ] {
            let err = super::super::run::training_scenario(&parse(bad))
                .err()
                .map(|e| format!("{e:#}"));
            assert!(err.is_some_and(|e| e.contains("--blind-car-prob")), "{bad:?}");
        }
    }

    #[test]
    fn social_beta_reaches_training_and_validation() {
        let adv = parse(&["--social", "meta_u-3_3", "--social-beta", "-3,0"]);
        let (train, _) = super::super::run::training_scenario(&adv).unwrap();
        assert_eq!(train.social.beta, BetaDist::Uniform { lo: -3.0, hi: 0.0 });
        let (v, _) = validation_set(&adv, &train).unwrap();
        assert_eq!(v.social.beta, train.social.beta, "validation keeps the training mix");
        assert!(validation_note(&adv).contains("β ~ U[-3, 0]"));
        let (plain, _) = super::super::run::training_scenario(&parse(&["--social", "meta_u-3_3"])).unwrap();
        assert_eq!(
            plain.social.beta,
            BetaDist::Uniform { lo: -3.0, hi: 3.0 },
            "the set's own range by default"
        );
        for bad in [
            &["--social", "meta", "--social-beta", "1,0"][..],
            &["--social", "meta", "--social-beta", "-4,0"],
            &["--social", "a2c_u-1_3", "--social-beta", "-1,0"],
            &["--social-beta", "-1,0"],
            &["--social", "meta", "--social-beta", "-1"],
            &["--social", "meta", "--social-beta", "a,b"],
        ] {
            let err = super::super::run::training_scenario(&parse(bad))
                .err()
                .map(|e| format!("{e:#}"));
            assert!(err.is_some_and(|e| e.contains("--social-beta")), "{bad:?}");
        }
    }
}
