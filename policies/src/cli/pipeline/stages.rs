//! The pipeline's stages in order ([`stages`]): for each, its title, what
//! marks it done, what it does ([`Job`]) and its expected wall time.

use super::args::{PipelineArgs, defaults, strings};
use super::outputs::{Output, ego_checkpoints, evaluation_checkpoints, manifests, social_checkpoints};
use super::recipes::{Ego, LIU, MA2020, OURS, OURS_U33, OURS_WO_GUIDES, budget};
use crate::drivers::{A2C_BETAS, a2c_name};
use crate::eval::qualitative::QualitativeArgs;
use crate::train::seeds;
use anyhow::Result;
use std::path::PathBuf;

/// What a stage does.
pub(super) enum Job {
    CollectIdm,
    PretrainVae,
    /// Train `Ego` with seed index `usize` into its seed directory, or
    /// straight into the checkpoint directory (`None`: one seed).
    TrainEgo(Ego, Option<usize>),
    /// Ship the best-validated seed of an ego.
    Ship(Ego),
    Social,
    /// The dial check with these egos (short names).
    Dial(&'static [&'static str]),
    CollectMixed,
    PretrainMixed,
    /// The cross-evaluation of the shipped egos (`None`) or of one seed's.
    CrossEval(Option<usize>),
    CrossEvalSeeds,
    Oracle,
    /// `oracle --causal`.
    OracleCausal,
    Qualitative,
}

/// One stage: its name, what marks it done, what it does and its wall time
/// at scale 1 on this machine (for the estimate), measured stage by stage
/// on 2026-12-16 at 7c46c60: the cheap stages whole, the ego stages on 1M
/// samples scaled to their budgets plus their validations and evaluation
/// (`vae_mixed`, `ego_ours_wo_guides` and the figure taken as their twins';
/// the estimate scales the rest by how the finished stages compared); the
/// social stage, the dial stages and the cross-evaluation from the
/// `pipeline` run of 2026-12-16 at 84da082.
pub(super) struct Stage {
    pub(super) title: String,
    pub(super) output: Output,
    pub(super) job: Job,
    pub(super) expected_s: f64,
}

/// The egos of a seed's cross-evaluation (short names).
pub(super) const SEEDED_EGOS: [&str; 3] = ["liu2022", "ours_wo_guides", "ours"];
/// Every ego the pipeline trains: the cross-evaluation of the shipped
/// checkpoints evaluates each one that has a checkpoint.
pub(super) const EGOS: [Ego; 5] = [LIU, OURS, OURS_WO_GUIDES, OURS_U33, MA2020];
/// The egos of the first dial check, with the social drivers.
pub(super) const FIRST_DIAL_EGOS: [&str; 1] = ["liu2022"];
/// The egos of the final dial check.
pub(super) const DIAL_EGOS: [&str; 3] = ["liu2022", "ours_wo_guides", "ours"];

/// Where the IDM windows are collected.
pub(super) fn idm_windows(args: &PipelineArgs) -> PathBuf {
    args.data.join("vae_windows.safetensors")
}

/// Where the mixed windows are collected.
pub(super) fn mixed_windows(args: &PipelineArgs) -> PathBuf {
    args.data.join("vae_mixed_windows.safetensors")
}

/// The social stage's runs and their budgets (agent-samples), scaled.
pub(super) fn social_outputs(scaled: &dyn Fn(u64) -> u64) -> Vec<(String, u64)> {
    let mut v = vec![
        ("social_guides".to_string(), scaled(budget::GUIDES)),
        ("social_meta".to_string(), scaled(budget::META)),
        ("social_meta_wo_guides".to_string(), scaled(budget::META)),
    ];
    v.extend(A2C_BETAS.iter().map(|b| (a2c_name(*b), scaled(budget::A2C))));
    v
}

/// Every stage of a run with `seeds` seeds, in order.
pub(super) fn stages(args: &PipelineArgs, scaled: &dyn Fn(u64) -> u64) -> Result<Vec<Stage>> {
    let mut s = Stages {
        args,
        scaled,
        v: Vec::new(),
    };
    s.training();
    s.evaluation()?;
    Ok(s.v)
}

/// The stage list as it is built.
struct Stages<'a> {
    args: &'a PipelineArgs,
    scaled: &'a dyn Fn(u64) -> u64,
    v: Vec<Stage>,
}

