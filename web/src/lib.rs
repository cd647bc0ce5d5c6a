//! `tjunction-web`: the sandbox viewer of `tjunction-app` in a browser tab,
//! with the shipped policies, as static files (`web/build.sh` writes them to
//! `web/dist/`: the wasm module, its JS glue, the page and the checkpoints).
//!
//! - [`shipped`]: the shipped checkpoints as the page fetches them
//!   (`dist/checkpoints/`, with an index), read through the app's catalogue
//!   with the desktop's checks.
//! - [`query`]: the page's URL query (`?seed=3&social=checkpoint:social_meta`)
//!   as the app's options, the browser's counterpart of the command line.
//! - [`status`]: the small JS-visible API: the status JSON and the checks of
//!   a β request from the page.
//! - `entry` (wasm32 only): the `#[wasm_bindgen]` functions: `start` runs
//!   eframe's web runner on a canvas, `tjunction_status` and
//!   `tjunction_set_beta` are the page's hooks.
//!
//! On other targets only the portable modules build (so `cargo test
//! --workspace` tests them natively); there is nothing to run.

pub mod query;
pub mod shipped;
pub mod status;

#[cfg(target_arch = "wasm32")]
mod entry;
