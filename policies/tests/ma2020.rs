//! The Ma et al. 2020 baseline (`train-ego --traits labels`): the
//! supervised trait classifier learns labelled toy data, a tiny run writes a
//! checkpoint that loads, drives on inferred labels and resumes, and a
//! mismatched or corrupt checkpoint fails with a clear error.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use std::process::Command;
use tjunction_core::agents::{Role, load_policy};
use tjunction_core::nets::init::seeded_init;
use tjunction_core::nets::manifest::Manifest;
use tjunction_core::nets::stg_infer::{KEEP_DIM, StgConfig, StgInference};
use tjunction_core::obs::{EGO_MASK_OFFSET, EGO_NODE_DIM, EGO_NODES_OFFSET, EGO_OBS_DIM};
use tjunction_core::rng::Rng;
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig, World};
use tjunction_policies::train::ego::ma2020::{LabelLearner, LabelRecorder};
use tjunction_policies::train::rollout::Rollout;

/// Toy episodes of `t_len` steps in `b` worlds: each present car keeps its
/// class; a conservative car's (noisy) velocity feature is positive on
/// average and an aggressive car's negative; everything else is noise.
fn toy_batch(rng: &mut Rng, t_len: usize, b: usize, rollout: &mut Rollout, rec: &mut LabelRecorder) {
    let mut present = vec![false; b * MAX_SOCIAL];
    let mut class = vec![0f32; b * MAX_SOCIAL];
    for i in 0..b * MAX_SOCIAL {
        present[i] = rng.bernoulli(0.6);
        class[i] = if rng.bernoulli(0.5) { 1.0 } else { 0.0 };
    }
    for t in 0..t_len {
        for e in 0..b {
            let i = t * b + e;
            let row = &mut rollout.obs[i * EGO_OBS_DIM..(i + 1) * EGO_OBS_DIM];
            row.fill(0.0);
            for v in row[..4].iter_mut() {
                *v = rng.uniform_range(-1.0, 1.0) as f32;
            }
            for k in 0..MAX_SOCIAL {
                let j = e * MAX_SOCIAL + k;
                // Fresh episodes: every node restarts at t = 0.
                rec.keep[i * KEEP_DIM + 1 + k] = if t == 0 { 0.0 } else { 1.0 };
                rec.classes[i * MAX_SOCIAL + k] = if present[j] { class[j] } else { 0.0 };
                if present[j] {
                    let node = &mut row[EGO_NODES_OFFSET + k * EGO_NODE_DIM..EGO_NODES_OFFSET + (k + 1) * EGO_NODE_DIM];
                    for v in node.iter_mut() {
                        *v = rng.uniform_range(-1.0, 1.0) as f32;
                    }
                    let sign = if class[j] > 0.5 { 1.0 } else { -1.0 };
                    node[2] = sign * 0.5 + rng.uniform_range(-0.3, 0.3) as f32;
                    row[EGO_MASK_OFFSET + k] = 1.0;
                }
            }
            rec.keep[i * KEEP_DIM] = if t == 0 { 0.0 } else { 1.0 };
        }
    }
}

#[test]
fn supervised_inference_loss_on_labelled_toy_data_goes_down() {
    let (t_len, b) = (6, 16);
    let vm = VarMap::new();
    let cfg = StgConfig::default();
    let infer = StgInference::new(&cfg, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu).pp("infer")).unwrap();
    seeded_init(&vm, "infer.", 11).unwrap();
    let mut learner = LabelLearner::new(&vm, 1e-2, 1).unwrap();
    let mut rollout = Rollout::new(t_len, b, EGO_OBS_DIM, 0, 1);
    let mut rec = LabelRecorder::new(t_len, b, infer.state_dim());
    let mut rng = Rng::new(3);
    let mut history = Vec::new();
    for _ in 0..80 {
        // A new batch each time: the stats are measured before training on it.
        toy_batch(&mut rng, t_len, b, &mut rollout, &mut rec);
        history.push(learner.update(&infer, &rollout, &mut rec).unwrap());
    }
    let mean = |s: &[tjunction_policies::train::ego::ma2020::SupStats],
                f: fn(&tjunction_policies::train::ego::ma2020::SupStats) -> f32| {
        s.iter().map(f).sum::<f32>() / s.len() as f32
    };
    let (first, last) = (&history[..5], &history[history.len() - 5..]);
    let (l0, l1) = (mean(first, |s| s.loss), mean(last, |s| s.loss));
    let (a0, a1) = (mean(first, |s| s.accuracy), mean(last, |s| s.accuracy));
    assert!(l1 < 0.5 * l0, "loss {l0} → {l1}");
    assert!(a1 > 0.95, "accuracy {a0} → {a1}");
    assert_eq!(learner.opt.t, 80);
}

