//! The ego checkpoint's manifest: what trained it, on what, how it was
//! selected and evaluated (`write_checkpoint`).

use super::args::{TrainEgoArgs, validation_note};
use super::resume::ResumeMeta;
use super::trainer::EgoTrainer;
use crate::checkpoint;
use crate::train::selection::VALIDATION_SEED_BASE;
use crate::train::shards::effective_shards;
use anyhow::Result;
use tjunction_core::nets::manifest::Manifest;

pub(crate) fn write_checkpoint(
    args: &TrainEgoArgs,
    tr: &EgoTrainer,
    meta: &ResumeMeta,
    evaluation: serde_json::Value,
) -> Result<()> {
    // The label baseline never uses a VAE, whatever `--vae` says.
    let vae_note = if tr.labels.is_some() { "none" } else { args.vae.as_str() };
    let heldout_accuracy = evaluation["heldout_infer_accuracy"].as_f64();
    let manifest = Manifest {
        name: args.name.clone(),
        kind: "ego".into(),
        model: serde_json::to_value(&tr.cfg)?,
        command: checkpoint::command_line(),
        git_rev: checkpoint::git_rev(),
        seed: args.seed,
        samples: meta.samples,
        wall_time_s: meta.wall_time_s,
        evaluation,
        notes: serde_json::json!({
            "social": args.social,
            "social_episode_prob": if args.social == "idm" { serde_json::Value::Null } else { args.social_episode_prob.into() },
            "con_prob": args.con_prob,
            "deadlock_steps": args.deadlock_steps,
            "reward": format!("{:?}", args.reward).to_lowercase(),
            "fail_reward": args.fail_reward,
            "learned_car_prob": args.learned_car_prob,
            "blind_car_prob": args.blind_car_prob,
            "social_beta": args.social_beta,
            "social_beta_from": args.social_beta_from,
            "social_beta_ramp": args.social_beta_from.as_ref().map(|_| args.social_beta_ramp),
            "vae": vae_note,
            "inputs": args.inputs_dir().display().to_string(),
            "traits": trait_notes(args, tr, heldout_accuracy),
            "updates": meta.updates,
            "envs": args.envs,
            "rollout_steps": args.steps,
            "lr": args.ppo.lr,
            "update_threads": args.update_threads,
            "rollout_threads": args.rollout_threads,
            "rollout_shards": effective_shards(args.rollout_shards, args.envs),
            "history": meta.history,
            "selection": if args.select.active() {
                serde_json::json!({
                    "what": "the shipped weights are the candidate with the highest validation score (success less `collision_weight` times the collision rate; then fewest collisions), scored on seeded episodes of the ego's own training distribution from a base that training and the held-out evaluation never use; `evaluation` is of these weights",
                    "distribution": validation_note(args),
                    "from_fraction": args.select.select_from,
                    "every_updates": args.select.select_every,
                    "episodes": args.select.select_episodes,
                    "seed_base": VALIDATION_SEED_BASE,
                    "chosen": meta.selection.best(args.select.select_collision_weight),
                    "collision_weight": args.select.select_collision_weight,
                    "candidates": meta.selection.candidates,
                })
            } else {
                serde_json::Value::Null
            },
            "history_note": "each entry: the update a run started at, and its command; a resumed run restores its worlds, recurrent states and samplers from its resume state and goes on as the run never stopped would",
        }),
    };
    checkpoint::save(&args.checkpoints, &tr.varmap, &manifest)
}

/// The manifest notes on the trait source of a `train-ego` run, with the
/// classifier's accuracy on the held-out evaluation episodes once measured.
fn trait_notes(args: &TrainEgoArgs, tr: &EgoTrainer, heldout_accuracy: Option<f64>) -> serde_json::Value {
    match &tr.labels {
        None => serde_json::json!("vae"),
        Some(l) => serde_json::json!({
            "source": "labels",
            "method": "Ma et al. 2020, separated inference + STGSage (scenario.md §9.6)",
            "training": "the policy sees the TRUE one-hot labels [aggressive, conservative] of every present car",
            "evaluation": "the policy sees the argmax one-hot of the classifier's INFERRED labels (the `infer.*` weights in this checkpoint)",
            "classifier": tr.cfg.labels,
            "sup_lr": args.sup_lr,
            "sup_steps_per_update": l.steps,
            "sup_threads": l.threads,
            "sup_data": "each PPO rollout [T, B], masked NLL over present slots, own Adam",
            "heldout_infer_accuracy": heldout_accuracy,
            "heldout_infer_accuracy_note": "argmax accuracy over every present car at every step of the final evaluation's held-out episodes (null: not evaluated)",
        }),
    }
}
