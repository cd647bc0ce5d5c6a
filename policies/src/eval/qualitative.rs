//! `qualitative`: the paper's Fig. 8. One seeded episode against a learned
//! social set (default A2C-U{−3,3}), the same episode seed for each ego,
//! drawn as a strip of frames with the social cars coloured by β (red:
//! aggressive, blue: cooperative, grey: IDM) and the ego in black.

use crate::checkpoint;
use crate::drivers::social_set;
use crate::eval::cross_eval::ego_checkpoint;
use crate::eval::ego::ego_policy;
use crate::eval::episodes::EVAL_SEED_BASE;
use crate::plot::register_font;
use anyhow::{Context, Result};
use plotters::prelude::*;
use std::path::PathBuf;
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::geometry::{self, LANE_DIVIDER_Y, MAIN_ROAD, SIDE_ROAD};
use tjunction_core::sim::{Driver, EGO, MAX_SOCIAL, N_SLOTS, Outcome, ScenarioConfig, World};

/// Options of `qualitative`.
#[derive(clap::Args, Debug, Clone)]
pub struct QualitativeArgs {
    /// Ego methods, one row each (short names, as in `cross-eval`).
    #[arg(long, value_delimiter = ',', default_value = "liu2022,ours")]
    pub egos: Vec<String>,
    /// The learned social set.
    #[arg(long, default_value = "a2c_u-3_3")]
    pub social: String,
    /// Frames to draw (steps).
    #[arg(long, value_delimiter = ',', default_value = "0,30,60,90")]
    pub frames: Vec<u32>,
    /// Which held-out evaluation episode (its seed is derived from the
    /// evaluation base, as in `eval` and `cross-eval`).
    #[arg(long, default_value_t = 0)]
    pub episode: u64,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Output PNG.
    #[arg(long, default_value = "policies/reports/qualitative.png")]
    pub out: PathBuf,
}

/// One car in a frame.
#[derive(Clone, Debug)]
pub struct CarShot {
    /// Slot (0: the ego).
    pub slot: usize,
    /// Centre (m).
    pub x: f64,
    /// Centre (m).
    pub y: f64,
    /// Heading (rad).
    pub heading: f64,
    /// β of a learned car; `None` for the ego and IDM cars.
    pub beta: Option<f64>,
}

/// A frame: the step and every car; `outcome` once the episode has ended.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Step of the episode.
    pub step: u32,
    /// Cars present.
    pub cars: Vec<CarShot>,
    /// How the episode ended, if it had by this frame.
    pub outcome: Option<Outcome>,
}

fn snapshot(w: &World, outcome: Option<Outcome>) -> Frame {
    let cars = (0..N_SLOTS)
        .filter(|&s| w.is_present(s))
        .map(|s| {
            let p = w.position(s);
            CarShot {
                slot: s,
                x: p.x,
                y: p.y,
                heading: w.heading(s),
                beta: (s != EGO && w.driver(s) == Driver::External).then(|| w.beta(s)),
            }
        })
        .collect();
    Frame {
        step: w.step_count(),
        cars,
        outcome,
    }
}

/// Runs the episode of `args` for `ego` and returns the requested frames (a
/// frame after the episode's end shows its last state, with the outcome).
pub fn record(args: &QualitativeArgs, ego: &str) -> Result<Vec<Frame>> {
    let seed = derive_seed(EVAL_SEED_BASE, args.episode);
    let (mix, mut social) = social_set(&args.social, &args.checkpoints, EVAL_SEED_BASE)?;
    let cfg = ScenarioConfig {
        social: mix,
        ..ScenarioConfig::default()
    };
    let mut ego_p = ego_policy(ego_checkpoint(ego)?, &args.checkpoints, EVAL_SEED_BASE)?;
    let mut worlds = vec![World::new(cfg, seed).context("building the world")?];
    let last = args.frames.iter().copied().max().unwrap_or(0);
    let mut frames = Vec::new();
    let mut outcome = None;
    let (mut ea, mut sa) = ([0u8; 1], [0u8; MAX_SOCIAL]);
    for step in 0..=last {
        if args.frames.contains(&step) {
            // After the end the world stays at its last step, so the frame
            // shows (and is captioned with) the step the episode ended at.
            frames.push(snapshot(&worlds[0], outcome));
        }
        if outcome.is_none() && step < last {
            ego_p.act(&worlds, &mut ea)?;
            social.act(&worlds, &mut sa)?;
            outcome = worlds[0].step(ea[0], &sa)?.outcome;
        }
    }
    Ok(frames)
}

/// The colour of a car: the ego black, IDM grey, learned cars from red
/// (β = −3, aggressive) through light grey (0) to blue (β = 3, cooperative).
fn car_color(c: &CarShot) -> RGBColor {
    match c.beta {
        None if c.slot == EGO => RGBColor(20, 20, 20),
        None => RGBColor(150, 150, 150),
        Some(b) => {
            let t = (b / 3.0).clamp(-1.0, 1.0);
            let mix = |a: f64, z: f64, u: f64| (a + (z - a) * u) as u8;
            if t < 0.0 {
                let u = -t;
                RGBColor(mix(200.0, 215.0, u), mix(200.0, 40.0, u), mix(200.0, 40.0, u))
            } else {
                RGBColor(mix(200.0, 30.0, t), mix(200.0, 90.0, t), mix(200.0, 220.0, t))
            }
        }
    }
}

