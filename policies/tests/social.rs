//! The learned social drivers: the KL regulariser's indicator, the per-car
//! recurrent state of `LearnedSocial`, a tiny end-to-end social training
//! run (guides, meta-policy, ablation, A2C, reports, the learned eval sets)
//! and the schemas of the report CSVs.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use tjunction_core::agents::learned_social::{LearnedSocial, SocialNet};
use tjunction_core::agents::{ConstantPolicy, Policy, Role, Sampling};
use tjunction_core::nets::inputs::{social_config, social_inputs};
use tjunction_core::nets::manifest::Manifest;
use tjunction_core::nets::policy_net::{HeadKind, PolicyNet};
use tjunction_core::obs::{SOCIAL_OBS_DIM, social::write_social_obs};
use tjunction_core::sim::{BetaDist, MAX_SOCIAL, ScenarioConfig, SocialMix, World};
use tjunction_policies::checkpoint;
use tjunction_policies::drivers::GUIDE_BETAS;
use tjunction_policies::eval::social_report as reports;
use tjunction_policies::train::rollout::Rollout;
use tjunction_policies::train::social::collect::{GuideMatch, SocialCollector, TEACHER_COLS, Teacher};
use tjunction_policies::train::social::episodes::Credit;
use tjunction_policies::train::social::{self as train, meta};

fn net(heads: HeadKind, seed_scale: f64) -> PolicyNet {
    let vm = VarMap::new();
    let n = PolicyNet::new(
        &social_config(16, heads),
        VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu).pp("policy"),
    )
    .unwrap();
    // Make the heads far from uniform so KLs are clearly non-zero.
    for v in vm.all_vars() {
        let t = (v.as_tensor() * seed_scale).unwrap();
        v.set(&t).unwrap();
    }
    n
}

fn learned_cfg(beta: BetaDist) -> ScenarioConfig {
    ScenarioConfig {
        social: SocialMix {
            learned_prob: 1.0,
            beta,
        },
        ..ScenarioConfig::default()
    }
}

#[test]
fn regulariser_is_zero_far_from_every_guide_and_positive_near_one() {
    let g = GUIDE_BETAS;
    assert_eq!(meta::guide_for(&g, 0.5, 0.1), None);
    assert_eq!(meta::guide_for(&g, 2.75, 0.1), None);
    assert_eq!(meta::guide_for(&g, 1.05, 0.1), Some(2));
    assert_eq!(meta::guide_for(&g, -0.92, 0.1), Some(0));
    let dev = Device::Cpu;
    let logits = Tensor::new(&[[0f32, 0., 0.], [1., 0., -1.]], &dev).unwrap();
    let guide = Tensor::new(&[[0.8f32, 0.1, 0.1], [0.1, 0.1, 0.8]], &dev).unwrap();
    let valid = Tensor::new(&[1f32, 1.], &dev).unwrap();
    let far = Tensor::new(&[0f32, 0.], &dev).unwrap();
    let near = Tensor::new(&[1f32, 0.], &dev).unwrap();
    let zero = meta::regulariser(&logits, &far, &guide, &valid, 2.0, 0.01).unwrap();
    assert_eq!(zero.to_scalar::<f32>().unwrap(), 0.0);
    let pos = meta::regulariser(&logits, &near, &guide, &valid, 2.0, 0.01).unwrap();
    assert!(pos.to_scalar::<f32>().unwrap() > 1e-4);

    // Through a rollout: a teacher within d = 0.1 of the guides records
    // nothing for cars of β = 0.5 and a guide for every car of β = 1.
    let guides = net(
        HeadKind::PerBeta {
            betas: GUIDE_BETAS.to_vec(),
        },
        3.0,
    );
    let student = net(HeadKind::BetaConditioned, 1.0);
    for (beta, expect) in [(0.5, false), (1.0, true)] {
        let teacher = Teacher::new(guides.clone(), GuideMatch::Within(0.1)).unwrap();
        let ego = Box::new(ConstantPolicy::new(Role::Ego, 0).unwrap());
        let mut col = SocialCollector::new(learned_cfg(BetaDist::Fixed(beta)), 2, 16, 3, ego, Some(teacher)).unwrap();
        let xd = col.extra_dim(&HeadKind::BetaConditioned);
        assert_eq!(xd, 1 + TEACHER_COLS);
        let mut r = Rollout::new(6, col.columns(), SOCIAL_OBS_DIM, xd, 16);
        let n = col.collect(&student, &mut r).unwrap();
        assert!(n > 0);
        let n_ex = r.extra.len();
        let weights: Vec<f32> = (0..r.len()).map(|s| r.extra[s * xd + 1]).collect();
        assert_eq!(n_ex, r.len() * xd);
        for s in 0..r.len() {
            let want = if expect { r.valid[s] } else { 0.0 };
            assert_eq!(weights[s], want, "sample {s} at β {beta}");
        }
        // The regulariser on the recorded columns.
        let logits = Tensor::zeros((r.len(), 3), DType::F32, &dev).unwrap();
        let ex = Tensor::from_slice(&r.extra, (r.len(), xd), &dev).unwrap();
        let w = ex.narrow(1, 1, 1).unwrap().squeeze(1).unwrap();
        let gp = ex.narrow(1, 2, 3).unwrap();
        let v = Tensor::from_slice(&r.valid, r.len(), &dev).unwrap();
        let count = r.valid.iter().sum::<f32>().max(1.0) as f64;
        let l = meta::regulariser(&logits, &w, &gp, &v, count, 0.01)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        if expect {
            assert!(l > 0.0, "β {beta}: {l}");
        } else {
            assert_eq!(l, 0.0);
        }
    }
}

