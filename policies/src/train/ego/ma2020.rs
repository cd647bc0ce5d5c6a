//! The Ma et al. 2020 baseline ego (`method.md` §6 step 7, `scenario.md`
//! §9.6): `train-ego --traits labels`. The ego network is the project's ego
//! network unchanged; each social slot's 2-wide trait feature is a one-hot
//! label `[aggressive, conservative]` instead of a VAE latent.
//!
//! - Training rollouts feed the policy the TRUE labels of the world
//!   ([`LabelRecorder`], which also stores what the classifier needs: the
//!   per-step reset flags, the previous ego actions and the classes).
//! - After every PPO update the [`StgInference`] classifier takes a few
//!   supervised steps on the rollout's `[T, B]` ego-observation sequences
//!   ([`LabelLearner`]: masked NLL over present slots, its own Adam). \[M\]
//!   sampled 5-path minibatches from a 5000-path replay buffer; we train on
//!   the fresh on-policy rollout, whole, starting from the classifier's
//!   recurrent state at the rollout start.
//! - That start state is the last state of the previous rollout's first
//!   supervised pass (computed with the weights of that moment, one update
//!   stale), so the collector never runs the classifier.
//! - Evaluation, the app and the cross-evaluation feed the policy the argmax
//!   of the INFERRED labels ([`LearnedEgo`] with `labels` in its config);
//!   [`AccuracyProbe`] measures the classifier's accuracy on the held-out
//!   evaluation episodes.

use crate::eval::episodes::{self as eval, EvalResult};
use crate::train::adam::Adam;
use crate::train::rollout::Rollout;
use crate::train::vars::trainable;
use anyhow::Result;
use candle_core::backprop::GradStore;
use candle_core::{Device, Tensor, Var};
use candle_nn::VarMap;
use std::collections::HashMap;
use tjunction_core::agents::label_tracker::{LABEL_DIM, write_prev_action, write_reset_flags, write_true_labels};
use tjunction_core::agents::{AgentError, LearnedEgo, Policy, Role};
use tjunction_core::nets::stg_infer::{KEEP_DIM, StgInference, label_nll};
use tjunction_core::obs::{EGO_MASK_OFFSET, EGO_NODES, EGO_OBS_DIM};
use tjunction_core::sim::{MAX_SOCIAL, N_ACTIONS, ScenarioConfig, World};

/// Extra training-CSV columns of the label baseline: the classifier's
/// masked NLL and accuracy on each new rollout, before it trains on it.
pub const CSV_COLUMNS: [&str; 2] = ["sup_loss", "infer_accuracy"];

/// Gradient-norm limit of the supervised steps (a guard only: [M] did not clip).
const SUP_MAX_GRAD_NORM: f32 = 5.0;

/// What a rollout records for the label baseline, `[T, B]` time-major like
/// the [`Rollout`] it goes with.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct LabelRecorder {
    t_len: usize,
    b: usize,
    state_dim: usize,
    /// Classifier reset flags `[T·B·13]`.
    pub keep: Vec<f32>,
    /// Previous ego action one-hots `[T·B·3]`.
    pub prev_action: Vec<f32>,
    /// True classes `[T·B·12]` (1.0 conservative).
    pub classes: Vec<f32>,
    /// Classifier state at the rollout start `[B·state_dim]`.
    pub state0: Vec<f32>,
    next_state: Vec<f32>,
    last_action: Vec<Option<u8>>,
    scratch: Vec<f32>,
}

impl LabelRecorder {
    /// The classifier state after the rollout the learner last trained on
    /// (the next rollout starts from it) `[B·state_dim]`.
    pub fn next_state(&self) -> &[f32] {
        &self.next_state
    }

    /// Storage for rollouts of `t_len` steps of `b` worlds and a classifier
    /// with `state_dim` state per world.
    pub fn new(t_len: usize, b: usize, state_dim: usize) -> Self {
        let n = t_len * b;
        Self {
            t_len,
            b,
            state_dim,
            keep: vec![0.0; n * KEEP_DIM],
            prev_action: vec![0.0; n * N_ACTIONS],
            classes: vec![0.0; n * MAX_SOCIAL],
            state0: vec![0.0; b * state_dim],
            next_state: vec![0.0; b * state_dim],
            last_action: vec![None; b],
            scratch: vec![0.0; MAX_SOCIAL],
        }
    }

    /// Starts a rollout: the classifier state carried over from the last one.
    pub fn begin(&mut self) {
        self.state0.copy_from_slice(&self.next_state);
    }

