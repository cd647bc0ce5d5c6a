//! Killed and resumed is never stopped: every trainer, and the pipeline,
//! is SIGKILLed at points drawn from a seeded generator (one kill lands in
//! the middle of a file write, through the trainer's test hook), resumed,
//! and its final checkpoints are compared byte for byte with those of a run
//! that was never stopped. After every kill, every file the run left is
//! checked whole: a safetensors file that parses, JSON that parses, a PNG
//! with its end chunk, CSV rows with every column (a log is appended to: at
//! most its last row may be cut short, and the resumed run drops it).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use tjunction_core::rng::Rng;

/// Held by each test for its whole length. The kill points are fractions of
/// the uninterrupted run's wall time, so that run and the killed ones must
/// see the same load: run beside the other test, the pipeline's reference
/// ran at half speed and the killed runs, alone, ended before their kills
/// (CI, stop 44).
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The shipped checkpoints some trainers start from.
fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/checkpoints")
}

fn trainer(dir: &Path, args: &[String]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tjunction-trainer"));
    c.current_dir(dir)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c.env_remove(tjunction_policies::checkpoint::KILL_IN_WRITE_VAR);
    c
}

/// A run to the end; its wall time.
fn run_to_end(dir: &Path, args: &[String]) -> Duration {
    let t = Instant::now();
    let out = trainer(dir, args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    t.elapsed()
}

/// Every file under `dir` (recursively), by its path relative to `dir`.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Checks that every file a killed run left in `dir` is whole; returns how
/// many files it checked.
fn assert_whole(dir: &Path, when: &str) -> usize {
    let mut checked = 0;
    for p in files(dir) {
        let name = p.display().to_string();
        let bytes = std::fs::read(&p).unwrap();
        if name.ends_with(".tmp") || name.ends_with(".partial.png") {
            // What an atomic write had not yet renamed: never read.
            continue;
        }
        checked += 1;
        match p.extension().and_then(|e| e.to_str()) {
            Some("safetensors") => {
                assert!(
                    safetensors::SafeTensors::deserialize(&bytes).is_ok(),
                    "{when}: {name} is torn"
                );
            }
            Some("json") => {
                assert!(
                    serde_json::from_slice::<serde_json::Value>(&bytes).is_ok(),
                    "{when}: {name} is torn"
                );
            }
            Some("png") => {
                assert!(
                    bytes.starts_with(b"\x89PNG") && bytes.ends_with(&[0xAE, 0x42, 0x60, 0x82]),
                    "{when}: {name} is torn"
                );
            }
            Some("csv") => {
                let text = String::from_utf8(bytes).unwrap();
                let columns = text.lines().next().map_or(0, |h| h.split(',').count());
                for line in text.split_inclusive('\n').filter(|l| l.ends_with('\n')) {
                    assert_eq!(
                        line.trim_end().split(',').count(),
                        columns,
                        "{when}: {name} has a torn row: {line:?}"
                    );
                }
            }
            _ => {}
        }
    }
    checked
}

/// The bytes of every safetensors checkpoint under `dir` (resume states
/// and the selection's candidate weights aside: a finished run removes or
/// keeps them as it goes).
fn checkpoints(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    files(dir)
        .into_iter()
        .filter(|p| {
            let n = p.display().to_string();
            n.ends_with(".safetensors") && !n.contains(".resume.") && !n.contains(".update")
        })
        .map(|p| {
            (
                p.strip_prefix(dir).unwrap().display().to_string(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect()
}

/// What one kill test did.
#[derive(Default, Debug)]
struct Tally {
    kills: usize,
    files_checked: usize,
    compared: usize,
}

/// Copies the shipped checkpoints `names` into `dir/checkpoints`.
fn copy_shipped(dir: &Path, names: &[&str]) {
    let ck = dir.join("checkpoints");
    std::fs::create_dir_all(&ck).unwrap();
    for name in names {
        for ext in ["safetensors", "json"] {
            let f = format!("{name}.{ext}");
            std::fs::copy(shipped().join(&f), ck.join(&f)).unwrap();
        }
    }
}

/// Runs `args` in a fresh directory (laid out by `setup`) once to the end,
/// and once killed at `kills` points drawn from `rng` plus once in the
/// middle of a file write, then resumed to the end; the two runs'
/// checkpoints must be the same bytes.
fn killed_equals_uninterrupted(
    what: &str,
    args: &[String],
    setup: &dyn Fn(&Path),
    kills: usize,
    rng: &mut Rng,
) -> Tally {
    let prepare = || {
        let dir = tempfile::tempdir().unwrap();
        setup(dir.path());
        dir
    };
    let given = checkpoints(prepare().path());
    let reference = prepare();
    let wall = run_to_end(reference.path(), args);
    let mut want = checkpoints(reference.path());
    want.retain(|name, _| !given.contains_key(name));
    assert!(!want.is_empty(), "{what}: the run wrote no checkpoint");

    let killed = prepare();
    let mut tally = Tally::default();
    // Each kill lands within what is left of the run: a resumed run has
    // less to do (but redoes the updates since its last resume state).
    let mut left = wall;
    for k in 0..kills {
        let at = left.mul_f64(0.2 + 0.4 * rng.uniform());
        left = left.saturating_sub(at.mul_f64(0.8));
        let mut child = trainer(killed.path(), args).stderr(Stdio::null()).spawn().unwrap();
        std::thread::sleep(at);
        child.kill().unwrap();
        // A run that ended before its kill is no kill.
        if child.wait().unwrap().signal() == Some(9) {
            tally.kills += 1;
        }
        tally.files_checked += assert_whole(killed.path(), &format!("{what}, kill {k} after {at:?}"));
    }
    // Killed halfway through its n-th file write since this start.
    let n = 1 + rng.below(4);
    let out = trainer(killed.path(), args)
        .env(tjunction_policies::checkpoint::KILL_IN_WRITE_VAR, n.to_string())
        .output()
        .unwrap();
    if out.status.signal() == Some(9) {
        tally.kills += 1;
    } else {
        assert!(out.status.success(), "{what}: {}", String::from_utf8_lossy(&out.stderr));
    }
    tally.files_checked += assert_whole(killed.path(), &format!("{what}, killed in write {n}"));

    run_to_end(killed.path(), args);
    let mut got = checkpoints(killed.path());
    got.retain(|name, _| !given.contains_key(name));
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "{what}: other checkpoints"
    );
    for (name, bytes) in &want {
        assert!(
            got[name] == *bytes,
            "{what}: {name} differs from the uninterrupted run's after {} kills",
            tally.kills
        );
    }
    assert!(
        tally.kills >= 2,
        "{what}: only {} of the kills landed before the run ended",
        tally.kills
    );
    tally.compared = want.len();
    eprintln!(
        "{what}: {} kills, {} files checked whole, {} checkpoints identical: {:?} (uninterrupted run {wall:.1?})",
        tally.kills,
        tally.files_checked,
        want.len(),
        want.keys().collect::<Vec<_>>()
    );
    tally
}

fn argv(s: &str) -> Vec<String> {
    s.split_whitespace().map(String::from).collect()
}

/// The options every tiny run shares: its files under the test's directory.
const DIRS: &str = "--checkpoints checkpoints --reports reports";

#[test]
fn every_trainer_killed_and_resumed_ends_with_the_same_bytes() {
    let _alone = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let mut rng = Rng::new(0x04B1_11ED);
    let ego = format!(
        "train-ego --name e --envs 4 --steps 8 --hidden 8 --eval-episodes 0 --quiet --seed 7 --checkpoint-every 3 {DIRS}"
    );
    let social = format!("--envs 4 --steps 8 --hidden 8 --quiet --seed 7 --checkpoint-every 2 {DIRS}");
    let trainers: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "train-ego, VAE traits",
            format!("{ego} --vae vae --samples 6400"),
            vec!["vae"],
        ),
        (
            "train-ego, ma2020's trait classifier",
            format!("{ego} --vae none --traits labels --samples 4800"),
            vec![],
        ),
        (
            "train-ego among learned cars, with selection and a curriculum over the dial",
            format!(
                "{ego} --vae none --social meta --social-episode-prob 0.5 --samples 4800 --select-from 0.5 \
                 --select-every 40 --select-episodes 2 --social-beta-from 2,3 --social-beta-ramp 0.8"
            ),
            vec!["social_meta"],
        ),
        (
            "train-social-guides",
            format!("train-social-guides {social} --samples 12000"),
            vec!["ego_liu2022"],
        ),
        (
            "train-social-meta",
            format!("train-social-meta {social} --samples 12000"),
            vec!["ego_liu2022", "social_guides"],
        ),
        (
            "train-social-meta --w-reg 0 (the ablation)",
            format!("train-social-meta {social} --w-reg 0 --name social_meta_wo_guides --samples 12000"),
            vec!["ego_liu2022"],
        ),
        (
            "train-social-a2c",
            format!("train-social-a2c {social} --betas 1 --samples 16000"),
            vec!["ego_liu2022"],
        ),
    ];
    let mut total = Tally::default();
    let mut add = |t: Tally| {
        total.kills += t.kills;
        total.files_checked += t.files_checked;
        total.compared += t.compared;
    };
    for (what, args, copy) in &trainers {
        add(killed_equals_uninterrupted(
            what,
            &argv(args),
            &|d| copy_shipped(d, copy),
            2,
            &mut rng,
        ));
    }
    // The VAE: its windows collected once, then pretraining killed and resumed.
    let vae = "pretrain-vae --data data/w.safetensors --epochs 6 --batch 64 --hidden 16 --eval-windows 200 \
               --out-dir checkpoints --reports reports --name v --resume";
    let collect = "collect --out data/w.safetensors --windows 3000 --envs 4 --seed 3";
    let dir = tempfile::tempdir().unwrap();
    run_to_end(dir.path(), &argv(collect));
    let data = std::fs::read(dir.path().join("data/w.safetensors")).unwrap();
    let put_data = |d: &Path| {
        std::fs::create_dir_all(d.join("data")).unwrap();
        std::fs::write(d.join("data/w.safetensors"), &data).unwrap();
    };
    add(killed_equals_uninterrupted(
        "pretrain-vae",
        &argv(vae),
        &put_data,
        2,
        &mut rng,
    ));
    eprintln!(
        "trainers: {} kills, {} files checked whole, {} checkpoints compared",
        total.kills, total.files_checked, total.compared
    );
}

#[test]
fn the_pipeline_killed_and_resumed_ends_with_the_same_checkpoints() {
    let _alone = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let mut rng = Rng::new(0x919E_11AE);
    let args = argv("pipeline --scale 0.001 --seeds 2 --checkpoints checkpoints --reports reports --data data");
    let t = killed_equals_uninterrupted("pipeline --seeds 2", &args, &|_| {}, 3, &mut rng);
    assert!(t.compared >= 20, "{t:?}");
}
