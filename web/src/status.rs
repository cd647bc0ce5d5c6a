//! The page's small JS-visible API, as plain functions of the app so they
//! are tested natively: the status JSON (`window.tjunction_status()`, with
//! every world of compare mode and the measured rates) and the checks of a
//! β request (`window.tjunction_set_beta(slot, beta)`), which then goes
//! through the same [`Command::SetBeta`] as the slider, so it moves the car
//! in every world.

use serde_json::{Value, json};
use tjunction_app::SandboxApp;
use tjunction_app::command::Command;
use tjunction_app::sliders::BETA_RANGE;
use tjunction_app::stats::OutcomeStats;
use tjunction_core::sim::{Driver, N_SLOTS, World};

/// A β change the page asked for, once the app applied it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppliedBeta {
    /// The car's slot.
    pub slot: usize,
    /// The β asked for.
    pub beta: f64,
    /// The simulation step at which it was applied; steps after it use it.
    pub step: u32,
    /// Whether the car had it right after in every world that has the car
    /// (false: the car left first).
    pub took: bool,
    /// How many worlds had the car then.
    pub worlds: usize,
}

/// What the page knows beyond the app.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PageInfo {
    /// Frames drawn so far.
    pub frames: u64,
    /// The graphics backend wgpu picked (`gl` is WebGL2, `browser_webgpu` WebGPU).
    pub backend: String,
    /// Requests of `tjunction_set_beta` not yet applied.
    pub pending: usize,
    /// The last applied request of `tjunction_set_beta`.
    pub last_set_beta: Option<AppliedBeta>,
}

/// The social cars on the road in `world`, each with its β, driver and lock.
fn cars_json(runner: &tjunction_app::runner::Runner, world: &World) -> Vec<Value> {
    (1..N_SLOTS)
        .filter(|s| world.is_present(*s))
        .map(|s| {
            json!({
                "slot": s,
                "beta": world.beta(s),
                "driver": match world.driver(s) {
                    Driver::Idm => "idm",
                    Driver::External => "external",
                },
                "locked": runner.is_locked(s),
            })
        })
        .collect()
}

fn episodes_json(stats: &OutcomeStats) -> Value {
    json!({
        "success": stats.success,
        "collision": stats.collision,
        "off_road": stats.off_road,
        "timeout": stats.timeout,
    })
}

/// The status as JSON: frames drawn, backend, the simulation step and seed,
/// whether it plays, the speed, the measured `fps` and `steps_per_s`,
/// `total_steps`, outcome counts, the message and driver errors, and each
/// social car on the road with its β, driver and lock, all of the first
/// world; `compare`, and `worlds`: every world (one per ego) with its `ego`,
/// whether it `loaded`, `step`, `done`, `outcome`, `episodes` and `cars`.
pub fn status_json(app: &SandboxApp, info: &PageInfo) -> String {
    let runner = app.runner();
    let world = runner.world();
    let cars = cars_json(runner, world);
    let stats = runner.stats();
    let worlds: Vec<Value> = runner
        .worlds()
        .iter()
        .zip(runner.seats())
        .map(|(w, seat)| {
            json!({
                "ego": seat.choice().to_string(),
                "loaded": seat.error().is_none(),
                "step": w.step_count(),
                "done": w.is_done(),
                "outcome": w.is_done().then(|| w.last_step().outcome.map(|o| format!("{o:?}"))).flatten(),
                "episodes": episodes_json(seat.stats()),
                "cars": cars_json(runner, w),
            })
        })
        .collect();
    json!({
        "frames": info.frames,
        "backend": info.backend,
        "step": world.step_count(),
        "seed": runner.seed(),
        "playing": runner.playing,
        "ego": runner.ego_choice().to_string(),
        "social": runner.social_choice().to_string(),
        "checkpoints": app.catalogue().entries.iter().map(|e| e.name.as_str()).collect::<Vec<_>>(),
        "speed": runner.speed,
        "fps": app.rate().frames_per_s(),
        "steps_per_s": app.rate().steps_per_s(),
        "total_steps": runner.total_steps(),
        "help": app.help_open(),
        "episodes": episodes_json(stats),
        "cars": cars,
        "compare": runner.is_compare(),
        "worlds": worlds,
        "message": app.message(),
        "errors": runner.errors().collect::<Vec<_>>(),
        "pending": info.pending,
        "last_set_beta": info.last_set_beta.map(|a| json!({
            "slot": a.slot,
            "beta": a.beta,
            "step": a.step,
            "took": a.took,
            "worlds": a.worlds,
        })),
    })
    .to_string()
}

