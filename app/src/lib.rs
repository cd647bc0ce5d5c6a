//! `tjunction-app`: the interactive sandbox of the T-intersection, as a
//! library so the desktop binary, its tests and a later web build share it.
//!
//! - [`app`]: the app's state and frame ([`SandboxApp`]).
//! - [`runner`], [`seat`]: the worlds (one per ego; two or more in compare
//!   mode) and their drivers, stepped in lockstep at a fixed dt.
//! - [`drivers`], [`checkpoints`]: choosing and building drivers; the one
//!   learned-policy loader ([`drivers::load_policy`]).
//! - [`scene`], [`palette`], [`trails`]: the top-down view.
//! - [`controls`], [`driver_panel`], [`sliders`], [`inspector`], [`plots`],
//!   [`stats`], [`help`]: the panels, the caption and the help panel; they
//!   return [`command::Command`]s. [`rate`]: the measured frames/s and steps/s.
//! - [`options`]: what the app starts from, and the first screen;
//!   [`social_sets`]: the cross-evaluation's learned sets it offers.
//! - `screenshot` (native only): headless rendering to a PNG.
//!
//! The library builds for `wasm32-unknown-unknown` too (the web build,
//! `tjunction-web`, embeds the checkpoints and passes them to
//! [`SandboxApp::with_catalogue`]); only `screenshot` and the binary's
//! command line and window are native.

pub mod app;
pub mod checkpoints;
#[cfg(not(target_arch = "wasm32"))]
pub mod cli;
pub mod command;
pub mod controls;
pub mod driver_panel;
pub mod drivers;
pub mod help;
pub mod inspector;
pub mod options;
pub mod palette;
pub mod plots;
#[cfg(not(target_arch = "wasm32"))]
pub mod process;
pub mod rate;
pub mod runner;
pub mod scene;
#[cfg(not(target_arch = "wasm32"))]
pub mod screenshot;
pub mod seat;
pub mod sliders;
pub mod social_sets;
pub mod stats;
pub mod trails;

pub use app::SandboxApp;
pub use options::AppOptions;
