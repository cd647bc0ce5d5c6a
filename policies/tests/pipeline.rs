//! The whole training pipeline at a tiny scale, through the binary: it
//! collects windows, pretrains the VAE, trains and evaluates the egos (two
//! seeds of each seeded ego, the best-validated one shipped), writes
//! checkpoints with manifests, merges the cross-evaluation over seeds,
//! resumes a run killed midway, skips finished stages on a second run, and
//! the `eval` subcommand loads the result.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use std::process::{Command, Stdio};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tjunction-policies"));
    c.env("RAYON_NUM_THREADS", "1");
    c
}

#[test]
fn tiny_pipeline_trains_evaluates_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("checkpoints");
    let rp = dir.path().join("reports");
    let data = dir.path().join("data");
    let args = |extra: &[&str]| {
        let mut v: Vec<String> = vec![
            "pipeline".into(),
            "--scale".into(),
            "0.001".into(),
            "--seeds".into(),
            "2".into(),
        ];
        for (k, p) in [("--checkpoints", &ck), ("--reports", &rp), ("--data", &data)] {
            v.push(k.into());
            v.push(p.display().to_string());
        }
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    // Killed in the middle of a robust ego's run (the first seed of
    // `ego_ours`): the next run resumes that run instead of starting over.
    let s0 = ck.join("seeds").join("s0");
    let state = s0.join("ego_ours.resume.json");
    let mut killed = bin()
        .args(args(&[]))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    while !state.is_file() {
        assert!(
            killed.try_wait().unwrap().is_none(),
            "the pipeline ended before `ego_ours` started"
        );
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    killed.kill().unwrap();
    killed.wait().unwrap();
    let cut: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    let cut_at = cut["updates"].as_u64().unwrap();
    assert!(cut["samples"].as_u64().unwrap() < 24_000, "killed too late: {cut}");

    let out = bin().args(args(&[])).output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{log}");
    assert!(
        log.contains(&format!("resuming `ego_ours` from update {cut_at} ")),
        "the killed run was not resumed:\n{log}"
    );
    // Every other seeded ego starts over: none was cut off.
    assert_eq!(log.matches("resuming `").count(), 1, "{log}");
    let resumed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s0.join("ego_ours.json")).unwrap()).unwrap();
    let history = resumed["notes"]["history"].as_array().unwrap();
    assert_eq!(history.len(), 2, "{resumed}");
    assert_eq!(history[1][0].as_u64(), Some(cut_at));
    for name in [
        "vae",
        "ego_liu2022",
        "social_guides",
        "social_meta",
        "social_meta_wo_guides",
        "social_a2c_b-3",
        "vae_mixed",
        "ego_ours",
        "ego_ours_wo_guides",
        "ego_ours_u-3_3",
        "ego_ma2020",
    ] {
        let manifest = std::fs::read_to_string(ck.join(format!("{name}.json"))).unwrap();
        let m: serde_json::Value = serde_json::from_str(&manifest).unwrap();
        assert!(m["samples"].as_u64().unwrap() > 0, "{name}: {m}");
        assert!(m["wall_time_s"].as_f64().unwrap() > 0.0);
        assert!(m["command"].as_str().unwrap().contains("pipeline"));
        assert!(ck.join(format!("{name}.safetensors")).is_file());
    }
    let ego: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ck.join("ego_liu2022.json")).unwrap()).unwrap();
    assert!(ego["evaluation"]["result"]["success"]["p"].is_number(), "{ego}");
    assert!(rp.join("ego_liu2022_train.csv").is_file() && rp.join("ego_liu2022_train.png").is_file());
    let ours: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ck.join("ego_ours.json")).unwrap()).unwrap();
    assert_eq!(ours["notes"]["social"], "meta");
    assert_eq!(ours["notes"]["vae"], "vae_mixed");
    // The meta-policy and its ablation ship the validated best of their
    // seeds, trained with the anti-stall term.
    for name in ["social_meta", "social_meta_wo_guides"] {
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(ck.join(format!("{name}.json"))).unwrap()).unwrap();
        assert_eq!(
            m["notes"]["seed_choice"]["seeds"].as_array().map(Vec::len),
            Some(3),
            "{name}: {m}"
        );
        assert_eq!(m["notes"]["anti_stall"], true, "{name}");
        assert!(ck.join("social-seeds/s2").join(format!("{name}.safetensors")).is_file());
    }
    for f in [
        "vae_mixed_separation.csv",
        "kl_vs_beta.csv",
        "reward_vs_beta.csv",
        "speed_vs_beta.csv",
        "cross_eval.csv",
        "cross_eval.png",
        "qualitative.png",
        "dial.csv",
        "dial.json",
        "dial.png",
        "oracle.csv",
        "oracle.json",
        "oracle_causal.json",
    ] {
        assert!(rp.join(f).is_file(), "{f} missing");
    }
    let table = std::fs::read_to_string(rp.join("cross_eval.csv")).unwrap();
    assert_eq!(table.lines().next(), Some("ego,social,success,collision,timeout,ood"));
    assert_eq!(table.lines().count(), 1 + 5 * 6, "{table}");
    assert!(table.contains("ours,meta,") && table.contains("liu2022,a2c_u-3_3,"));
    let ood = |ego: &str, set: &str| {
        let row = table.lines().find(|l| l.starts_with(&format!("{ego},{set},"))).unwrap();
        row.ends_with(",1")
    };
    assert!(!ood("ours", "meta") && !ood("ours", "idm") && ood("ours", "a2c_u-1_3"));
    assert!(ood("liu2022", "meta") && !ood("liu2022", "idm"));
    assert!(ood("ma2020", "meta") && !ood("ma2020", "idm"));
    // The variant trained among meta_u-3_3 cars has met meta's too.
    assert!(!ood("ours_u-3_3", "meta_u-3_3") && !ood("ours_u-3_3", "meta") && ood("ours_u-3_3", "meta_wo_guides"));
    assert!(ood("ours", "meta_u-3_3"));
    // The dial: the three learned drivers at every integer β, for the
    // baseline and both robust egos (the last dial stage).
    let dial = std::fs::read_to_string(rp.join("dial.csv")).unwrap();
    assert_eq!(dial.lines().next(), Some("policy,ego,beta,success,collision,timeout"));
    assert_eq!(dial.lines().count(), 1 + 3 * 3 * 7, "{dial}");
    for row in ["meta,liu2022,-3,", "a2c,ours,3,", "meta_wo_guides,ours_wo_guides,0,"] {
        assert!(dial.contains(row), "{row} missing:\n{dial}");
    }

    // Seeds: every seeded ego trained twice, in directories of their own,
    // with seeds base + 100·i, validated on its own training distribution;
    // the shipped one is the better-validated seed, bit for bit.
    let manifest = |dir: &std::path::Path, name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap()).unwrap()
    };
    for (name, base) in [("ego_liu2022", 50), ("ego_ours_wo_guides", 51), ("ego_ours", 51)] {
        let mut scores = Vec::new();
        for i in 0..2u64 {
            let dir = ck.join("seeds").join(format!("s{i}"));
            let m = manifest(&dir, name);
            assert_eq!(m["seed"].as_u64(), Some(base + 100 * i), "{name} s{i}");
            let sel = &m["notes"]["selection"];
            let dist = sel["distribution"].as_str().unwrap();
            if name == "ego_liu2022" {
                assert!(dist.starts_with("IDM traffic"), "{dist}");
            } else {
                assert!(dist.contains("learned `meta"), "{dist}");
            }
            let c = &sel["chosen"];
            scores.push((c["success"].as_f64().unwrap(), -c["collision"].as_f64().unwrap()));
            assert!(
                rp.join("seeds")
                    .join(format!("s{i}"))
                    .join(format!("{name}_train.csv"))
                    .is_file()
            );
        }
        let best = if scores[1] > scores[0] { 1 } else { 0 };
        let shipped = manifest(&ck, name);
        assert_eq!(
            shipped["notes"]["seed_choice"]["chosen_index"], best,
            "{name}: {shipped}"
        );
        assert_eq!(shipped["seed"].as_u64(), Some(base + 100 * best as u64));
        let bytes = |d: &std::path::Path| std::fs::read(d.join(format!("{name}.safetensors"))).unwrap();
        assert_eq!(bytes(&ck), bytes(&ck.join("seeds").join(format!("s{best}"))));
    }
    let seeds_csv = std::fs::read_to_string(rp.join("cross_eval_seeds.csv")).unwrap();
    assert_eq!(
        seeds_csv.lines().next(),
        Some("ego,social,seed,success,collision,timeout,ood")
    );
    assert_eq!(seeds_csv.lines().count(), 1 + 3 * 6 * 2, "{seeds_csv}");
    assert!(seeds_csv.contains("ours,meta,1,") && seeds_csv.contains("liu2022,idm,0,"));
    let summary = std::fs::read_to_string(rp.join("cross_eval_seeds_summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 1 + 3 * 6, "{summary}");
    assert!(
        summary.lines().skip(1).all(|l| l.split(',').nth(2) == Some("2")),
        "{summary}"
    );
    assert!(rp.join("cross_eval_seeds.png").is_file());

    // A second run finds everything done.
    let out = bin().args(args(&[])).output().unwrap();
    assert!(out.status.success());
    let log = String::from_utf8_lossy(&out.stderr);
    assert_eq!(log.matches("skipped").count(), 25, "every stage skipped:\n{log}");

    // The evaluator loads the checkpoint; its last line has the fixed format.
    let out = bin()
        .args(["eval", "--ego", "ego_liu2022", "--episodes", "4", "--checkpoints"])
        .arg(&ck)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap();
    assert!(
        last.starts_with("success: ") && last.contains(" collision: ") && last.contains(" timeout: "),
        "{last}"
    );

    // A corrupt checkpoint gives a clear error, not a panic.
    std::fs::write(ck.join("ego_liu2022.safetensors"), b"garbage").unwrap();
    let out = bin()
        .args(["eval", "--ego", "ego_liu2022", "--episodes", "2", "--checkpoints"])
        .arg(&ck)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not a valid safetensors") && !err.contains("panicked"),
        "{err}"
    );
}