#[test]
fn the_classifier_update_on_two_threads_matches_one() {
    // An odd env count, so the two parts differ in size and present count.
    let (t_len, b) = (6, 5);
    let cfg = StgConfig::default();
    let learner = |threads: usize| {
        let vm = VarMap::new();
        let infer =
            StgInference::new(&cfg, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu).pp("infer")).unwrap();
        seeded_init(&vm, "infer.", 11).unwrap();
        let mut l = LabelLearner::new(&vm, 1e-2, 1).unwrap();
        l.threads = threads;
        (infer, l)
    };
    let mut rollout = Rollout::new(t_len, b, EGO_OBS_DIM, 0, 1);
    let mut rec = LabelRecorder::new(
        t_len,
        b,
        StgInference::new(&cfg, VarBuilder::from_varmap(&VarMap::new(), DType::F32, &Device::Cpu))
            .unwrap()
            .state_dim(),
    );
    toy_batch(&mut Rng::new(8), t_len, b, &mut rollout, &mut rec);
    // A start state that is not zero, so each part must take its own rows.
    for (i, v) in rec.state0.iter_mut().enumerate() {
        *v = ((i % 7) as f32 - 3.0) * 0.1;
    }
    let run = |threads: usize| {
        let (infer, mut l) = learner(threads);
        let mut r = rec.clone();
        let stats = l.update(&infer, &rollout, &mut r).unwrap();
        (stats, r.next_state().to_vec(), l.opt.state())
    };
    let (s1, next1, m1) = run(1);
    let (s2, next2, m2) = run(2);
    assert!((s1.loss - s2.loss).abs() < 1e-5, "{} vs {}", s1.loss, s2.loss);
    assert_eq!(s1.accuracy, s2.accuracy);
    assert_eq!(next1.len(), next2.len());
    let d = next1
        .iter()
        .zip(&next2)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    assert!(d < 1e-5, "the state after the rollout differs by {d}");
    // Adam's first moments after one step are 0.1 × the (clipped) gradient.
    assert_eq!(m1.len(), m2.len());
    let mut scale = 0f32;
    let mut worst = 0f32;
    for (k, a) in &m1 {
        let a = a.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let c = m2[k].flatten_all().unwrap().to_vec1::<f32>().unwrap();
        for (x, y) in a.iter().zip(&c) {
            scale = scale.max(x.abs());
            worst = worst.max((x - y).abs());
        }
    }
    assert!(scale > 0.0, "no gradient reached the moments");
    assert!(
        worst <= 1e-4 * scale,
        "gradients differ by {worst} (largest moment {scale})"
    );
}

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tjunction-policies"));
    c.env("RAYON_NUM_THREADS", "1");
    c
}

/// A tiny `train-ego --traits labels` run writing checkpoint `m` (the VAE
/// named does not exist: the label baseline must not need one).
fn tiny_label_run(ck: &std::path::Path, samples: &str, extra: &[&str]) -> std::process::Output {
    let mut c = bin();
    c.args([
        "train-ego",
        "--traits",
        "labels",
        "--vae",
        "no_such_vae",
        "--name",
        "m",
        "--envs",
        "4",
        "--steps",
        "8",
        "--hidden",
        "8",
        "--quiet",
        "--samples",
        samples,
    ]);
    c.args(extra).arg("--checkpoints").arg(ck).arg("--reports").arg(ck);
    c.output().unwrap()
}