impl Stages<'_> {
    fn push(&mut self, title: String, output: Output, job: Job, expected_s: f64) {
        self.v.push(Stage {
            title,
            output,
            job,
            expected_s,
        })
    }

    /// The training stages of an ego: one per seed, then the choice among them.
    fn ego(&mut self, e: Ego, what: &str, expected_s: f64) {
        let (ck, seeds) = (&self.args.checkpoints, self.args.seeds);
        let target = vec![(e.name.to_string(), (self.scaled)(e.samples))];
        if !(seeds > 1 && e.seeded) {
            let title = format!("train {what} `{}`", e.name);
            let out = Output::Trained(ck.clone(), target);
            self.push(title, out, Job::TrainEgo(e, None), expected_s);
            return;
        }
        let dirs: Vec<_> = (0..seeds).map(|i| seeds::seed_dir(ck, i)).collect();
        for (i, dir) in dirs.into_iter().enumerate() {
            let title = format!(
                "train {what} `{}`, seed {} of {seeds} (--seed {})",
                e.name,
                i + 1,
                seeds::seed_of(e.seed, i)
            );
            let out = Output::Trained(dir, target.clone());
            self.push(title, out, Job::TrainEgo(e, Some(i)), expected_s);
        }
        let title = format!("ship the best-validated seed of `{}`", e.name);
        self.push(title, Output::Shipped(e.name.into(), seeds), Job::Ship(e), 1.0);
    }

    /// Data, the trait VAEs, the social drivers and every ego.
    fn training(&mut self) {
        let args = self.args;
        let ck = &args.checkpoints;
        let scaled = self.scaled;
        let idm_data = idm_windows(args);
        let mixed_data = mixed_windows(args);
        let dial_csv = args.reports.join("dial.csv");
        self.push(
            "collect IDM trait-inference windows".into(),
            Output::FileOr(idm_data.clone(), "vae"),
            Job::CollectIdm,
            2.0,
        );
        self.push(
            "pretrain the trait VAE `vae`".into(),
            Output::Checkpoints(strings(&["vae"])),
            Job::PretrainVae,
            162.0,
        );
        self.ego(LIU, "the baseline ego against IDM traffic:", 545.0);
        self.push(
            "train the social drivers (guides, meta-policy, ablation, A2C) and their reports".into(),
            Output::Trained(ck.clone(), social_outputs(scaled)),
            // Guides 3 M, six meta-policy runs of 24 M and the A2C set at 8 M
            // took 7930 s (2026-12-21); the A2C set at 24 M adds about 7 × 300 s.
            Job::Social,
            10000.0,
        );
        self.push(
            "the dial check of the social drivers with the baseline ego".into(),
            Output::DialWith(
                dial_csv.clone(),
                "liu2022",
                manifests(ck, &evaluation_checkpoints(&FIRST_DIAL_EGOS)),
            ),
            Job::Dial(&FIRST_DIAL_EGOS),
            19.0,
        );
        self.push(
            "collect mixed windows (IDM and meta-policy cars)".into(),
            Output::FileOr(mixed_data.clone(), "vae_mixed"),
            Job::CollectMixed,
            29.0,
        );
        self.push(
            "pretrain the mixed trait VAE `vae_mixed`".into(),
            Output::Checkpoints(strings(&["vae_mixed"])),
            Job::PretrainMixed,
            162.0,
        );
        // 24 M samples with 24 validations: the seven runs of the staged chain
        // of 2026-12-21 took 1398–1788 s (median 1472 s).
        self.ego(OURS, "the robust ego (IDM or meta-policy episodes):", 1470.0);
        self.ego(OURS_WO_GUIDES, "the ablation (IDM or ablation episodes):", 1470.0);
        self.ego(
            OURS_U33,
            "beyond the paper, the robust ego over the whole dial (IDM or meta-policy episodes, β ~ U(−3, 3)):",
            1470.0,
        );
        self.ego(
            MA2020,
            "the Ma et al. 2020 baseline (supervised trait labels, IDM traffic):",
            // The staged chain of 2026-12-21, its classifier on both cores.
            1110.0,
        );
    }

    /// The evaluations and figures of the trained checkpoints.
    fn evaluation(&mut self) -> Result<()> {
        let args = self.args;
        let ck = &args.checkpoints;
        let seeds = args.seeds;
        let multi = seeds > 1;
        let dial_csv = args.reports.join("dial.csv");
        self.push(
            "the ceiling of every social set (a clairvoyant planning ego)".into(),
            Output::Report(args.reports.join("oracle.csv"), manifests(ck, &social_checkpoints())),
            Job::Oracle,
            // 500 episodes per set: 349 s on the two cores, 2026-12-24 (100
            // episodes: 77 s in the staged chain of 2026-12-21).
            350.0,
        );
        self.push(
            "cross-evaluation (5 egos × 6 social sets)".into(),
            Output::Report(args.reports.join("cross_eval.csv"), {
                let mut inputs = manifests(ck, &EGOS.map(|e| e.name));
                inputs.extend(manifests(ck, &evaluation_checkpoints::<&str>(&[])));
                inputs
            }),
            Job::CrossEval(None),
            43.0,
        );
        if multi {
            for i in 0..seeds {
                self.push(
                    format!(
                        "cross-evaluation of seed {} of {seeds} ({})",
                        i + 1,
                        SEEDED_EGOS.join(",")
                    ),
                    Output::Report(seeds::seed_dir(&args.reports, i).join("cross_eval.csv"), {
                        // The seed's egos from its directory, the rest shipped.
                        let mut inputs = manifests(&seeds::seed_dir(ck, i), &ego_checkpoints(&SEEDED_EGOS));
                        inputs.extend(manifests(ck, &evaluation_checkpoints::<&str>(&[])));
                        inputs
                    }),
                    Job::CrossEval(Some(i)),
                    33.0,
                );
            }
            self.push(
                format!("the cross-evaluation over {seeds} seeds (mean and spread)"),
                Output::Report(
                    args.reports.join("cross_eval_seeds.csv"),
                    (0..seeds)
                        .map(|i| seeds::seed_dir(&args.reports, i).join("cross_eval.csv"))
                        .collect(),
                ),
                Job::CrossEvalSeeds,
                2.0,
            );
        }
        self.push(
            "qualitative figure".into(),
            Output::Report(
                args.reports.join("qualitative.png"),
                // The egos `qualitative` draws by default, as its stage runs it.
                manifests(ck, &evaluation_checkpoints(&defaults::<QualitativeArgs>(&[])?.egos)),
            ),
            Job::Qualitative,
            10.0,
        );
        self.push(
            "the dial check with the baseline and the robust egos".into(),
            Output::DialWith(dial_csv, "ours", manifests(ck, &evaluation_checkpoints(&DIAL_EGOS))),
            Job::Dial(&DIAL_EGOS),
            110.0,
        );
        self.push(
            "the causal planner on every social set (knows the drivers, not their draws)".into(),
            Output::Report(
                args.reports.join("oracle_causal.json"),
                manifests(ck, &social_checkpoints()),
            ),
            Job::OracleCausal,
            CAUSAL_ESTIMATE_S,
        );
        Ok(())
    }
}

