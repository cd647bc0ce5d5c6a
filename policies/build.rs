//! Compiles the git revision of the checkout the trainer is built from into
//! the binary (`TJ_GIT_REV`), so a checkpoint's manifest names the code that
//! trained it, not whatever the checkout holds when the run ends.

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let rev = git(&["rev-parse", "--short", "HEAD"]).unwrap_or_else(|| "unknown".into());
    // Tracked changes to the code not committed: the build is not exactly
    // `rev`. Only what the binary is built from counts: a training run
    // rewrites tracked checkpoints and reports, which are not code.
    let dirty = git(&[
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        "../core",
        ".",
        "../Cargo.toml",
        "../Cargo.lock",
        "../rust-toolchain.toml",
        ":(exclude)checkpoints",
        ":(exclude)reports",
        // The chain being retrained (`policies/next`): data, like the two above.
        ":(exclude)next",
    ])
    .is_some_and(|s| !s.is_empty());
    let rev = if dirty { format!("{rev}-dirty") } else { rev };
    println!("cargo:rustc-env=TJ_GIT_REV={rev}");
    // Rebuild when HEAD moves (a commit, a checkout) or the sources change.
    for dir in [
        git(&["rev-parse", "--git-dir"]),
        git(&["rev-parse", "--git-common-dir"]),
    ]
    .into_iter()
    .flatten()
    {
        for file in ["HEAD", "index", "packed-refs"] {
            let p = Path::new(&dir).join(file);
            if p.exists() {
                println!("cargo:rerun-if-changed={}", p.display());
            }
        }
    }
    if let Some(head_ref) = git(&["symbolic-ref", "-q", "HEAD"])
        && let Some(common) = git(&["rev-parse", "--git-common-dir"])
    {
        let p = Path::new(&common).join(head_ref);
        if p.exists() {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
    for src in ["src", "../core/src", "../Cargo.lock"] {
        println!("cargo:rerun-if-changed={src}");
    }
}