#[test]
fn learned_social_resets_a_slots_state_on_spawn() {
    let heads = HeadKind::BetaConditioned;
    let n = net(heads, 2.0);
    let sn = SocialNet {
        beta: None,
        net: n.clone(),
    };
    let mut pol = LearnedSocial::new("t", sn, Sampling::Greedy);
    let mut w = World::new(learned_cfg(BetaDist::Uniform { lo: -1.0, hi: 3.0 }), 11).unwrap();
    let mut ego = ConstantPolicy::new(Role::Ego, 0).unwrap();
    let mut acts = vec![0u8; MAX_SOCIAL];
    let mut ego_act = [0u8; 1];
    let fresh_hidden = |w: &World, slot: usize| -> Vec<f32> {
        let mut row = vec![0f32; SOCIAL_OBS_DIM];
        write_social_obs(w, slot, &mut row).unwrap();
        let dev = Device::Cpu;
        let rows = Tensor::from_vec(row, (1, SOCIAL_OBS_DIM), &dev).unwrap();
        let beta = Tensor::new(&[[w.beta(slot) as f32]], &dev).unwrap();
        let inp = social_inputs(&rows, Some(beta)).unwrap();
        let h0 = Tensor::zeros((1, 16), DType::F32, &dev).unwrap();
        n.step(&inp, &h0)
            .unwrap()
            .hidden
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
    };
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
    let (mut spawned_seen, mut carried_seen) = (false, false);
    for _ in 0..400 {
        let worlds = std::slice::from_ref(&w);
        pol.act(worlds, &mut acts).unwrap();
        for slot in 1..=MAX_SOCIAL {
            if !w.is_present(slot) {
                assert!(pol.probs(0, slot).is_none());
                continue;
            }
            let got = pol.hidden_of(0, slot).unwrap().to_vec();
            let fresh = fresh_hidden(&w, slot);
            if w.step_count() > 0 && w.last_step().spawned[slot] {
                assert!(close(&got, &fresh), "slot {slot} was not reset on spawn");
                spawned_seen = true;
            } else if w.step_count() > 3 && !close(&got, &fresh) {
                carried_seen = true;
            }
        }
        ego.act(std::slice::from_ref(&w), &mut ego_act).unwrap();
        if w.step(ego_act[0], &acts).unwrap().episode_done {
            break;
        }
    }
    assert!(spawned_seen, "no car spawned in the test episode");
    assert!(carried_seen, "the recurrent state was never carried over");
}

fn tiny_common(dir: &std::path::Path) -> train::SocialCommon {
    train::SocialCommon {
        checkpoints: dir.join("ckpt"),
        reports: dir.join("reports"),
        ego: "ego_tiny".into(),
        envs: 2,
        steps: 8,
        hidden: 16,
        seed: 4,
        checkpoint_every: 1,
        update_threads: 2,
        rollout_threads: 2,
        rollout_shards: 2,
        ego_reward: Credit::Present,
        shared_beta_prob: 0.0,
        anti_stall: false,
        fresh: false,
        quiet: true,
    }
}

fn tiny_ego(dir: &std::path::Path) {
    tiny_ego_named(dir, "ego_tiny");
}

