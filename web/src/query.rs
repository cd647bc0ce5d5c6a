//! The page's URL query as the app's options: the browser's counterpart of
//! the desktop command line, with the same names and value syntax
//! (`?seed=3&ego=checkpoint:ego_liu2022&social=checkpoint:social_meta@0.5&beta=uniform:-1,3`).
//! Keys: `seed`, `ego`, `social`, `beta`, `speed`, `paused`,
//! `no_auto_restart`, `no_mirror`, `scene_only`, `inspect`, and `backend`
//! (`auto`, WebGPU where present, else WebGL2; or `webgl`). A bad value
//! keeps the default and becomes a message the viewer shows.

use crate::shipped::CHECKPOINT_DIR;
use std::path::PathBuf;
use tjunction_app::AppOptions;
use tjunction_app::drivers::{EgoChoice, ExternalChoice, SocialChoice, parse_beta_dist};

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

/// The page's defaults: the shipped ego among half learned (meta-policy),
/// half IDM social cars, playing.
pub fn default_options() -> AppOptions {
    AppOptions {
        checkpoint_dir: PathBuf::from(CHECKPOINT_DIR),
        ego: EgoChoice::Checkpoint("ego_liu2022".into()),
        social: SocialChoice {
            external: Some(ExternalChoice::Checkpoint("social_meta".into())),
            share: 0.5,
        },
        playing: true,
        ..AppOptions::default()
    }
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
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        let (key, value) = (decode(key), decode(value));
        if let Err(e) = apply(&mut out, &key, &value) {
            out.errors.push(format!("URL `{key}={value}`: {e}"));
        }
    }
    out
}

fn apply(out: &mut PageOptions, key: &str, value: &str) -> Result<(), String> {
    let o = &mut out.app;
    match key {
        "seed" => o.seed = value.parse().map_err(|_| "not a whole number".to_string())?,
        "ego" => o.ego = value.parse()?,
        "social" => o.social = value.parse()?,
        "beta" => o.beta = parse_beta_dist(value)?,
        "speed" => {
            let s: f64 = value.parse().map_err(|_| "not a number".to_string())?;
            if !(0.25..=64.0).contains(&s) {
                return Err("must be between 0.25 and 64".into());
            }
            o.speed = s;
        }
        "paused" => o.playing = !flag(value)?,
        "no_auto_restart" => o.auto_restart = !flag(value)?,
        "no_mirror" => o.mirror = !flag(value)?,
        "scene_only" => o.scene_only = flag(value)?,
        "inspect" => o.inspect = Some(value.parse().map_err(|_| "not a slot number".to_string())?),
        "backend" => {
            out.backend = match value {
                "auto" => Backend::Auto,
                "webgl" => Backend::WebGl,
                _ => return Err("use auto or webgl".into()),
            }
        }
        _ => {
            return Err(
                "unknown key (seed, ego, social, beta, speed, paused, no_auto_restart, no_mirror, scene_only, inspect, backend)"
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
        assert_eq!(p.app.social, "checkpoint:social_a2c_b1@0.25".parse().unwrap());
        assert_eq!(p.app.beta, BetaDist::Uniform { lo: -1.0, hi: 3.0 });
        assert_eq!(p.app.speed, 4.0);
        assert!(!p.app.playing && !p.app.mirror && p.app.auto_restart);
        assert_eq!(p.app.inspect, Some(0));
        assert_eq!(p.backend, Backend::WebGl);
    }

    #[test]
    fn bad_values_keep_the_default_with_a_message() {
        let p = parse("seed=-1&speed=100&ego=bogus&frobnicate=2&paused=maybe&x=%zz");
        assert_eq!(p.app, default_options());
        assert_eq!(p.errors.len(), 6, "{:?}", p.errors);
        assert!(p.errors[0].contains("seed=-1"));
        assert!(p.errors[5].contains("%zz"));
    }
}