    /// Records step `t` of `worlds` (their current state, before acting)
    /// and writes the true one-hot labels into `extra` (`[B·12·2]`).
    pub fn record(&mut self, t: usize, worlds: &[World], extra: &mut [f32]) -> Result<()> {
        anyhow::ensure!(
            worlds.len() == self.b && t < self.t_len && extra.len() == self.b * LABEL_DIM,
            "label recorder: {} worlds at step {t} do not fit its {}×{} storage",
            worlds.len(),
            self.t_len,
            self.b
        );
        for (e, w) in worlds.iter().enumerate() {
            let i = t * self.b + e;
            write_reset_flags(w, &mut self.keep[i * KEEP_DIM..(i + 1) * KEEP_DIM]);
            write_prev_action(
                w,
                self.last_action[e],
                &mut self.prev_action[i * N_ACTIONS..(i + 1) * N_ACTIONS],
            );
            write_true_labels(
                w,
                &mut extra[e * LABEL_DIM..(e + 1) * LABEL_DIM],
                &mut self.classes[i * MAX_SOCIAL..(i + 1) * MAX_SOCIAL],
            );
        }
        Ok(())
    }

    /// The true one-hot labels of `worlds` (`[B·12·2]`, for the bootstrap values).
    pub fn true_labels(&mut self, worlds: &[World], out: &mut [f32]) {
        for (e, w) in worlds.iter().enumerate() {
            write_true_labels(w, &mut out[e * LABEL_DIM..(e + 1) * LABEL_DIM], &mut self.scratch);
        }
    }

    /// Copies what a shard's recorder recorded (worlds `col0..col0 + shard.b`
    /// of this one) into this recorder; the classifier state stays this one's.
    pub fn scatter_shard(&mut self, shard: &LabelRecorder, col0: usize) {
        use crate::train::rollout::scatter_columns;
        let (t, b, sb) = (self.t_len, self.b, shard.b);
        scatter_columns(&mut self.keep, &shard.keep, t, b, col0, sb, KEEP_DIM);
        scatter_columns(&mut self.prev_action, &shard.prev_action, t, b, col0, sb, N_ACTIONS);
        scatter_columns(&mut self.classes, &shard.classes, t, b, col0, sb, MAX_SOCIAL);
    }

    /// Notes the ego's actions of the step just taken.
    pub fn record_actions(&mut self, actions: &[u8]) {
        for (l, a) in self.last_action.iter_mut().zip(actions) {
            *l = Some(*a);
        }
    }
}

/// Loss and accuracy of one supervised update.
#[derive(Clone, Copy, Debug, Default)]
pub struct SupStats {
    /// Masked NLL before the update's first step.
    pub loss: f32,
    /// Accuracy of the argmax over the rollout's present slots, before the
    /// update (the rollout is new to the classifier).
    pub accuracy: f32,
    /// Masked NLL after the last step's update direction was computed (the
    /// last step's loss).
    pub last_loss: f32,
}

/// The classifier's optimiser and schedule.
#[derive(Debug)]
pub struct LabelLearner {
    /// The classifier's variables (`infer.*`), sorted by name.
    pub vars: Vec<Var>,
    /// Its own Adam.
    pub opt: Adam,
    /// Supervised steps per PPO update.
    pub steps: usize,
    /// Threads of each step: the rollout's envs are split into this many
    /// contiguous parts whose gradients are computed in parallel and summed
    /// in part order (1: the whole rollout on the calling thread). Results
    /// agree up to float rounding across thread counts.
    pub threads: usize,
}

/// One part's share of a supervised step: the gradients of its share of
/// the loss (its NLL sum divided by the whole rollout's present count) and
/// what the statistics need.
struct SupPart {
    grads: Option<GradStore>,
    loss: f32,
    correct: f64,
    last: Tensor,
}

/// The rollout's tensors for the envs `cols` (all of them: the tensors as
/// they are).
struct SupInputs {
    rows: Tensor,
    mask: Tensor,
    prev: Tensor,
    keep: Tensor,
    classes: Tensor,
    s0: Tensor,
}

impl LabelLearner {
    /// The learner of the `infer.*` variables of `varmap` (one thread).
    pub fn new(varmap: &VarMap, lr: f64, steps: usize) -> Result<Self> {
        let vars = trainable(varmap, "infer.")?;
        anyhow::ensure!(!vars.is_empty(), "the model has no trait classifier (`infer.*`)");
        let opt = Adam::new(&vars, lr, 1e-8)?;
        Ok(Self {
            vars,
            opt,
            steps,
            threads: 1,
        })
    }