fn tiny_ego_named(dir: &std::path::Path, name: &str) {
    let tr = tjunction_policies::train::ego::EgoTrainer::new(16, None, 1e-3).unwrap();
    let m = Manifest {
        name: name.into(),
        kind: "ego".into(),
        model: serde_json::to_value(&tr.cfg).unwrap(),
        command: "test".into(),
        git_rev: String::new(),
        seed: 0,
        samples: 0,
        wall_time_s: 0.0,
        evaluation: serde_json::Value::Null,
        notes: serde_json::Value::Null,
    };
    checkpoint::save(&dir.join("ckpt"), &tr.varmap, &m).unwrap();
}

#[test]
fn tiny_end_to_end_social_training_and_report_schemas() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    tiny_ego(dir);
    let c = tiny_common(dir);
    train::train_social(&train::TrainSocialArgs {
        common: c.clone(),
        guide_samples: 300,
        meta_samples: 300,
        a2c_samples: 100,
        eval_samples: 100,
        meta_seeds: 1,
        select_episodes: 1,
        skip_existing: false,
    })
    .unwrap();
    let ck = dir.join("ckpt");
    for name in [
        "social_guides",
        "social_meta",
        "social_meta_wo_guides",
        "social_a2c_b-3",
        "social_a2c_b3",
    ] {
        let (m, bytes) = checkpoint::read(&ck, name).unwrap();
        assert!(m.samples >= 100, "{name}: {} samples", m.samples);
        assert!(!m.evaluation.is_null(), "{name} has no evaluation");
        assert!(m.wall_time_s > 0.0);
        // Every social checkpoint loads as a social driver and not as an ego.
        assert!(tjunction_core::agents::load_policy(&m, &bytes, Role::Social).is_ok());
        assert!(tjunction_core::agents::load_policy(&m, &bytes, Role::Ego).is_err());
    }
    let (meta_m, _) = checkpoint::read(&ck, "social_meta").unwrap();
    assert_eq!(meta_m.notes["stage"]["w_reg"], 0.01);
    let (wo_m, _) = checkpoint::read(&ck, "social_meta_wo_guides").unwrap();
    assert_eq!(wo_m.notes["stage"]["w_reg"], 0.0);
    let rep = dir.join("reports");
    for (file, header, rows, cols) in [
        ("kl_vs_beta.csv", "beta,kl_meta,kl_meta_wo_guides", 9, 3),
        (
            "reward_vs_beta.csv",
            "beta,reward_meta,reward_meta_wo_guides,reward_meta_ci95,reward_meta_wo_guides_ci95",
            9,
            5,
        ),
        ("speed_vs_beta.csv", "beta,speed_meta,speed_meta_wo_guides", 17, 3),
    ] {
        let text = std::fs::read_to_string(rep.join(file)).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(header), "{file}");
        let body: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
            .collect();
        assert_eq!(body.len(), rows, "{file}");
        assert!(body.iter().all(|r| r.len() == cols && r.iter().all(|v| v.is_finite())));
        assert_eq!(body[0][0], -1.0);
        assert_eq!(body[rows - 1][0], 3.0);
        assert!(rep.join(file.replace(".csv", ".png")).is_file());
    }
    let kl = std::fs::read_to_string(rep.join("kl_vs_beta.csv")).unwrap();
    assert!(
        kl.lines()
            .skip(1)
            .all(|l| l.split(',').skip(1).all(|v| v.parse::<f64>().unwrap() >= 0.0))
    );
    // The learned social sets of the evaluation build and drive.
    for set in tjunction_policies::drivers::SOCIAL_SETS {
        let (mix, mut pol) = tjunction_policies::drivers::social_set(set, &ck, 1).unwrap();
        let cfg = ScenarioConfig {
            social: mix,
            ..ScenarioConfig::default()
        };
        let mut ego = ConstantPolicy::new(Role::Ego, 1).unwrap();
        let r =
            tjunction_policies::eval::episodes::evaluate(&cfg, &mut ego, Some(pol.as_mut()), 2, 9, 2, |_| {}).unwrap();
        assert_eq!(r.episodes, 2);
    }
    assert!(tjunction_policies::drivers::social_set("nope", &ck, 1).is_err());
    // The dial: each driver at each β it has, every car at that β.
    std::fs::copy(ck.join("ego_tiny.json"), ck.join("ego_liu2022.json")).unwrap();
    std::fs::copy(ck.join("ego_tiny.safetensors"), ck.join("ego_liu2022.safetensors")).unwrap();
    let dial_args = tjunction_policies::eval::dial::DialArgs {
        policies: vec!["meta".into(), "a2c".into(), "guides".into()],
        egos: vec!["liu2022".into()],
        betas: vec![-3.0, 0.5, 1.0],
        set: tjunction_policies::eval::episodes::EpisodeSet {
            episodes: 2,
            seed: 5,
            con_prob: 0.75,
        },
        greedy: false,
        causal_hold_short: None,
        jobs: 2,
        checkpoints: ck.clone(),
        reports: rep.clone(),
    };
    tjunction_policies::eval::dial::run(&dial_args).unwrap();
    let text = std::fs::read_to_string(rep.join("dial.csv")).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows[0], "policy,ego,beta,success,collision,timeout");
    let keys: Vec<String> = rows[1..]
        .iter()
        .map(|l| l.split(',').take(3).collect::<Vec<_>>().join(","))
        .collect();
    // A2C has no driver at 0.5, the guides none at -3 or 0.5.
    assert_eq!(
        keys,
        [
            "meta,liu2022,-3",
            "meta,liu2022,0.5",
            "meta,liu2022,1",
            "a2c,liu2022,-3",
            "a2c,liu2022,1",
            "guides,liu2022,1"
        ]
    );
    for l in &rows[1..] {
        let v: Vec<f64> = l.split(',').skip(3).map(|x| x.parse().unwrap()).collect();
        assert!((v.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{l}");
    }
    assert!(rep.join("dial.png").is_file() && rep.join("dial.json").is_file());
    for (policy, beta) in [("meta", -3.0), ("a2c", 1.0), ("guides", 1.0)] {
        let (mix, mut pol) = tjunction_policies::eval::dial::fixed_beta_driver(policy, beta, &ck, 3)
            .unwrap()
            .unwrap();
        assert_eq!(mix.beta, BetaDist::Fixed(beta));
        let mut w = World::new(learned_cfg(mix.beta.clone()), 8).unwrap();
        let mut acts = [0u8; MAX_SOCIAL];
        pol.act(std::slice::from_ref(&w), &mut acts).unwrap();
        w.step(1, &acts).unwrap();
        let present: Vec<usize> = (1..=MAX_SOCIAL).filter(|s| w.is_present(*s)).collect();
        assert!(!present.is_empty());
        assert!(present.iter().all(|s| w.beta(*s) == beta), "{policy} at {beta}");
    }
    // A driver without a checkpoint fails before any episode runs.
    let e = tjunction_policies::eval::dial::run_cells(&tjunction_policies::eval::dial::DialArgs {
        checkpoints: dir.join("nowhere"),
        ..dial_args
    })
    .unwrap_err();
    assert!(format!("{e:#}").contains("social_meta"), "{e:#}");
    // The merging situation has the ego in the crossing and one learned car.
    let (w, slot) = reports::merging_situation(1.0).unwrap();
    assert_eq!(w.social_count(), 1);
    assert!(w.position(0).y > 2.0 && w.position(0).y < 4.0);
    assert!(w.position(slot).x < w.position(0).x);
}

#[test]
fn departed_cars_get_the_rest_of_their_episodes_ego_reward() {
    let n = net(HeadKind::BetaConditioned, 1.0);
    // The same seeded collection, with the ego's reward shared or not: the
    // actions do not depend on rewards, so only the rewards may differ.
    let run = |credit: Credit, beta: f64| {
        let ego = Box::new(ConstantPolicy::new(Role::Ego, 2).unwrap());
        let mut col = SocialCollector::new(learned_cfg(BetaDist::Fixed(beta)), 3, 16, 11, ego, None).unwrap();
        let xd = col.extra_dim(&n.config().heads);
        let mut r = Rollout::new(16, 3 * MAX_SOCIAL, SOCIAL_OBS_DIM, xd, 16);
        let valid = col.collect_episodes(&n, &mut r, 0.99, 0.95, credit).unwrap();
        assert_eq!(valid, r.valid.iter().filter(|v| **v > 0.0).count() as u64);
        // Every column holds samples of a finished episode.
        for j in 0..r.b {
            assert!((0..r.t_len).any(|t| r.valid[t * r.b + j] > 0.0), "column {j} is empty");
        }
        (r, col.shared_credit)
    };
    let (present, none) = run(Credit::Present, 1.0);
    let (shared, credit) = run(Credit::Shared, 1.0);
    assert_eq!(none, 0);
    assert_eq!(present.actions, shared.actions);
    assert_eq!(present.dones, shared.dones);
    let mut changed = 0;
    for i in 0..present.rewards.len() {
        if present.rewards[i] != shared.rewards[i] {
            // Only a departed car's last step takes the rest of the episode.
            assert!(shared.dones[i] == 1.0 && shared.valid[i] == 1.0, "sample {i}");
            changed += 1;
        }
    }
    assert!(credit > 0 && changed > 0, "no car left before its episode ended");
    assert_ne!(present.adv, shared.adv);
    // At β = 0 the ego's reward is worth nothing to a car.
    let (p0, _) = run(Credit::Present, 0.0);
    let (s0, _) = run(Credit::Shared, 0.0);
    assert_eq!(p0.rewards, s0.rewards);
    assert_eq!(p0.adv, s0.adv);
    // An ego without a critic (this constant one) expects nothing: the
    // expected reading credits the departed cars, with 0.
    let (expected, credited) = run(Credit::Expected, 1.0);
    assert!(credited >= credit, "{credited} < {credit}");
    assert_eq!(expected.rewards, present.rewards);
}

#[test]
fn a_social_stage_resumes_from_its_last_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    tiny_ego(dir);
    let c = tiny_common(dir);
    let try_run = |samples: u64, common: &train::SocialCommon| {
        train::train_guides(&train::TrainGuidesArgs {
            common: common.clone(),
            name: "g".into(),
            samples,
            ppo: tjunction_policies::train::ppo_args::SocialPpoArgs::default(),
        })
    };
    let run = |samples: u64, common: &train::SocialCommon| try_run(samples, common).unwrap();
    let ck = dir.join("ckpt");
    let csv = dir.join("reports").join("g_train.csv");
    // A run that stops after its first updates leaves its checkpoint and resume state ("killed").
    let first = run(150, &c);
    let (m1, _) = checkpoint::read(&ck, "g").unwrap();
    let rows1 = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    assert!(ck.join("g.resume.json").is_file() && ck.join("g.resume.safetensors").is_file());
    assert_eq!(m1.notes["updates"].as_u64(), Some(rows1 as u64));
    // The next run goes on from there: its counters, log and history continue the first run's.
    let second = run(450, &c);
    let (m2, _) = checkpoint::read(&ck, "g").unwrap();
    assert!(second.samples >= 450 && second.samples > first.samples);
    assert!(m2.wall_time_s > m1.wall_time_s, "the wall time adds up");
    let rows2 = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    assert_eq!(
        m2.notes["updates"].as_u64(),
        Some(rows2 as u64),
        "one log row per update, across both runs"
    );
    assert!(rows2 > rows1);
    let history = m2.notes["history"].as_array().unwrap();
    assert_eq!(history.len(), 2, "{history:?}");
    assert_eq!(
        history[1][0].as_u64(),
        Some(rows1 as u64),
        "the second run started where the first stopped"
    );
    // A fresh run ignores the state; a state of another model is refused, not silently dropped.
    let fresh = run(
        150,
        &train::SocialCommon {
            fresh: true,
            ..c.clone()
        },
    );
    assert_eq!(
        fresh.samples, first.samples,
        "a fresh run repeats the first, seed for seed"
    );
    let (m3, w3) = checkpoint::read(&ck, "g").unwrap();
    let (_, w1) = {
        let again = tempfile::tempdir().unwrap();
        tiny_ego(again.path());
        let c1 = tiny_common(again.path());
        run(150, &c1);
        checkpoint::read(&again.path().join("ckpt"), "g").unwrap()
    };
    assert_eq!(w3, w1, "a fresh run gives the first run's weights bit for bit");
    assert_eq!(m3.notes["history"].as_array().unwrap().len(), 1);
    let other = try_run(300, &train::SocialCommon { hidden: 8, ..c.clone() }).unwrap_err();
    assert!(format!("{other:#}").contains("--fresh"), "{other:#}");
}