/// A tiny `train-ego` run (no VAE, 4 envs × 8 steps, hidden 8) writing
/// checkpoint `e` into `ck` and its curves into `rp`.
fn tiny_train_ego(ck: &std::path::Path, rp: &std::path::Path, samples: &str, extra: &[&str]) -> std::process::Output {
    let mut c = bin();
    c.args([
        "train-ego",
        "--vae",
        "none",
        "--name",
        "e",
        "--envs",
        "4",
        "--steps",
        "8",
        "--hidden",
        "8",
    ]);
    c.args(["--eval-episodes", "0", "--quiet", "--samples", samples]);
    c.args(extra).arg("--checkpoints").arg(ck).arg("--reports").arg(rp);
    c.output().unwrap()
}

#[test]
fn a_killed_run_resumes_from_its_last_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("ck");
    let rp = dir.path().join("rp");
    let run = |samples: &str, extra: &[&str]| {
        tiny_train_ego(&ck, &rp, samples, &[&["--checkpoint-every", "1"], extra].concat())
    };
    // "Kill" after 3 updates: a run that stops there leaves its checkpoint and resume state.
    assert!(run("96", &[]).status.success());
    let out = run("192", &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("resuming `e` from update 3"));
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(ck.join("e.json")).unwrap()).unwrap();
    assert_eq!(m["samples"].as_u64(), Some(192));
    let csv = std::fs::read_to_string(rp.join("e_train.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6, "one header and one row per update:\n{csv}");
}

#[test]
fn training_is_reproducible_from_its_seed() {
    let dir = tempfile::tempdir().unwrap();
    let run = |sub: &str, seed: &str| {
        let ck = dir.path().join(sub);
        assert!(tiny_train_ego(&ck, &ck, "96", &["--seed", seed]).status.success());
        std::fs::read(ck.join("e.safetensors")).unwrap()
    };
    let (a, b, c) = (run("a", "7"), run("b", "7"), run("c", "8"));
    assert_eq!(a, b, "same seed, same weights bit for bit");
    assert_ne!(a, c, "another seed, other weights");
}

#[test]
fn the_robust_ego_trains_among_learned_social_cars() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("ck");
    std::fs::create_dir_all(&ck).unwrap();
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("checkpoints");
    for f in ["social_meta.safetensors", "social_meta.json"] {
        std::fs::copy(shipped.join(f), ck.join(f)).unwrap();
    }
    let out = tiny_train_ego(&ck, &ck, "64", &["--social", "meta", "--social-episode-prob", "0.5"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(ck.join("e.json")).unwrap()).unwrap();
    assert_eq!(m["notes"]["social"], "meta");
    assert_eq!(m["notes"]["social_episode_prob"], 0.5);

    let bad = tiny_train_ego(&ck, &ck, "64", &["--social", "nobody", "--fresh"]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("unknown social set `nobody`"), "{err}");
    let bad = tiny_train_ego(
        &ck,
        &ck,
        "64",
        &["--social", "meta", "--social-episode-prob", "2", "--fresh"],
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("social_episode_prob"));
}

/// The `policy.*` tensors of a checkpoint in name order, as the trainer's
/// variable list orders them.
fn policy_tensors(bytes: &[u8]) -> Vec<Vec<u8>> {
    let st = safetensors::SafeTensors::deserialize(bytes).unwrap();
    let mut names: Vec<String> = st
        .names()
        .into_iter()
        .filter(|n| n.starts_with("policy."))
        .map(str::to_string)
        .collect();
    names.sort();
    names.iter().map(|n| st.tensor(n).unwrap().data().to_vec()).collect()
}

#[test]
fn selection_ships_the_best_validated_weights() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("ck");
    let select = ["--select-from", "0.25", "--select-every", "2", "--select-episodes", "6"];
    // 8 updates of 32 samples: candidates after updates 2, 4, 6 and 8.
    let out = tiny_train_ego(&ck, &ck, "256", &select);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(ck.join("e.json")).unwrap()).unwrap();
    assert_eq!(
        m["samples"].as_u64(),
        Some(256),
        "the manifest counts what the run trained"
    );
    let sel = &m["notes"]["selection"];
    let cands = sel["candidates"].as_array().unwrap();
    let updates: Vec<u64> = cands.iter().map(|c| c["updates"].as_u64().unwrap()).collect();
    assert_eq!(updates, vec![2, 4, 6, 8]);
    // The chosen one, recomputed: highest success, then fewest collisions, earliest on ties.
    let mut best = &cands[0];
    for c in cands {
        let (s, b) = (c["success"].as_f64().unwrap(), best["success"].as_f64().unwrap());
        if s > b || (s == b && c["collision"].as_f64().unwrap() < best["collision"].as_f64().unwrap()) {
            best = c;
        }
    }
    assert_eq!(&sel["chosen"], best);
    let chosen = best["updates"].as_u64().unwrap();
    // Only the chosen candidate's weights are kept, and they are what shipped.
    let kept: Vec<String> = std::fs::read_dir(&ck)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|f| f.starts_with("e.resume.best-"))
        .collect();
    assert_eq!(kept, vec![format!("e.resume.best-{chosen}.safetensors")]);
    let st_bytes = std::fs::read(ck.join(&kept[0])).unwrap();
    let st = safetensors::SafeTensors::deserialize(&st_bytes).unwrap();
    let kept_weights: Vec<Vec<u8>> = (0..st.len())
        .map(|i| st.tensor(&format!("var.{i}")).unwrap().data().to_vec())
        .collect();
    let shipped = policy_tensors(&std::fs::read(ck.join("e.safetensors")).unwrap());
    assert_eq!(shipped, kept_weights, "the shipped weights are the chosen candidate's");
    // This seed's run picks an early candidate, so the shipped weights are not
    // the last ones (which the resume state holds).
    assert!(chosen < 8, "chosen {chosen}: the check below needs an early pick");
    let last_bytes = std::fs::read(ck.join("e.resume.safetensors")).unwrap();
    let last = safetensors::SafeTensors::deserialize(&last_bytes).unwrap();
    let last_weights: Vec<Vec<u8>> = (0..kept_weights.len())
        .map(|i| last.tensor(&format!("var.{i}")).unwrap().data().to_vec())
        .collect();
    assert_ne!(shipped, last_weights, "selection replaced the last weights");

    let bad = tiny_train_ego(&ck, &ck, "256", &["--select-from", "1.5", "--fresh"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--select-from must be in (0, 1]"));
}