/// Draws rows of frames (one row per ego) into `args.out`.
pub fn draw(args: &QualitativeArgs, rows: &[(String, Vec<Frame>)]) -> Result<()> {
    register_font();
    let cols = args.frames.len().max(1);
    let (pw, ph) = (360u32, 250u32);
    let err = |e: String| anyhow::anyhow!("drawing {}: {e}", args.out.display());
    if let Some(p) = args.out.parent() {
        std::fs::create_dir_all(p)?;
    }
    let tmp = crate::plot::partial_png(&args.out);
    let root = BitMapBackend::new(&tmp, (pw * cols as u32 + 110, ph * rows.len() as u32 + 60)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let title = format!(
        "one {} episode (held-out episode {}), cars coloured by β: red aggressive, blue cooperative, grey IDM, black the ego",
        args.social, args.episode
    );
    root.draw(&Text::new(title, (10, 8), ("sans-serif", 16)))
        .map_err(|e| err(e.to_string()))?;
    let body = root.margin(34, 0, 110, 0);
    let panels = body.split_evenly((rows.len(), cols));
    for (r, (ego, frames)) in rows.iter().enumerate() {
        root.draw(&Text::new(
            ego.clone(),
            (8, 34 + r as i32 * ph as i32 + ph as i32 / 2),
            ("sans-serif", 20),
        ))
        .map_err(|e| err(e.to_string()))?;
        for (c, f) in frames.iter().enumerate() {
            let area = &panels[r * cols + c];
            let caption = match f.outcome {
                Some(o) => format!("step {}: {o:?}", f.step),
                None => format!("step {}", f.step),
            };
            let mut chart = ChartBuilder::on(area)
                .caption(caption, ("sans-serif", 15))
                .margin(4)
                .build_cartesian_2d(-22.0..22.0, -11.0..10.0)
                .map_err(|e| err(e.to_string()))?;
            let road = RGBColor(225, 225, 225);
            for (a, b) in [MAIN_ROAD, SIDE_ROAD] {
                chart
                    .draw_series(std::iter::once(Rectangle::new([(a.x, a.y), (b.x, b.y)], road.filled())))
                    .map_err(|e| err(e.to_string()))?;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(-22.0, LANE_DIVIDER_Y), (22.0, LANE_DIVIDER_Y)],
                    WHITE.stroke_width(2),
                )))
                .map_err(|e| err(e.to_string()))?;
            for car in &f.cars {
                let corners =
                    geometry::car_corners(glam::DVec2::new(car.x, car.y), car.heading.cos(), car.heading.sin());
                let pts: Vec<(f64, f64)> = corners.iter().map(|p| (p.x, p.y)).collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(pts, car_color(car).filled())))
                    .map_err(|e| err(e.to_string()))?;
                if let Some(b) = car.beta {
                    chart
                        .draw_series(std::iter::once(Text::new(
                            format!("{b:+.0}"),
                            (car.x - 1.0, car.y + if car.y > LANE_DIVIDER_Y { 3.6 } else { -1.4 }),
                            ("sans-serif", 12),
                        )))
                        .map_err(|e| err(e.to_string()))?;
                }
            }
        }
    }
    root.present().map_err(|e| err(e.to_string()))?;
    crate::plot::commit_png(&tmp, &args.out)?;
    Ok(())
}

/// Runs `qualitative`.
pub fn run(args: &QualitativeArgs) -> Result<()> {
    anyhow::ensure!(!args.frames.is_empty(), "--frames needs at least one step");
    anyhow::ensure!(!args.egos.is_empty(), "--egos needs at least one ego");
    let mut rows = Vec::new();
    for ego in &args.egos {
        let frames = record(args, ego).with_context(|| format!("the episode of `{ego}`"))?;
        let end = frames.iter().rev().find_map(|f| f.outcome);
        eprintln!(
            "{ego}: {}",
            end.map_or("still running at the last frame".into(), |o| format!("{o:?}"))
        );
        rows.push((ego.clone(), frames));
    }
    draw(args, &rows)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(dir: &std::path::Path) -> QualitativeArgs {
        QualitativeArgs {
            egos: vec!["liu2022".into()],
            social: "a2c_u-3_3".into(),
            frames: vec![0, 5, 400],
            episode: 0,
            checkpoints: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("checkpoints"),
            out: dir.join("q.png"),
        }
    }

    #[test]
    fn frames_follow_the_episode_and_the_strip_is_drawn() {
        let dir = tempfile::tempdir().unwrap();
        let a = args(dir.path());
        let frames = record(&a, "liu2022").unwrap();
        assert_eq!(frames.len(), 3);
        assert_eq!(frames[0].step, 0);
        assert!(frames[0].cars.iter().any(|c| c.slot == EGO));
        assert!(
            frames[0].cars.iter().all(|c| c.slot == EGO || c.beta.is_some()),
            "every social car is learned"
        );
        // 400 steps is past the end of almost every episode: then the frame is the end state.
        let last = &frames[2];
        assert!(
            last.outcome.is_some() == (last.step < 400),
            "{:?} at {}",
            last.outcome,
            last.step
        );
        assert_eq!(
            record(&a, "liu2022").unwrap()[1].cars.len(),
            frames[1].cars.len(),
            "seeded"
        );
        draw(&a, &[("liu2022".into(), frames)]).unwrap();
        assert!(std::fs::metadata(&a.out).unwrap().len() > 1000);
    }

    #[test]
    fn colours_order_aggressive_to_cooperative() {
        let car = |beta| CarShot {
            slot: 1,
            x: 0.0,
            y: 0.0,
            heading: 0.0,
            beta,
        };
        let (red, blue) = (car_color(&car(Some(-3.0))), car_color(&car(Some(3.0))));
        assert!(red.0 > red.2 && blue.2 > blue.0);
        assert_ne!(car_color(&car(None)), red);
    }
}