#[test]
fn the_anti_stall_option_reaches_the_cars_reward_and_the_manifest() {
    let train = |anti_stall: bool| {
        let tmp = tempfile::tempdir().unwrap();
        tiny_ego(tmp.path());
        let c = train::SocialCommon {
            anti_stall,
            ..tiny_common(tmp.path())
        };
        train::train_guides(&train::TrainGuidesArgs {
            common: c,
            name: "g".into(),
            samples: 300,
            ppo: tjunction_policies::train::ppo_args::SocialPpoArgs::default(),
        })
        .unwrap();
        checkpoint::read(&tmp.path().join("ckpt"), "g").unwrap()
    };
    let (m_on, w_on) = train(true);
    let (m_off, w_off) = train(false);
    assert_eq!(m_on.notes["anti_stall"], serde_json::json!(true));
    assert_eq!(m_off.notes["anti_stall"], serde_json::json!(false));
    // Same seed, same episodes: only the fines differ, and they move the weights.
    assert_ne!(w_on, w_off, "the term changed nothing the cars learn from");
}

#[test]
fn meta_policy_seeds_train_apart_and_the_validated_best_ships() {
    use tjunction_policies::train::social::seeds;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // The validation dial drives the baseline ego: here a tiny one of that name.
    tiny_ego_named(dir, "ego_liu2022");
    let c = train::SocialCommon {
        ego: "ego_liu2022".into(),
        ..tiny_common(dir)
    };
    let args = train::TrainSocialArgs {
        common: c.clone(),
        guide_samples: 200,
        meta_samples: 200,
        a2c_samples: 50,
        eval_samples: 50,
        meta_seeds: 2,
        select_episodes: 3,
        skip_existing: true,
    };
    train::train_social(&args).unwrap();
    let ck = dir.join("ckpt");
    let rep = dir.join("reports");
    for name in ["social_meta", "social_meta_wo_guides"] {
        let (shipped, bytes) = checkpoint::read(&ck, name).unwrap();
        let choice = &shipped.notes["seed_choice"];
        let scores = choice["seeds"].as_array().unwrap();
        assert_eq!(scores.len(), 2, "{name}");
        // Seed index i trains with --seed + 100·i, in a directory of its own.
        assert_eq!(scores[0]["seed"], c.seed);
        assert_eq!(scores[1]["seed"], c.seed + 100);
        let (m0, b0) = checkpoint::read(&seeds::seed_dir(&ck, 0), name).unwrap();
        let (m1, b1) = checkpoint::read(&seeds::seed_dir(&ck, 1), name).unwrap();
        assert_ne!(m0.seed, m1.seed, "{name}: the seeds share a seed");
        assert_ne!(b0, b1, "{name}: the seeds trained the same weights");
        // The shipped checkpoint is the chosen seed's, byte for byte, and the
        // rule's choice among the noted scores.
        let parsed: Vec<seeds::SeedScore> = scores
            .iter()
            .map(|s| seeds::SeedScore {
                index: s["index"].as_u64().unwrap() as usize,
                seed: s["seed"].as_u64().unwrap(),
                cooperative: s["cooperative"].as_f64().unwrap(),
                adversarial: s["adversarial"].as_f64().unwrap(),
                keeps_adversarial_end: s["keeps_adversarial_end"].as_bool().unwrap(),
            })
            .collect();
        let best = seeds::best(&parsed).unwrap().index;
        assert_eq!(choice["chosen_index"], best);
        assert_eq!(
            bytes,
            [b0, b1][best],
            "{name}: shipped weights are not the chosen seed's"
        );
        assert_eq!(choice["validation"]["seed_base"], seeds::VALIDATION_SEED_BASE);
        assert_eq!(
            std::fs::read(rep.join(format!("{name}_train.csv"))).unwrap(),
            std::fs::read(seeds::seed_dir(&rep, best).join(format!("{name}_train.csv"))).unwrap(),
            "{name}: the shipped curve is not the chosen seed's"
        );
        // Every seed's directory holds the guides it trained from.
        for i in 0..2 {
            assert_eq!(
                checkpoint::read(&seeds::seed_dir(&ck, i), "social_guides").unwrap().1,
                checkpoint::read(&ck, "social_guides").unwrap().1
            );
        }
    }
    // A second run with --skip-existing trains nothing again.
    let before = std::fs::read(ck.join("social_meta.json")).unwrap();
    let seed_before = std::fs::read(seeds::seed_dir(&ck, 1).join("social_meta.json")).unwrap();
    train::train_social(&args).unwrap();
    assert_eq!(std::fs::read(ck.join("social_meta.json")).unwrap(), before);
    assert_eq!(
        std::fs::read(seeds::seed_dir(&ck, 1).join("social_meta.json")).unwrap(),
        seed_before
    );
    // No seeds is a clear error.
    let err = train::train_social(&train::TrainSocialArgs {
        meta_seeds: 0,
        skip_existing: false,
        ..args
    })
    .unwrap_err();
    assert!(format!("{err:#}").contains("--meta-seeds"), "{err:#}");
}
