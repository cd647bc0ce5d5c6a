//! The scene as an RGB frame, drawn on the CPU: the road, the goal and every
//! car in the viewer's colours (the ego blue; learned cars red below β = 0
//! and green above, darker the stronger; IDM cars by their trait). Python's
//! `render_mode="rgb_array"` returns these frames, so a wheel needs no GPU.
//! The colours live here so the viewer and the frames share them.
//!
//! A small rasteriser of its own: axis-aligned rectangles and convex
//! quadrilaterals (the cars, the ego's turning box) filled by their
//! half-planes, tested at each pixel's centre. No allocation per frame
//! beyond the caller's buffer.

use crate::error::{Result, SimError};
use crate::sim::ego_path::{GOAL_X, GOAL_Y_MAX, GOAL_Y_MIN};
use crate::sim::geometry::{self, LANE_DIVIDER_Y, MAIN_ROAD, SIDE_ROAD, WINDOW_LEFT, WINDOW_RIGHT};
use crate::sim::{Driver, EGO, N_SLOTS, Trait, World};
use glam::DVec2;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// The ego.
pub const EGO_BLUE: Rgb = [40, 100, 230];
/// A learned car with β = 0.
pub const NEUTRAL: Rgb = [214, 212, 200];
/// The |β| at which a car's colour is darkest.
pub const BETA_FULL: f64 = 3.0;
/// Grass around the road.
pub const GRASS: Rgb = [72, 96, 70];
/// The road.
pub const ASPHALT: Rgb = [58, 60, 64];
/// Road markings.
pub const MARKING: Rgb = [235, 235, 228];
/// The goal region (drawn faintly over the road).
pub const GOAL: Rgb = [60, 220, 90];

/// The part of the plane a frame shows (m): x, then y.
pub const VIEW: ((f64, f64), (f64, f64)) = ((-25.0, 25.0), (-10.5, 10.5));

fn lerp(a: Rgb, b: Rgb, t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    std::array::from_fn(|i| (a[i] as f64 + (b[i] as f64 - a[i] as f64) * t).round() as u8)
}

/// The colour of preference β: red below 0, green above, darker with |β|.
pub fn beta_rgb(beta: f64) -> Rgb {
    let t = (beta.abs() / BETA_FULL).clamp(0.0, 1.0);
    if beta < 0.0 {
        lerp([250, 185, 178], [125, 8, 8], t)
    } else if beta > 0.0 {
        lerp([185, 236, 182], [8, 100, 30], t)
    } else {
        NEUTRAL
    }
}

/// The colour of an IDM driver's trait.
pub fn trait_rgb(tr: Trait) -> Rgb {
    match tr {
        Trait::Aggressive => [222, 86, 66],
        Trait::Conservative => [86, 178, 96],
    }
}

/// The fill colour of the vehicle in `slot`.
pub fn car_rgb(world: &World, slot: usize) -> Rgb {
    if slot == EGO {
        EGO_BLUE
    } else {
        match world.driver(slot) {
            Driver::External => beta_rgb(world.beta(slot)),
            Driver::Idm => trait_rgb(world.trait_of(slot)),
        }
    }
}

/// Plane to pixel coordinates of a `width × height` frame.
struct View {
    scale: f64,
    cx: f64,
    cy: f64,
    mirror: f64,
    w: usize,
    h: usize,
}

impl View {
    fn new(w: usize, h: usize, mirror: bool) -> Self {
        let ((x0, x1), (y0, y1)) = VIEW;
        let scale = (w as f64 / (x1 - x0)).min(h as f64 / (y1 - y0));
        Self {
            scale,
            cx: 0.5 * (x0 + x1),
            cy: 0.5 * (y0 + y1),
            mirror: if mirror { -1.0 } else { 1.0 },
            w,
            h,
        }
    }

    fn px(&self, p: DVec2) -> DVec2 {
        DVec2::new(
            0.5 * self.w as f64 + (p.x - self.cx) * self.mirror * self.scale,
            0.5 * self.h as f64 - (p.y - self.cy) * self.scale,
        )
    }
}

fn blend(out: &mut [u8], at: usize, c: Rgb, alpha: f64) {
    for k in 0..3 {
        let v = out[at + k] as f64;
        out[at + k] = (v + (c[k] as f64 - v) * alpha).round() as u8;
    }
}

/// Fills the convex polygon `poly` (plane coordinates, either winding).
fn fill(out: &mut [u8], v: &View, poly: &[DVec2], c: Rgb, alpha: f64) {
    let pts: Vec<DVec2> = poly.iter().map(|p| v.px(*p)).collect();
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for p in &pts {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let x0 = lo.x.floor().max(0.0) as usize;
    let y0 = lo.y.floor().max(0.0) as usize;
    let x1 = (hi.x.ceil().max(0.0) as usize).min(v.w);
    let y1 = (hi.y.ceil().max(0.0) as usize).min(v.h);
    let n = pts.len();
    // The signed area gives the winding, so either order fills.
    let area: f64 = (0..n).map(|i| pts[i].perp_dot(pts[(i + 1) % n])).sum();
    let sign = if area < 0.0 { -1.0 } else { 1.0 };
    for y in y0..y1 {
        for x in x0..x1 {
            let q = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            let inside = (0..n).all(|i| {
                let (a, b) = (pts[i], pts[(i + 1) % n]);
                sign * (b - a).perp_dot(q - a) >= 0.0
            });
            if inside {
                blend(out, (y * v.w + x) * 3, c, alpha);
            }
        }
    }
}

fn rect(out: &mut [u8], v: &View, lo: DVec2, hi: DVec2, c: Rgb, alpha: f64) {
    let poly = [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)];
    fill(out, v, &poly, c, alpha);
}