/// The causal planner's stage at scale 1 (s): 500 episodes of each set,
/// the sets in table order on a work queue of the two cores. From the CPU
/// seconds of each set's 500-episode run holding short (2026-12-25, the
/// record `causal-hold-short-2026-12-25`: Meta-RL 1223, Meta-RL-w/o-g 1178,
/// A2C-U{−1,3} 2389, Meta-RL-U(−3,3) 1468, A2C-U{−3,3} 2315) and IDM's
/// (69, `idm-standing-2026-12-24`): one core runs IDM, the ablation's set,
/// Meta-RL-U(−3,3) and A2C-U{−3,3}, the other Meta-RL and A2C-U{−1,3}, and
/// the first ends last.
pub(super) const CAUSAL_ESTIMATE_S: f64 = 69.0 + 1178.0 + 1468.0 + 2315.0;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use std::path::Path;

    #[test]
    fn every_report_stage_names_inputs_and_the_final_cross_evaluation_reads_the_shipped_egos() {
        let args = PipelineArgs {
            force: false,
            checkpoints: "ck".into(),
            reports: "rp".into(),
            data: "data".into(),
            scale: 1.0,
            seeds: 3,
            dry_run: true,
        };
        let stages = stages(&args, &|n| n).unwrap();
        let inputs_of = |file: &str| -> Vec<PathBuf> {
            stages
                .iter()
                .find_map(|s| match &s.output {
                    Output::Report(f, i) if f == &Path::new("rp").join(file) => Some(i.clone()),
                    _ => None,
                })
                .unwrap()
        };
        for s in &stages {
            if let Output::Report(_, i) | Output::DialWith(_, _, i) = &s.output {
                assert!(!i.is_empty(), "{} has no inputs", s.title);
            }
        }
        let shipped = inputs_of("cross_eval.csv");
        assert!(shipped.contains(&PathBuf::from("ck/ego_ours.json")));
        assert!(shipped.contains(&PathBuf::from("ck/social_a2c_b-3.json")));
        let seed1 = inputs_of("seeds/s1/cross_eval.csv");
        assert!(seed1.contains(&PathBuf::from("ck/seeds/s1/ego_ours.json")));
        assert!(!seed1.contains(&PathBuf::from("ck/ego_ours.json")));
        // The ceiling depends on the social drivers only: a retrained ego
        // does not redo its ten minutes.
        let oracle = inputs_of("oracle.csv");
        assert!(
            oracle.iter().all(|p| p.to_string_lossy().starts_with("ck/social_")),
            "{oracle:?}"
        );
    }
}
