//! The learning stack on problems with known answers: PPO learns a
//! contextual bandit's optimal actions, and checkpoints round-trip.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use tjunction_core::agents::{EgoModelConfig, LearnedEgo, Policy, Role, Sampling, load_policy};
use tjunction_core::nets::checkpoint;
use tjunction_core::nets::inputs::{LATENT_DIM, ego_config, ego_inputs};
use tjunction_core::nets::manifest::Manifest;
use tjunction_core::nets::policy_net::PolicyNet;
use tjunction_core::obs::EGO_OBS_DIM;
use tjunction_core::rng::Rng;
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig, World};
use tjunction_policies::train::adam::Adam;
use tjunction_policies::train::ego::EgoTrainer;
use tjunction_policies::train::ppo::{self, PpoConfig};
use tjunction_policies::train::rollout::Rollout;
use tjunction_policies::train::vars::trainable;

/// A contextual bandit in the ego's observation layout: the best action is 2
/// when the first feature is positive and 0 otherwise (reward 1, else 0);
/// every episode lasts one step.
#[test]
fn ppo_learns_a_contextual_bandit() {
    let dev = Device::Cpu;
    let varmap = VarMap::new();
    let cfg = ego_config(16);
    let net = PolicyNet::new(&cfg, VarBuilder::from_varmap(&varmap, DType::F32, &dev).pp("policy")).unwrap();
    let vars = trainable(&varmap, "policy.").unwrap();
    let mut opt = Adam::new(&vars, 3e-3, 1e-5).unwrap();
    let ppo_cfg = PpoConfig {
        entropy_coef: 0.0,
        ..PpoConfig::default()
    };
    let (t_len, b) = (4, 32);
    let mut rng = Rng::new(5);
    let mut rollout = Rollout::new(t_len, b, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, 16);
    let inputs = |o: &Tensor, e: &Tensor| ego_inputs(o, e);
    let accuracy = |net: &PolicyNet, rollout: &Rollout| -> f32 {
        let n = rollout.len();
        let o = Tensor::from_slice(&rollout.obs, (n, EGO_OBS_DIM), &dev).unwrap();
        let e = Tensor::from_slice(&rollout.extra, (n, MAX_SOCIAL * LATENT_DIM), &dev).unwrap();
        let h = Tensor::zeros((n, 16), DType::F32, &dev).unwrap();
        let out = net.step(&inputs(&o, &e).unwrap(), &h).unwrap();
        let best = out.logits.argmax(1).unwrap().to_vec1::<u32>().unwrap();
        let good = (0..n)
            .filter(|&i| best[i] == if rollout.obs[i * EGO_OBS_DIM] > 0.0 { 2 } else { 0 })
            .count();
        good as f32 / n as f32
    };
    let mut first = None;
    for _ in 0..40 {
        for v in rollout.obs.iter_mut() {
            *v = rng.uniform_range(-1.0, 1.0) as f32;
        }
        let n = rollout.len();
        let o = Tensor::from_slice(&rollout.obs, (n, EGO_OBS_DIM), &dev).unwrap();
        let e = Tensor::from_slice(&rollout.extra, (n, MAX_SOCIAL * LATENT_DIM), &dev).unwrap();
        let h = Tensor::zeros((n, 16), DType::F32, &dev).unwrap();
        let out = net.step(&inputs(&o, &e).unwrap(), &h).unwrap();
        let probs = candle_nn::ops::softmax_last_dim(&out.logits)
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        let values = out.values.to_vec1::<f32>().unwrap();
        first.get_or_insert_with(|| accuracy(&net, &rollout));
        for i in 0..n {
            let a = Sampling::Sample(Rng::new(rng.next_u64())).pick(&probs[i]) as u32;
            let best = if rollout.obs[i * EGO_OBS_DIM] > 0.0 { 2 } else { 0 };
            rollout.actions[i] = a;
            rollout.logp[i] = probs[i][a as usize].ln();
            rollout.values[i] = values[i];
            rollout.rewards[i] = (a == best) as u8 as f32;
            rollout.dones[i] = 1.0;
            rollout.keep[i] = 0.0;
        }
        rollout.compute_gae(0.99, 0.95);
        ppo::update(&net, &vars, &mut opt, &rollout, &ppo_cfg, &inputs, None, &mut rng).unwrap();
    }
    let acc = accuracy(&net, &rollout);
    assert!(
        first.unwrap() < 0.7,
        "the untrained policy should not already be right ({first:?})"
    );
    assert!(acc > 0.95, "PPO should learn the bandit, accuracy {acc}");
}

