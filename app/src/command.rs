//! What the panels and keys ask the app to do. Panels only read the state
//! and return commands; [`crate::app::SandboxApp`] applies them, in order,
//! after the frame's widgets.

use crate::drivers::{EgoChoice, SocialChoice};
use tjunction_core::sim::BetaDist;

/// One request from the UI.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Play if paused, pause if playing.
    TogglePlay,
    /// Pause and take one simulation step.
    Step,
    /// Restart with the seed typed into the seed field.
    Reset,
    /// Restart with a fresh random seed.
    NewRandomSeed,
    /// Set the playback speed (multiple of real time).
    SetSpeed(f64),
    /// Go to the next faster (+1) or slower (−1) speed.
    NudgeSpeed(i32),
    /// Restart automatically with the next seed after an episode ends.
    SetAutoRestart(bool),
    /// Mirror the view in x.
    SetMirror(bool),
    /// Switch the ego's driver.
    SetEgo(EgoChoice),
    /// Set the manual ego's action.
    SetManualAction(u8),
    /// Raise (+1) or lower (−1) the manual ego's desired speed.
    NudgeManual(i32),
    /// Switch the social drivers (restarts the episode).
    SetSocial(SocialChoice),
    /// Change the β distribution of newly spawned externally driven cars.
    SetBetaDist(BetaDist),
    /// Set one car's β.
    SetBeta(usize, f64),
    /// Lock or unlock one car's β.
    SetLock(usize, bool),
    /// Select a vehicle for the inspector (None closes it).
    Select(Option<usize>),
    /// Read the checkpoint catalogue again (the directory, or the embedded
    /// checkpoints).
    Rescan,
}