    /// Supervised steps on `rollout` with the labels of `rec`; stores the
    /// classifier state after the rollout in `rec` for the next one.
    pub fn update(&mut self, infer: &StgInference, rollout: &Rollout, rec: &mut LabelRecorder) -> Result<SupStats> {
        let dev = Device::Cpu;
        let (t_len, b) = (rollout.t_len, rollout.b);
        let n = t_len * b;
        anyhow::ensure!(
            rollout.obs_dim == EGO_OBS_DIM && rec.t_len == t_len && rec.b == b && rec.state_dim == infer.state_dim(),
            "the label recorder does not match the rollout or the classifier"
        );
        let rows = Tensor::from_slice(&rollout.obs, (n, EGO_OBS_DIM), &dev)?;
        let whole = SupInputs {
            mask: rows.narrow(1, EGO_MASK_OFFSET, EGO_NODES)?.contiguous()?,
            rows,
            prev: Tensor::from_slice(&rec.prev_action, (n, N_ACTIONS), &dev)?,
            keep: Tensor::from_slice(&rec.keep, (n, KEEP_DIM), &dev)?,
            classes: Tensor::from_slice(&rec.classes, (n, MAX_SOCIAL), &dev)?,
            s0: Tensor::from_slice(&rec.state0, (b, rec.state_dim), &dev)?,
        };
        // Contiguous env ranges whose sizes differ by at most one.
        let k = self.threads.clamp(1, b.max(1));
        let parts: Vec<SupInputs> = if k == 1 {
            vec![whole]
        } else {
            (0..k)
                .map(|p| {
                    let (lo, hi) = (p * b / k, (p + 1) * b / k);
                    let idx: Vec<u32> = (0..t_len)
                        .flat_map(|t| (lo..hi).map(move |c| (t * b + c) as u32))
                        .collect();
                    let idx = Tensor::from_vec(idx, t_len * (hi - lo), &dev)?;
                    let sel = |x: &Tensor| x.index_select(&idx, 0);
                    Ok(SupInputs {
                        rows: sel(&whole.rows)?,
                        mask: sel(&whole.mask)?,
                        prev: sel(&whole.prev)?,
                        keep: sel(&whole.keep)?,
                        classes: sel(&whole.classes)?,
                        s0: whole.s0.narrow(0, lo, hi - lo)?,
                    })
                })
                .collect::<Result<_>>()?
        };
        // Every part divides by the present slots of the whole rollout.
        let mut count = 0f64;
        for i in 0..n {
            let m = &rollout.obs[i * EGO_OBS_DIM + EGO_MASK_OFFSET..i * EGO_OBS_DIM + EGO_MASK_OFFSET + EGO_NODES];
            count += m.iter().map(|&v| v as f64).sum::<f64>();
        }
        let one = parts.len() == 1;
        let train = self.steps > 0;
        let part_step = |x: &SupInputs| -> Result<SupPart> {
            let (logits, last) = infer.unroll(&x.rows, &x.prev, &x.keep, &x.s0, t_len)?;
            let (loss, correct, part_count) = label_nll(&logits, &x.classes, &x.mask)?;
            // One part: the loss as it is (the single-thread result exactly).
            let loss = if one {
                loss
            } else {
                (loss * (part_count / count.max(1.0)))?
            };
            let value = loss.to_scalar::<f32>()?;
            let grads = if train && value.is_finite() {
                Some(loss.backward()?)
            } else {
                None
            };
            Ok(SupPart {
                grads,
                loss: value,
                correct,
                last,
            })
        };
        let mut stats = SupStats::default();
        for i in 0..self.steps.max(1) {
            let mut outs: Vec<SupPart> = if one {
                vec![part_step(&parts[0])?]
            } else {
                std::thread::scope(|scope| {
                    let handles: Vec<_> = parts[1..].iter().map(|x| scope.spawn(move || part_step(x))).collect();
                    let mut out = vec![part_step(&parts[0])];
                    for h in handles {
                        out.push(
                            h.join()
                                .unwrap_or_else(|_| Err(anyhow::anyhow!("a classifier update thread panicked"))),
                        );
                    }
                    out.into_iter().collect::<Result<Vec<_>>>()
                })?
            };
            let value: f32 = outs.iter().map(|o| o.loss).sum();
            anyhow::ensure!(value.is_finite(), "the trait classifier's loss became {value}");
            if i == 0 {
                let last: Vec<&Tensor> = outs.iter().map(|o| &o.last).collect();
                rec.next_state = Tensor::cat(&last, 0)?.detach().flatten_all()?.to_vec1::<f32>()?;
                stats.loss = value;
                let correct: f64 = outs.iter().map(|o| o.correct).sum();
                stats.accuracy = if count > 0.0 {
                    (correct / count) as f32
                } else {
                    f32::NAN
                };
            }
            stats.last_loss = value;
            if !train {
                break;
            }
            let stores = outs.iter_mut().filter_map(|o| o.grads.take()).collect();
            let mut grads = crate::train::ppo::sum_grads(&self.vars, stores)?;
            self.opt.clip_grad_norm(&self.vars, &mut grads, SUP_MAX_GRAD_NORM)?;
            self.opt.step(&self.vars, &grads)?;
        }
        Ok(stats)
    }

