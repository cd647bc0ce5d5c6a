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
    /// Switch the (first) ego's driver.
    SetEgo(EgoChoice),
    /// Switch the driver of ego `.0` (compare mode: every world restarts).
    SetEgoAt(usize, EgoChoice),
    /// Compare mode on (a second ego beside the first, in a world of its
    /// own with the same seed and social drivers) or off (the first only).
    SetCompare(bool),
    /// Drive the social cars with the cross-evaluation's learned set of
    /// this name ([`crate::social_sets`]; restarts the episode).
    SetSocialSet(String),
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
    /// Select a vehicle of the first world for the inspector (None closes it).
    Select(Option<usize>),
    /// Select the vehicle in slot `.1` of world `.0` (None closes the inspector).
    SelectIn(usize, Option<usize>),
    /// Open or close the help panel.
    ToggleHelp,
    /// Hide the caption above the scene.
    HideCaption,
    /// Read the checkpoint catalogue again (the directory, or the embedded
    /// checkpoints).
    Rescan,
}