#[test]
fn a_tiny_label_run_loads_drives_on_inferred_labels_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path();
    let log =
        |o: &std::process::Output| String::from_utf8_lossy(&o.stderr).to_string() + &String::from_utf8_lossy(&o.stdout);
    let out = tiny_label_run(
        ck,
        "64",
        &["--stg-hidden", "6", "--checkpoint-every", "1", "--eval-episodes", "0"],
    );
    assert!(out.status.success(), "{}", log(&out));
    let out = tiny_label_run(
        ck,
        "128",
        &["--stg-hidden", "6", "--checkpoint-every", "1", "--eval-episodes", "3"],
    );
    assert!(out.status.success(), "{}", log(&out));
    assert!(log(&out).contains("resuming `m` from update 2"), "{}", log(&out));
    assert!(log(&out).contains("held-out trait inference accuracy"), "{}", log(&out));

    let text = std::fs::read_to_string(ck.join("m.json")).unwrap();
    let manifest = Manifest::from_json(&text).unwrap();
    assert_eq!(manifest.kind, "ego");
    assert_eq!(manifest.samples, 128);
    assert_eq!(manifest.model["labels"]["hidden"], 6, "{text}");
    assert!(manifest.model["vae"].is_null());
    assert_eq!(manifest.notes["traits"]["source"], "labels");
    let acc = manifest.evaluation["heldout_infer_accuracy"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&acc), "{text}");
    let csv = std::fs::read_to_string(ck.join("m_train.csv")).unwrap();
    assert!(
        csv.lines().next().unwrap().ends_with("sup_loss,infer_accuracy"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");

    // The loader rebuilds it (policy and classifier) and it drives on inferred labels.
    let bytes = std::fs::read(ck.join("m.safetensors")).unwrap();
    let mut ego = load_policy(&manifest, &bytes, Role::Ego).unwrap();
    let mut worlds: Vec<World> = (0..2)
        .map(|s| World::new(ScenarioConfig::default(), s).unwrap())
        .collect();
    let mut a = [0u8; 2];
    for _ in 0..5 {
        ego.act(&worlds, &mut a).unwrap();
        // Label probabilities of the state the ego just acted on.
        for (e, w) in worlds.iter().enumerate() {
            let z = ego.latents(e).unwrap();
            for k in 0..MAX_SOCIAL {
                let p = &z[2 * k..2 * k + 2];
                if w.is_present(k + 1) {
                    assert!((p[0] + p[1] - 1.0).abs() < 1e-4, "{p:?}");
                } else {
                    assert_eq!(p, [0.0, 0.0]);
                }
            }
        }
        for (w, act) in worlds.iter_mut().zip(a) {
            w.step(act, &[0; MAX_SOCIAL]).unwrap();
        }
    }
    // The evaluator loads it through the binary.
    let out = bin()
        .args(["eval", "--ego", "m", "--episodes", "2", "--checkpoints"])
        .arg(ck)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", log(&out));
    assert!(log(&out).contains("success: "), "{}", log(&out));

    // A manifest whose classifier size does not match the weights fails clearly.
    let mut wrong = manifest.clone();
    wrong.model["labels"]["hidden"] = serde_json::json!(7);
    let err = load_policy(&wrong, &bytes, Role::Ego).err().unwrap().to_string();
    assert!(err.contains("infer.") && err.contains("shape"), "{err}");
    // So does a manifest without the classifier (its weights are unexpected) ...
    let mut none = manifest.clone();
    none.model["labels"] = serde_json::Value::Null;
    let err = load_policy(&none, &bytes, Role::Ego).err().unwrap().to_string();
    assert!(err.contains("infer."), "{err}");
    // ... and corrupt bytes.
    let err = load_policy(&manifest, b"garbage", Role::Ego).err().unwrap().to_string();
    assert!(err.contains("not a valid safetensors"), "{err}");
    // A resume state of another model is refused, not misread.
    let out = tiny_label_run(ck, "192", &["--stg-hidden", "5", "--eval-episodes", "0"]);
    assert!(!out.status.success());
    assert!(log(&out).contains("does not match"), "{}", log(&out));
}