/// The command for the page's request to set the β of the car in `slot`
/// (JS numbers, so checked here): a whole slot 1..=12, a finite β within
/// the slider's range (both checked before the road, so a bad request reads
/// the same whatever the traffic), and a car on the road in that slot in
/// some world.
pub fn set_beta_command(app: &SandboxApp, slot: f64, beta: f64) -> Result<Command, String> {
    let last = N_SLOTS - 1;
    if !(slot.fract() == 0.0 && (1.0..=last as f64).contains(&slot)) {
        return Err(format!(
            "slot {slot} is not a social car's slot (a whole number 1 to {last})"
        ));
    }
    if !(beta.is_finite() && (BETA_RANGE.0..=BETA_RANGE.1).contains(&beta)) {
        return Err(format!(
            "β {beta} is outside the slider's range {} to {}",
            BETA_RANGE.0, BETA_RANGE.1
        ));
    }
    let slot = slot as usize;
    if !app.runner().is_present_anywhere(slot) {
        return Err(format!("no car in slot {slot} now"));
    }
    Ok(Command::SetBeta(slot, beta))
}

/// Applies a checked β request through the app's command path (as the
/// slider does) and records what the simulation then holds.
pub fn apply_set_beta(app: &mut SandboxApp, cmd: Command) -> Option<AppliedBeta> {
    let Command::SetBeta(slot, beta) = cmd else {
        return None;
    };
    app.apply(cmd);
    let worlds: Vec<&World> = app.runner().worlds().iter().filter(|w| w.is_present(slot)).collect();
    Some(AppliedBeta {
        slot,
        beta,
        step: app.runner().world().step_count(),
        took: !worlds.is_empty() && worlds.iter().all(|w| w.beta(slot) == beta),
        worlds: worlds.len(),
    })
}

// Native only; the wasm tests are in tests/parity.rs.
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;
    use crate::{query, shipped};

    fn app() -> SandboxApp {
        let mut o = query::default_options();
        o.playing = false;
        // Two waiting egos: the episode outlasts the steps, and the
        // worlds' traffic stays the same.
        o.ego = tjunction_app::drivers::EgoChoice::Constant(0);
        o.compare = vec![tjunction_app::drivers::EgoChoice::Constant(0)];
        let mut app = SandboxApp::with_catalogue(o, shipped::catalogue(shipped::tests::shipped()));
        for _ in 0..60 {
            assert!(app.runner_mut().step_once());
        }
        app
    }

    #[test]
    fn set_beta_goes_through_the_command_and_shows_in_the_status() {
        let mut app = app();
        let slot = (1..N_SLOTS).find(|s| app.runner().world().is_present(*s)).unwrap();
        let cmd = set_beta_command(&app, slot as f64, -2.5).unwrap();
        let applied = apply_set_beta(&mut app, cmd).unwrap();
        assert!(applied.took);
        assert_eq!(applied.worlds, 2, "the car is in both worlds");
        assert!(app.runner_mut().step_once());
        let info = PageInfo {
            frames: 3,
            backend: "gl".into(),
            pending: 0,
            last_set_beta: Some(applied),
        };
        let s: Value = serde_json::from_str(&status_json(&app, &info)).unwrap();
        assert_eq!(s["compare"], true);
        let worlds = s["worlds"].as_array().unwrap();
        assert_eq!(worlds.len(), 2);
        for w in worlds {
            assert_eq!(w["step"], 61);
            assert_eq!(w["loaded"], true);
            let car = w["cars"]
                .as_array()
                .unwrap()
                .iter()
                .find(|c| c["slot"] == slot)
                .unwrap();
            assert_eq!(car["beta"], -2.5, "the same car's β in each world: {w}");
        }
        let s: Value = serde_json::from_str(&status_json(&app, &info)).unwrap();
        assert_eq!(s["frames"], 3);
        assert_eq!(s["step"], 61);
        assert_eq!(s["last_set_beta"]["step"], 60);
        let car = s["cars"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["slot"] == slot)
            .unwrap();
        assert_eq!(car["beta"], -2.5);
        assert_eq!(s["social"], "checkpoint social_meta");
        let names: Vec<&str> = s["checkpoints"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|n| n.as_str())
            .collect();
        assert!(
            names.contains(&"social_meta") && names.contains(&"ego_liu2022"),
            "{names:?}"
        );
        assert!(s["errors"].as_array().unwrap().is_empty(), "{s}");
    }

    #[test]
    fn bad_requests_are_messages() {
        let app = app();
        let empty = (1..N_SLOTS).find(|s| !app.runner().world().is_present(*s)).unwrap();
        let present = (1..N_SLOTS).find(|s| app.runner().world().is_present(*s)).unwrap() as f64;
        for (slot, beta, why) in [
            (0.0, 0.0, "not a social car"),
            (13.0, 0.0, "not a social car"),
            (1.5, 0.0, "not a social car"),
            (f64::NAN, 0.0, "not a social car"),
            (empty as f64, 0.0, "no car"),
            (empty as f64, 3.5, "outside"),
            (present, 3.5, "outside"),
            (present, f64::NAN, "outside"),
        ] {
            let e = set_beta_command(&app, slot, beta).unwrap_err();
            assert!(e.contains(why), "{slot} {beta}: {e}");
        }
    }
}
