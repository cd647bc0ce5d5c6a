//! The page's URL query as the app's options: the browser's counterpart of
//! the desktop command line, with the same names and value syntax
//! (`?seed=3&compare=checkpoint:ego_liu2022,checkpoint:ego_ours&social=checkpoint:social_meta@0.5&beta=uniform:-1,3`).
//! Keys: `seed`, `ego` (one ego, one world), `compare` (two or more egos,
//! comma-separated, side by side; `none`: one world), `social`, `beta`,
//! `speed`, `paused`, `no_auto_restart`, `no_mirror`, `scene_only`,
//! `inspect`, `help`, and `backend` (`auto`, WebGPU where present, else
//! WebGL2; or `webgl`). Without `ego` or `compare` the page opens on the
//! first screen ([`AppOptions::first_screen`]). A bad value keeps the
//! default and becomes a message the viewer shows.

use crate::shipped::CHECKPOINT_DIR;
use std::path::PathBuf;
use tjunction_app::AppOptions;
use tjunction_app::drivers::{EgoChoice, parse_beta_dist};
use tjunction_app::runner::{MAX_SPEED, SPEEDS};

/// Which graphics backends the page may use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Backend {
    /// WebGPU where the browser has it, else WebGL2.
    #[default]
    Auto,
    /// WebGL2 only.
    WebGl,
}

/// What the page starts from.
#[derive(Clone, Debug, PartialEq)]
pub struct PageOptions {
    /// The app's options.
    pub app: AppOptions,
    /// The graphics backends to try.
    pub backend: Backend,
    /// Why parts of the query were ignored.
    pub errors: Vec<String>,
}

/// The page's defaults: the first screen (compare mode, `ego_liu2022`
/// beside `ego_ours`, among the learned set `meta`, playing), with the
/// checkpoints the page fetched.
pub fn default_options() -> AppOptions {
    AppOptions {
        checkpoint_dir: PathBuf::from(CHECKPOINT_DIR),
        ..AppOptions::first_screen()
    }
}

/// The egos of a `compare` value: two or more, comma-separated, or `none`
/// (then None: one world).
pub fn parse_compare(value: &str) -> Result<Option<Vec<EgoChoice>>, String> {
    if value == "none" {
        return Ok(None);
    }
    let egos = value
        .split(',')
        .map(|e| e.trim().parse::<EgoChoice>())
        .collect::<Result<Vec<_>, _>>()?;
    if egos.len() < 2 {
        return Err("needs two or more egos, comma-separated (or none)".into());
    }
    Ok(Some(egos))
}

/// The options of the query string `query` (with or without its leading
/// `?`), on top of [`default_options`].
pub fn parse(query: &str) -> PageOptions {
    let mut out = PageOptions {
        app: default_options(),
        backend: Backend::Auto,
        errors: Vec::new(),
    };
    let query = query.strip_prefix('?').unwrap_or(query);
    let (mut ego, mut compare) = (None, None);
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        let (key, value) = (decode(key), decode(value));
        let egos = match key.as_str() {
            "ego" => value.parse::<EgoChoice>().map(|e| ego = Some(e)),
            "compare" => parse_compare(&value).map(|c| compare = Some(c)),
            _ => apply(&mut out, &key, &value),
        };
        if let Err(e) = egos {
            out.errors.push(format!("URL `{key}={value}`: {e}"));
        }
    }
    // As on the command line: `ego` alone is one world with that ego,
    // `compare` names every ego; `compare=none` is one world with `ego` (or
    // the first screen's first ego).
    if let (Some(_), Some(Some(_))) = (&ego, &compare) {
        out.errors
            .push("URL: `ego` and `compare` together; using `compare` (compare=none for one ego)".into());
    }
    match (ego, compare) {
        (_, Some(Some(egos))) => {
            out.app.ego = egos[0].clone();
            out.app.compare = egos[1..].to_vec();
        }
        (Some(e), _) => {
            out.app.ego = e;
            out.app.compare.clear();
        }
        (None, Some(None)) => out.app.compare.clear(),
        (None, None) => {}
    }
    out
}