/// Draws `world` into `out`, a `width × height × 3` RGB buffer (row by row,
/// top row first), mirrored in x (right-hand traffic, as the viewer shows
/// it by default) if `mirror`. Fails on a buffer of the wrong length.
pub fn draw(world: &World, width: usize, height: usize, mirror: bool, out: &mut [u8]) -> Result<()> {
    if out.len() != width * height * 3 || width == 0 || height == 0 {
        return Err(SimError::BadLength {
            name: "frame",
            got: out.len(),
            expected: width * height * 3,
        });
    }
    let v = View::new(width, height, mirror);
    for px in out.chunks_exact_mut(3) {
        px.copy_from_slice(&GRASS);
    }
    let ((x0, x1), _) = VIEW;
    let (lo, hi) = MAIN_ROAD;
    rect(
        out,
        &v,
        DVec2::new(lo.x.max(x0 - 5.0), lo.y),
        DVec2::new(hi.x.min(x1 + 5.0), hi.y),
        ASPHALT,
        1.0,
    );
    rect(out, &v, SIDE_ROAD.0, SIDE_ROAD.1, ASPHALT, 1.0);
    // Markings: the road's edges and the lane divider, dashed; the traffic window faintly.
    let line_w = 0.15;
    for y in [0.0, 8.0] {
        rect(
            out,
            &v,
            DVec2::new(x0 - 5.0, y - line_w),
            DVec2::new(x1 + 5.0, y + line_w),
            MARKING,
            1.0,
        );
    }
    let mut x = x0 - 5.0;
    while x < x1 + 5.0 {
        rect(
            out,
            &v,
            DVec2::new(x, LANE_DIVIDER_Y - line_w),
            DVec2::new(x + 2.0, LANE_DIVIDER_Y + line_w),
            MARKING,
            1.0,
        );
        x += 4.0;
    }
    for wx in [WINDOW_LEFT, WINDOW_RIGHT] {
        rect(
            out,
            &v,
            DVec2::new(wx - 0.05, 0.0),
            DVec2::new(wx + 0.05, 8.0),
            MARKING,
            0.2,
        );
    }
    // The side road joins the main road: its mouth is open.
    rect(
        out,
        &v,
        DVec2::new(SIDE_ROAD.0.x, -line_w),
        DVec2::new(SIDE_ROAD.1.x, line_w),
        ASPHALT,
        1.0,
    );
    rect(
        out,
        &v,
        DVec2::new(GOAL_X, GOAL_Y_MIN),
        DVec2::new(x1 + 5.0, GOAL_Y_MAX),
        GOAL,
        0.16,
    );
    for slot in (0..N_SLOTS).rev() {
        if !world.is_present(slot) {
            continue;
        }
        let corners = if slot == EGO {
            world.ego_corners()
        } else {
            geometry::aabb_corners(world.position(slot))
        };
        fill(out, &v, &corners, car_rgb(world, slot), 1.0);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::sim::ScenarioConfig;

    #[test]
    fn a_frame_shows_the_road_and_every_car_in_its_colour() {
        let w = World::new(ScenarioConfig::default(), 4).unwrap();
        let (width, height) = (400, 168);
        let mut f = vec![0u8; width * height * 3];
        draw(&w, width, height, false, &mut f).unwrap();
        let at = |p: DVec2| {
            let v = View::new(width, height, false);
            let q = v.px(p);
            let i = (q.y as usize * width + q.x as usize) * 3;
            [f[i], f[i + 1], f[i + 2]]
        };
        assert_eq!(at(DVec2::new(-24.0, -9.0)), GRASS);
        assert_eq!(at(w.position(EGO)), EGO_BLUE);
        let mut cars = 0;
        for slot in 1..N_SLOTS {
            if w.is_present(slot) && w.position(slot).x.abs() < 24.0 {
                assert_eq!(at(w.position(slot)), car_rgb(&w, slot), "slot {slot}");
                cars += 1;
            }
        }
        assert!(cars > 0);
        // Mirrored, the ego (near x = 0) stays, a car moves to the other side.
        let mut m = vec![0u8; width * height * 3];
        draw(&w, width, height, true, &mut m).unwrap();
        assert_ne!(f, m);
        assert!(draw(&w, width, height, false, &mut f[..9]).is_err());
    }

    #[test]
    fn colours_follow_the_dial() {
        assert_eq!(beta_rgb(0.0), NEUTRAL);
        assert!(beta_rgb(-3.0)[0] > beta_rgb(-3.0)[1], "aggressive is red");
        assert!(beta_rgb(3.0)[1] > beta_rgb(3.0)[0], "cooperative is green");
        assert!(beta_rgb(3.0)[1] < beta_rgb(0.5)[1], "darker the stronger");
    }
}
