//! Embeds the shipped checkpoints (`policies/checkpoints/*.json` and their
//! `.safetensors`) in the extension, so the wheel carries the drivers it
//! names and `pip install` needs nothing else.

use std::fmt::Write as _;
use std::path::PathBuf;

fn main() {
    let manifest_dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
    let dir = manifest_dir.join("../policies/checkpoints");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .filter_map(|e| e.file_name().into_string().ok())
                .filter_map(|f| f.strip_suffix(".json").map(str::to_string))
                // Resume state of an interrupted run is not a shipped checkpoint.
                .filter(|n| !n.contains(".resume"))
                .filter(|n| dir.join(format!("{n}.safetensors")).is_file())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    let mut src = String::from(
        "/// The shipped checkpoints: (name, manifest JSON, weights).\npub static SHIPPED: &[(&str, &[u8], &[u8])] = &[\n",
    );
    for n in &names {
        let j = dir.join(format!("{n}.json"));
        let w = dir.join(format!("{n}.safetensors"));
        println!("cargo:rerun-if-changed={}", j.display());
        println!("cargo:rerun-if-changed={}", w.display());
        let _ = writeln!(
            src,
            "    ({n:?}, include_bytes!({:?}), include_bytes!({:?})),",
            j.display().to_string(),
            w.display().to_string()
        );
    }
    src.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap_or_default()).join("shipped.rs");
    if let Err(e) = std::fs::write(&out, src) {
        panic!("writing {}: {e}", out.display());
    }
}