fn apply(out: &mut PageOptions, key: &str, value: &str) -> Result<(), String> {
    let o = &mut out.app;
    match key {
        "seed" => o.seed = value.parse().map_err(|_| "not a whole number".to_string())?,
        "social" => o.social = value.parse()?,
        "beta" => o.beta = parse_beta_dist(value)?,
        "speed" => {
            let s: f64 = value.parse().map_err(|_| "not a number".to_string())?;
            if !(SPEEDS[0]..=MAX_SPEED).contains(&s) {
                return Err(format!("must be between {} and {MAX_SPEED}", SPEEDS[0]));
            }
            o.speed = s;
        }
        "paused" => o.playing = !flag(value)?,
        "no_auto_restart" => o.auto_restart = !flag(value)?,
        "no_mirror" => o.mirror = !flag(value)?,
        "scene_only" => o.scene_only = flag(value)?,
        "inspect" => o.inspect = Some(value.parse().map_err(|_| "not a slot number".to_string())?),
        "help" => o.help = flag(value)?,
        "backend" => {
            out.backend = match value {
                "auto" => Backend::Auto,
                "webgl" => Backend::WebGl,
                _ => return Err("use auto or webgl".into()),
            }
        }
        _ => {
            return Err(
                "unknown key (seed, ego, compare, social, beta, speed, paused, no_auto_restart, no_mirror, scene_only, inspect, help, backend)"
                    .into(),
            );
        }
    }
    Ok(())
}

/// A flag: present without a value, `1`/`true` on, `0`/`false` off.
fn flag(value: &str) -> Result<bool, String> {
    match value {
        "" | "1" | "true" => Ok(true),
        "0" | "false" => Ok(false),
        _ => Err("use 1 or 0".into()),
    }
}

/// Percent-decoding of a query component (`+` is a space); a malformed
/// escape is kept as it is.
fn decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |j: usize| bytes.get(j).and_then(|b| (*b as char).to_digit(16));
        match (bytes[i], hex(i + 1), hex(i + 2)) {
            (b'%', Some(hi), Some(lo)) => {
                out.push((hi * 16 + lo) as u8);
                i += 3;
            }
            (b'+', _, _) => {
                out.push(b' ');
                i += 1;
            }
            (b, _, _) => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

// Native only; the wasm tests are in tests/parity.rs.
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;
    use tjunction_core::sim::BetaDist;

    #[test]
    fn empty_query_gives_the_page_defaults() {
        let p = parse("");
        assert_eq!(p.app, default_options());
        assert_eq!(p.backend, Backend::Auto);
        assert!(p.errors.is_empty());
        assert!(p.app.playing);
    }

    #[test]
    fn keys_use_the_command_line_syntax() {
        let p = parse(
            "?seed=3&ego=manual&social=checkpoint%3Asocial_a2c_b1%400.25&beta=uniform:-1,3&speed=4&paused&no_mirror=1&inspect=0&backend=webgl",
        );
        assert!(p.errors.is_empty(), "{:?}", p.errors);
        assert_eq!(p.app.seed, 3);
        assert_eq!(p.app.ego, EgoChoice::Manual);
        assert!(p.app.compare.is_empty(), "`ego` alone: one world");
        assert_eq!(p.app.social, "checkpoint:social_a2c_b1@0.25".parse().unwrap());
        assert_eq!(p.app.beta, BetaDist::Uniform { lo: -1.0, hi: 3.0 });
        assert_eq!(p.app.speed, 4.0);
        assert!(!p.app.playing && !p.app.mirror && p.app.auto_restart);
        assert_eq!(p.app.inspect, Some(0));
        assert_eq!(p.backend, Backend::WebGl);
    }

    #[test]
    fn compare_names_the_egos_and_none_is_one_world() {
        let d = parse("");
        assert_eq!(d.app.egos().len(), 2, "the first screen compares two egos");
        let p = parse("compare=checkpoint:ego_ours,constant:1,random&help");
        assert!(p.errors.is_empty(), "{:?}", p.errors);
        assert_eq!(p.app.ego, EgoChoice::Checkpoint("ego_ours".into()));
        assert_eq!(p.app.compare, [EgoChoice::Constant(1), EgoChoice::Random]);
        assert!(p.app.help);
        let one = parse("compare=none");
        assert!(one.errors.is_empty() && one.app.compare.is_empty());
        assert_eq!(one.app.ego, d.app.ego);
        let both = parse("ego=manual&compare=random,manual");
        assert_eq!(both.errors.len(), 1, "{:?}", both.errors);
        assert_eq!(both.app.egos(), [EgoChoice::Random, EgoChoice::Manual]);
        for bad in ["compare=random", "compare=random,fly", "compare="] {
            let p = parse(bad);
            assert_eq!(p.errors.len(), 1, "{bad}: {:?}", p.errors);
            assert_eq!(p.app, default_options(), "{bad}");
        }
    }

    #[test]
    fn bad_values_keep_the_default_with_a_message() {
        let p = parse("seed=-1&speed=1000&ego=bogus&frobnicate=2&paused=maybe&x=%zz");
        assert_eq!(p.app, default_options());
        assert_eq!(p.errors.len(), 6, "{:?}", p.errors);
        assert!(p.errors[0].contains("seed=-1"));
        assert!(p.errors[5].contains("%zz"));
    }
}