    /// Adds the classifier's variables and Adam moments to a resume state
    /// (`infer.var.{i}`, `infer.adam.m.{i}`, `infer.adam.v.{i}`).
    pub fn save_state(&self, tensors: &mut HashMap<String, Tensor>) {
        for (i, v) in self.vars.iter().enumerate() {
            tensors.insert(format!("infer.var.{i}"), v.as_tensor().clone());
        }
        for (k, t) in self.opt.state() {
            tensors.insert(format!("infer.{k}"), t);
        }
    }

    /// Restores what [`save_state`](Self::save_state) wrote; `adam_t` is
    /// the optimiser's step count.
    pub fn restore_state(&mut self, tensors: &HashMap<String, Tensor>, adam_t: u64) -> Result<()> {
        for (i, v) in self.vars.iter().enumerate() {
            let t = tensors
                .get(&format!("infer.var.{i}"))
                .ok_or_else(|| anyhow::anyhow!("resume state lacks the trait classifier (infer.var.{i})"))?;
            anyhow::ensure!(
                t.dims() == v.dims(),
                "resume state does not match this classifier (infer.var.{i})"
            );
            v.set(t)?;
        }
        let adam: HashMap<String, Tensor> = tensors
            .iter()
            .filter_map(|(k, t)| k.strip_prefix("infer.").map(|s| (s.to_string(), t.clone())))
            .collect();
        self.opt.restore(&adam, adam_t)
    }
}

/// An ego wrapper that counts how often the argmax of the ego's inferred
/// labels (its [`Policy::latents`]) matches the true trait of each present
/// car, in every live world at every step.
pub struct AccuracyProbe<'a> {
    /// The ego being evaluated.
    pub inner: &'a mut LearnedEgo,
    /// Correct predictions.
    pub correct: u64,
    /// Predictions.
    pub total: u64,
}

impl AccuracyProbe<'_> {
    /// The accuracy so far (NaN before any prediction).
    pub fn accuracy(&self) -> f64 {
        if self.total == 0 {
            f64::NAN
        } else {
            self.correct as f64 / self.total as f64
        }
    }
}

impl Policy for AccuracyProbe<'_> {
    fn name(&self) -> &str {
        Policy::name(&*self.inner)
    }

    fn role(&self) -> Role {
        Role::Ego
    }

    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        self.inner.act(worlds, out)?;
        let mut classes = [0f32; MAX_SOCIAL];
        let mut onehot = [0f32; LABEL_DIM];
        for (e, w) in worlds.iter().enumerate() {
            if w.is_done() {
                continue;
            }
            let Some(p) = Policy::latents(&*self.inner, e) else {
                continue;
            };
            write_true_labels(w, &mut onehot, &mut classes);
            for k in 0..MAX_SOCIAL {
                if w.is_present(k + 1) {
                    let pred = if p[2 * k + 1] > p[2 * k] { 1.0 } else { 0.0 };
                    self.total += 1;
                    self.correct += u64::from(pred == classes[k]);
                }
            }
        }
        Ok(())
    }

    fn probs(&self, env: usize, slot: usize) -> Option<[f32; 3]> {
        Policy::probs(&*self.inner, env, slot)
    }

    fn latents(&self, env: usize) -> Option<&[f32]> {
        Policy::latents(&*self.inner, env)
    }
}

/// Greedy evaluation of a label-inferring ego over `episodes` held-out
/// episodes, with the classifier's accuracy on them.
pub fn evaluate_with_accuracy(
    cfg: &ScenarioConfig,
    ego: &mut LearnedEgo,
    episodes: usize,
    seed: u64,
) -> Result<(EvalResult, f64)> {
    let mut probe = AccuracyProbe {
        inner: ego,
        correct: 0,
        total: 0,
    };
    let r = eval::evaluate(cfg, &mut probe, None, episodes, seed, 50, |_| {})?;
    Ok((r, probe.accuracy()))
}
