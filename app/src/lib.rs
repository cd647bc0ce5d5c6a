//! `tjunction-app`: the interactive sandbox of the T-intersection, as a
//! library so the desktop binary, its tests and a later web build share it.
//!
//! - [`app`]: the app's state and frame ([`SandboxApp`]).
//! - [`runner`]: the world and its drivers, stepped at a fixed dt.
//! - [`drivers`], [`checkpoints`]: choosing and building drivers; the one
//!   learned-policy loader ([`drivers::load_policy`]).
//! - [`scene`], [`palette`], [`trails`]: the top-down view.
//! - [`controls`], [`driver_panel`], [`sliders`], [`inspector`], [`plots`],
//!   [`stats`]: the panels; they return [`command::Command`]s.
//! - [`options`]: what the app starts from.
//! - `screenshot` (native only): headless rendering to a PNG.
//!
//! The library builds for `wasm32-unknown-unknown` too (the web build,
//! `tjunction-web`, embeds the checkpoints and passes them to
//! [`SandboxApp::with_catalogue`]); only `screenshot` and the binary's
//! command line and window are native.

pub mod app;
pub mod checkpoints;
pub mod command;
pub mod controls;
pub mod driver_panel;
pub mod drivers;
pub mod inspector;
pub mod options;
pub mod palette;
pub mod plots;
pub mod runner;
pub mod scene;
#[cfg(not(target_arch = "wasm32"))]
pub mod screenshot;
pub mod sliders;
pub mod stats;
pub mod trails;

pub use app::SandboxApp;
pub use options::AppOptions;