fn worlds(n: usize) -> Vec<World> {
    (0..n)
        .map(|k| World::new(ScenarioConfig::default(), 100 + k as u64).unwrap())
        .collect()
}

fn manifest(cfg: &EgoModelConfig) -> Manifest {
    Manifest {
        name: "test_ego".into(),
        kind: "ego".into(),
        model: serde_json::to_value(cfg).unwrap(),
        command: "test".into(),
        git_rev: String::new(),
        seed: 0,
        samples: 0,
        wall_time_s: 0.0,
        evaluation: serde_json::Value::Null,
        notes: serde_json::Value::Null,
    }
}

#[test]
fn checkpoint_round_trip_gives_bit_identical_actions() {
    let tr = EgoTrainer::new(16, None, 1e-3).unwrap();
    let bytes = checkpoint::to_bytes(&tr.varmap).unwrap();
    let mut a = LearnedEgo::from_model("a", tr.cfg.clone(), tr.model.clone(), Sampling::Greedy);
    let mut b = load_policy(&manifest(&tr.cfg), &bytes, Role::Ego).unwrap();
    let mut ws = worlds(3);
    for _ in 0..60 {
        let (mut xa, mut xb) = ([0u8; 3], [0u8; 3]);
        a.act(&ws, &mut xa).unwrap();
        b.act(&ws, &mut xb).unwrap();
        assert_eq!(xa, xb);
        for e in 0..3 {
            assert_eq!(
                a.probs(e, 0).unwrap().map(f32::to_bits),
                b.probs(e, 0).unwrap().map(f32::to_bits)
            );
        }
        for (w, act) in ws.iter_mut().zip(xa) {
            if !w.is_done() {
                w.step(act, &[0; MAX_SOCIAL]).unwrap();
            }
        }
    }
}

#[test]
fn corrupt_or_mismatched_checkpoints_give_clear_errors() {
    let tr = EgoTrainer::new(16, None, 1e-3).unwrap();
    let bytes = checkpoint::to_bytes(&tr.varmap).unwrap();
    let err = load_policy(&manifest(&tr.cfg), b"not a checkpoint", Role::Ego)
        .err()
        .unwrap();
    assert!(err.to_string().contains("not a valid safetensors"), "{err}");
    let mut truncated = bytes.clone();
    truncated.truncate(bytes.len() - 100);
    assert!(load_policy(&manifest(&tr.cfg), &truncated, Role::Ego).is_err());
    // The manifest says hidden 32, the weights are hidden 16.
    let mut other = tr.cfg.clone();
    other.policy = ego_config(32);
    let err = load_policy(&manifest(&other), &bytes, Role::Ego).err().unwrap();
    assert!(err.to_string().contains("shape"), "{err}");
    // An unknown kind, and an ego used as a social driver.
    let mut m = manifest(&tr.cfg);
    m.kind = "teleporter".into();
    assert!(
        load_policy(&m, &bytes, Role::Ego)
            .err()
            .unwrap()
            .to_string()
            .contains("unknown checkpoint kind")
    );
    assert!(load_policy(&manifest(&tr.cfg), &bytes, Role::Social).is_err());
    // A manifest whose model description is garbage.
    let mut m = manifest(&tr.cfg);
    m.model = serde_json::json!({"policy": 3});
    assert!(
        load_policy(&m, &bytes, Role::Ego)
            .err()
            .unwrap()
            .to_string()
            .contains("manifest")
    );
}
