//! The top-down view of the intersection, drawn to scale: road and lane
//! markings, the ego's reference path and goal, fading trails, cars as
//! oriented rectangles, the selected car and the collision or goal when an
//! episode ends; in compare mode each world's view is headed by its ego's
//! name and outcome counters. Clicking a car selects it.
//!
//! The simulator drives on the left (lower lane westbound, upper lane
//! eastbound, the ego turns right across the lower lane). The view may be
//! mirrored in x, which reads as a left turn in right-hand traffic as in the
//! paper's figures; the view says which one it shows.

use crate::palette;
use crate::stats::OutcomeStats;
use crate::trails::Trails;
use egui::{Align2, Color32, FontId, Pos2, Rect, Sense, Shape, Stroke, StrokeKind, Ui, Vec2, pos2, vec2};
use glam::DVec2;
use tjunction_core::frame;
use tjunction_core::sim::ego_path::{self, GOAL_X, GOAL_Y_MAX, GOAL_Y_MIN, START_S};
use tjunction_core::sim::geometry::{self, LANE_DIVIDER_Y, MAIN_ROAD, SIDE_ROAD, WINDOW_LEFT, WINDOW_RIGHT};
use tjunction_core::sim::{AgentEvent, Driver, EGO, N_SLOTS, Outcome, World};

/// The part of the plane shown (m): x range, then y range.
const VIEW_X: (f64, f64) = frame::VIEW.0;
const VIEW_Y: (f64, f64) = frame::VIEW.1;

const GRASS: Color32 = Color32::from_rgb(frame::GRASS[0], frame::GRASS[1], frame::GRASS[2]);
const ASPHALT: Color32 = Color32::from_rgb(frame::ASPHALT[0], frame::ASPHALT[1], frame::ASPHALT[2]);
const MARKING: Color32 = Color32::from_rgb(frame::MARKING[0], frame::MARKING[1], frame::MARKING[2]);

/// The map between the plane (m) and the screen (points).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewTransform {
    /// The screen rectangle of the view.
    pub rect: Rect,
    /// Points per metre.
    pub scale: f32,
    /// The plane point at the centre of `rect`.
    pub center: DVec2,
    /// Whether x is mirrored.
    pub mirror: bool,
}

impl ViewTransform {
    /// The largest to-scale view of the intersection that fits `rect`.
    pub fn fit(rect: Rect, mirror: bool) -> Self {
        let w = (VIEW_X.1 - VIEW_X.0) as f32;
        let h = (VIEW_Y.1 - VIEW_Y.0) as f32;
        let scale = (rect.width() / w).min(rect.height() / h).max(0.1);
        Self {
            rect,
            scale,
            center: DVec2::new(0.5 * (VIEW_X.0 + VIEW_X.1), 0.5 * (VIEW_Y.0 + VIEW_Y.1)),
            mirror,
        }
    }

    /// Screen position of a plane point.
    pub fn to_screen(&self, p: DVec2) -> Pos2 {
        let dx = (p.x - self.center.x) as f32 * if self.mirror { -1.0 } else { 1.0 };
        let dy = (p.y - self.center.y) as f32;
        self.rect.center() + vec2(dx * self.scale, -dy * self.scale)
    }

    /// Plane point under a screen position.
    pub fn to_world(&self, p: Pos2) -> DVec2 {
        let d = p - self.rect.center();
        let x = d.x / self.scale * if self.mirror { -1.0 } else { 1.0 };
        DVec2::new(self.center.x + x as f64, self.center.y - (d.y / self.scale) as f64)
    }

    fn rect_of(&self, lo: DVec2, hi: DVec2) -> Rect {
        Rect::from_two_pos(self.to_screen(lo), self.to_screen(hi))
    }
}

/// The four corners of the vehicle in `slot`.
pub fn corners(world: &World, slot: usize) -> [DVec2; 4] {
    if slot == EGO {
        world.ego_corners()
    } else {
        geometry::aabb_corners(world.position(slot))
    }
}

fn inside(poly: &[DVec2; 4], p: DVec2, margin: f64) -> bool {
    (0..4).all(|i| {
        let a = poly[i];
        let b = poly[(i + 1) % 4];
        let e = b - a;
        let cross = e.x * (p.y - a.y) - e.y * (p.x - a.x);
        // Counter-clockwise corners: the inside is to the left of every edge.
        cross >= -margin * e.length()
    })
}

/// The vehicle under plane point `p`, if any (the ego first).
pub fn hit_test(world: &World, p: DVec2) -> Option<usize> {
    (0..N_SLOTS).find(|s| world.is_present(*s) && inside(&corners(world, *s), p, 0.4))
}

/// What the scene needs to draw.
pub struct SceneInput<'a> {
    /// The world.
    pub world: &'a World,
    /// Recent positions.
    pub trails: &'a Trails,
    /// The selected vehicle.
    pub selected: Option<usize>,
    /// Whether x is mirrored.
    pub mirror: bool,
    /// The heading of this view in compare mode (None: no heading).
    pub title: Option<SceneTitle<'a>>,
    /// Whether to draw the colour legend.
    pub legend: bool,
    /// What this view's ego believes of each car, by slot.
    pub beliefs: [Option<tjunction_core::agents::Belief>; N_SLOTS],
}

/// The heading of one world's view in compare mode: its ego and counters.
pub struct SceneTitle<'a> {
    /// The ego's name ("1 ego_liu2022").
    pub name: String,
    /// What the ego is, if known.
    pub about: Option<&'a str>,
    /// Its outcome counters across episodes.
    pub stats: &'a OutcomeStats,
}

/// The counters as one line: "success 3 (60%) · collision 2 · timeout 0, of 5".
pub fn counters_line(stats: &OutcomeStats) -> String {
    let n = stats.total();
    let pct = |k: u32| {
        if n == 0 {
            String::new()
        } else {
            format!(" ({:.0}%)", 100.0 * k as f64 / n as f64)
        }
    };
    let mut line = format!(
        "success {}{} · collision {}{} · timeout {}{}",
        stats.success,
        pct(stats.success),
        stats.failures(),
        pct(stats.failures()),
        stats.timeout,
        pct(stats.timeout)
    );
    line.push_str(&format!(" · {n} episode{}", if n == 1 { "" } else { "s" }));
    line
}

/// What happened in the scene this frame.
pub struct SceneOutput {
    /// The transform used, for mapping cars to the screen.
    pub transform: ViewTransform,
    /// A click: `Some(Some(slot))` on a car, `Some(None)` on empty road.
    pub clicked: Option<Option<usize>>,
}

/// Draws the scene into the rest of `ui` and reports clicks.
pub fn show(ui: &mut Ui, input: &SceneInput<'_>) -> SceneOutput {
    let (rect, response) = ui.allocate_exact_size(ui.available_size().max(Vec2::splat(1.0)), Sense::click());
    response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Canvas, true, "intersection view"));
    let t = ViewTransform::fit(rect, input.mirror);
    let clicked = response.clicked().then(|| {
        response
            .interact_pointer_pos()
            .and_then(|p| hit_test(input.world, t.to_world(p)))
    });
    let painter = ui.painter_at(rect);
    paint_road(&painter, &t);
    paint_path_and_goal(&painter, &t, input.world);
    paint_trails(&painter, &t, input.trails, input.world);
    paint_cars(&painter, &t, input);
    let top = paint_title(&painter, &t, input.title.as_ref());
    paint_outcome(&painter, &t, input.world, top);
    paint_labels(&painter, &t, input.world, input.legend);
    SceneOutput { transform: t, clicked }
}

fn paint_road(painter: &egui::Painter, t: &ViewTransform) {
    painter.rect_filled(t.rect, 0.0, GRASS);
    let clip_x = |x: f64| x.clamp(VIEW_X.0 - 5.0, VIEW_X.1 + 5.0);
    let (lo, hi) = MAIN_ROAD;
    let main = t.rect_of(DVec2::new(clip_x(lo.x), lo.y), DVec2::new(clip_x(hi.x), hi.y));
    painter.rect_filled(main, 0.0, ASPHALT);
    painter.rect_filled(t.rect_of(SIDE_ROAD.0, SIDE_ROAD.1), 0.0, ASPHALT);
    let edge = Stroke::new((0.15 * t.scale).max(1.0), MARKING);
    let line = |a: DVec2, b: DVec2| painter.line_segment([t.to_screen(a), t.to_screen(b)], edge);
    let (x0, x1) = (VIEW_X.0 - 5.0, VIEW_X.1 + 5.0);
    // Road edges, open where the side road joins.
    line(DVec2::new(x0, 8.0), DVec2::new(x1, 8.0));
    line(DVec2::new(x0, 0.0), DVec2::new(SIDE_ROAD.0.x, 0.0));
    line(DVec2::new(SIDE_ROAD.1.x, 0.0), DVec2::new(x1, 0.0));
    line(SIDE_ROAD.0, DVec2::new(SIDE_ROAD.0.x, 0.0));
    line(DVec2::new(SIDE_ROAD.1.x, SIDE_ROAD.0.y), DVec2::new(SIDE_ROAD.1.x, 0.0));
    // The lane divider, dashed.
    let dash = (2.0 * t.scale).max(2.0);
    painter.extend(Shape::dashed_line(
        &[
            t.to_screen(DVec2::new(x0, LANE_DIVIDER_Y)),
            t.to_screen(DVec2::new(x1, LANE_DIVIDER_Y)),
        ],
        edge,
        dash,
        dash,
    ));
    // The traffic window where cars enter and leave.
    let faint = Stroke::new(1.0, Color32::from_white_alpha(50));
    for x in [WINDOW_LEFT, WINDOW_RIGHT] {
        painter.extend(Shape::dashed_line(
            &[t.to_screen(DVec2::new(x, 0.0)), t.to_screen(DVec2::new(x, 8.0))],
            faint,
            4.0,
            4.0,
        ));
    }
    // Direction arrows near both ends of each lane.
    let arrow = Stroke::new((0.25 * t.scale).max(1.0), Color32::from_white_alpha(120));
    for (y, dir) in [(geometry::LOWER_LANE_Y, -1.0), (geometry::UPPER_LANE_Y, 1.0)] {
        for x in [-22.5, 22.5] {
            let tail = t.to_screen(DVec2::new(x - dir * 1.2, y));
            let tip = t.to_screen(DVec2::new(x + dir * 1.2, y));
            painter.arrow(tail, tip - tail, arrow);
        }
    }
}

fn paint_path_and_goal(painter: &egui::Painter, t: &ViewTransform, world: &World) {
    let goal = t.rect_of(DVec2::new(GOAL_X, GOAL_Y_MIN), DVec2::new(VIEW_X.1 + 5.0, GOAL_Y_MAX));
    let reached = world.last_step().outcome == Some(Outcome::Success);
    let alpha = if reached { 110 } else { 40 };
    let [r, g, b, _] = palette::GOAL.to_array();
    painter.rect_filled(goal, 0.0, Color32::from_rgba_unmultiplied(r, g, b, alpha));
    let end = ego_path::goal_s() + 14.0;
    let n = 80;
    let pts: Vec<Pos2> = (0..=n)
        .map(|i| {
            let s = START_S - 4.5 + (end - START_S + 4.5) * i as f64 / n as f64;
            t.to_screen(ego_path::pose(s, 0.0).pos)
        })
        .collect();
    painter.extend(Shape::dashed_line(
        &pts,
        Stroke::new(1.5, Color32::from_rgba_unmultiplied(120, 170, 255, 170)),
        5.0,
        4.0,
    ));
}

fn paint_trails(painter: &egui::Painter, t: &ViewTransform, trails: &Trails, world: &World) {
    for slot in 0..N_SLOTS {
        let trail = trails.get(slot);
        if trail.len() < 2 || !world.is_present(slot) {
            continue;
        }
        let c = palette::car_color(world, slot);
        let n = trail.len();
        for (i, (a, b)) in trail.iter().zip(trail.iter().skip(1)).enumerate() {
            let f = (i + 1) as f32 / n as f32;
            let col = Color32::from_rgba_unmultiplied(c.r(), c.g(), c.b(), (f * 200.0) as u8);
            painter.line_segment(
                [t.to_screen(*a), t.to_screen(*b)],
                Stroke::new((0.35 * t.scale * f).max(1.0), col),
            );
        }
    }
}

fn paint_cars(painter: &egui::Painter, t: &ViewTransform, input: &SceneInput<'_>) {
    let world = input.world;
    for slot in (0..N_SLOTS).rev() {
        if !world.is_present(slot) {
            continue;
        }
        let c = corners(world, slot);
        let pts: Vec<Pos2> = c.iter().map(|p| t.to_screen(*p)).collect();
        let fill = palette::car_color(world, slot);
        let outline = if slot != EGO && world.driver(slot) == Driver::Idm {
            Stroke::new(1.5, Color32::WHITE)
        } else {
            Stroke::new(1.0, Color32::from_black_alpha(200))
        };
        painter.add(Shape::convex_polygon(pts.clone(), fill, outline));
        // A windscreen towards the front (corners 0 and 3 are the front ones).
        let lerp = |a: DVec2, b: DVec2, f: f64| a + (b - a) * f;
        let front = [
            lerp(c[0], c[1], 0.18),
            lerp(c[0], c[1], 0.34),
            lerp(c[3], c[2], 0.34),
            lerp(c[3], c[2], 0.18),
        ];
        let front: Vec<Pos2> = front.iter().map(|p| t.to_screen(*p)).collect();
        painter.add(Shape::convex_polygon(
            front,
            Color32::from_black_alpha(110),
            Stroke::NONE,
        ));
        if input.selected == Some(slot) {
            painter.add(Shape::closed_line(pts, Stroke::new(2.5, palette::SELECTED)));
        }
        if let Some(b) = input.beliefs[slot] {
            // The ego's reading of this car, under it: an IDM driver, or a β.
            let below = t.to_screen(world.position(slot)) + vec2(0.0, 1.4 * t.scale.max(6.0));
            let text = if b.idm > 0.5 {
                format!("IDM {:.0}%", 100.0 * b.idm)
            } else {
                format!("β̂ {:+.1}±{:.1}", b.mean, b.sd)
            };
            painter.text(
                below,
                Align2::CENTER_TOP,
                text,
                FontId::proportional((0.8 * t.scale).clamp(8.0, 11.0)),
                palette::BELIEF,
            );
        }
        if slot != EGO && t.scale >= 6.0 {
            let centre = t.to_screen(world.position(slot));
            let text_col = if fill.r() as u32 + fill.g() as u32 + fill.b() as u32 > 420 {
                Color32::BLACK
            } else {
                Color32::WHITE
            };
            painter.text(
                centre,
                Align2::CENTER_CENTER,
                slot.to_string(),
                FontId::proportional((0.9 * t.scale).clamp(8.0, 13.0)),
                text_col,
            );
        }
    }
}

fn paint_outcome(painter: &egui::Painter, t: &ViewTransform, world: &World, top: f32) {
    let Some(outcome) = world.last_step().outcome else {
        return;
    };
    let ring = |slot: usize, col: Color32| {
        let r = (geometry::CAR_RADIUS as f32 + 0.8) * t.scale;
        painter.circle_stroke(t.to_screen(world.position(slot)), r, Stroke::new(3.0, col));
    };
    let (text, col) = match outcome {
        Outcome::Collision | Outcome::OffRoad => {
            ring(EGO, palette::COLLISION);
            for slot in 1..N_SLOTS {
                if world.is_present(slot) && world.last_step().event[slot] == AgentEvent::Failed {
                    ring(slot, palette::COLLISION);
                }
            }
            let text = if outcome == Outcome::Collision {
                "COLLISION"
            } else {
                "OFF ROAD"
            };
            (text, palette::COLLISION)
        }
        Outcome::Success => {
            ring(EGO, palette::GOAL);
            ("GOAL REACHED", Color32::from_rgb(30, 160, 60))
        }
        Outcome::Timeout => ("TIME LIMIT", Color32::from_gray(110)),
        Outcome::Deadlock => ("DEADLOCK", palette::COLLISION),
    };
    let pos = pos2(t.rect.center().x, t.rect.top() + top + 48.0);
    let galley = painter.layout_no_wrap(text.into(), FontId::proportional(18.0), Color32::WHITE);
    let bg = Rect::from_center_size(pos, galley.size() + vec2(16.0, 6.0));
    painter.rect_filled(bg, 4.0, col);
    painter.galley(bg.center() - galley.size() / 2.0, galley, Color32::WHITE);
}

/// Paints the heading, if any, and returns the height it took.
fn paint_title(painter: &egui::Painter, t: &ViewTransform, title: Option<&SceneTitle<'_>>) -> f32 {
    let Some(title) = title else {
        return 0.0;
    };
    let tl = t.rect.left_top() + vec2(6.0, 4.0);
    let name = painter.layout_no_wrap(title.name.clone(), FontId::proportional(15.0), Color32::WHITE);
    let about = title
        .about
        .map(|a| painter.layout_no_wrap(format!("  {a}"), FontId::proportional(12.0), Color32::from_gray(215)));
    let counters = painter.layout_no_wrap(counters_line(title.stats), FontId::proportional(12.0), Color32::WHITE);
    let h = name.size().y + counters.size().y + 6.0;
    let w = (name.size().x + about.as_ref().map_or(0.0, |a| a.size().x)).max(counters.size().x) + 12.0;
    painter.rect_filled(
        Rect::from_min_size(t.rect.left_top(), vec2(w.min(t.rect.width()), h + 4.0)),
        0.0,
        Color32::from_black_alpha(150),
    );
    let name_w = name.size().x;
    let name_h = name.size().y;
    painter.galley(tl, name, Color32::WHITE);
    if let Some(about) = about {
        let y = tl.y + name_h - about.size().y - 1.0;
        painter.galley(pos2(tl.x + name_w, y), about, Color32::WHITE);
    }
    painter.galley(tl + vec2(0.0, name_h + 2.0), counters, Color32::WHITE);
    h + 4.0
}

fn paint_labels(painter: &egui::Painter, t: &ViewTransform, world: &World, legend: bool) {
    let small = FontId::proportional(11.0);
    let text_col = palette::LIGHT_TEXT;
    let view = if t.mirror {
        "mirrored in x: right-hand traffic, ego turns left"
    } else {
        "as simulated: left-hand traffic, ego turns right"
    };
    let dt = world.config().dt;
    let time = format!(
        "t = {:.1} s   step {}/{}   seed {}",
        world.step_count() as f64 * dt,
        world.step_count(),
        world.config().time_limit,
        world.seed()
    );
    // Scale bar: 5 m, bottom left, with the view and clock lines above it.
    // The bottom-left corner is grass in every layout, so nothing here
    // covers a road or a car (at the top left they covered the far lane).
    let bl = t.rect.left_bottom() + vec2(10.0, -12.0);
    let lines = [
        painter.layout_no_wrap(view.to_owned(), small.clone(), text_col),
        painter.layout_no_wrap(time, small.clone(), text_col),
    ];
    let line_h = lines[0].size().y + 1.0;
    let w = lines.iter().map(|g| g.size().x).fold(0.0, f32::max);
    let text_top = bl + vec2(0.0, -12.0 - 2.0 * line_h);
    painter.rect_filled(
        Rect::from_min_size(text_top - vec2(4.0, 2.0), vec2(w + 8.0, 2.0 * line_h + 4.0)),
        3.0,
        Color32::from_black_alpha(120),
    );
    for (i, galley) in lines.into_iter().enumerate() {
        painter.galley(text_top + vec2(0.0, i as f32 * line_h), galley, text_col);
    }
    let len = 5.0 * t.scale;
    let bar = Stroke::new(2.0, text_col);
    painter.line_segment([bl, bl + vec2(len, 0.0)], bar);
    for x in [0.0, len] {
        painter.line_segment([bl + vec2(x, -4.0), bl + vec2(x, 0.0)], bar);
    }
    painter.text(
        bl + vec2(len + 4.0, 0.0),
        Align2::LEFT_CENTER,
        "5 m",
        small.clone(),
        text_col,
    );
    if legend {
        paint_legend(painter, t, &small);
    }
}

fn paint_legend(painter: &egui::Painter, t: &ViewTransform, font: &FontId) {
    let items: [(&str, Color32, bool); 5] = [
        ("ego", palette::EGO_BLUE, false),
        ("β < 0 aggressive", palette::beta_color(-2.0), false),
        ("β > 0 cooperative", palette::beta_color(2.0), false),
        (
            "IDM aggressive",
            palette::trait_color(tjunction_core::sim::Trait::Aggressive),
            true,
        ),
        (
            "IDM conservative",
            palette::trait_color(tjunction_core::sim::Trait::Conservative),
            true,
        ),
    ];
    let line_h = 13.0;
    // The legend's width (points), from the view's right edge.
    let width = 118.0;
    let mut pos = t.rect.right_bottom() + vec2(-width, -(line_h * items.len() as f32) - 20.0);
    let bg = Rect::from_min_size(pos - vec2(5.0, 3.0), vec2(width, line_h * items.len() as f32 + 18.0));
    painter.rect_filled(bg, 3.0, Color32::from_black_alpha(120));
    for (label, col, idm) in items {
        let sw = Rect::from_min_size(pos + vec2(0.0, 2.0), Vec2::new(14.0, 8.0));
        painter.rect_filled(sw, 1.0, col);
        if idm {
            painter.rect_stroke(sw, 1.0, Stroke::new(1.0, Color32::WHITE), StrokeKind::Outside);
        }
        painter.text(
            pos + vec2(19.0, 0.0),
            Align2::LEFT_TOP,
            label,
            font.clone(),
            palette::LIGHT_TEXT,
        );
        pos.y += line_h;
    }
    painter.text(
        pos,
        Align2::LEFT_TOP,
        "darker = stronger β",
        font.clone(),
        Color32::from_gray(200),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use tjunction_core::sim::ScenarioConfig;

    #[test]
    fn transform_round_trips_and_mirrors() {
        let rect = Rect::from_min_size(pos2(10.0, 20.0), vec2(500.0, 300.0));
        for mirror in [false, true] {
            let t = ViewTransform::fit(rect, mirror);
            let p = DVec2::new(7.5, -3.0);
            let back = t.to_world(t.to_screen(p));
            assert!((back - p).length() < 1e-4, "{back}");
        }
        let a = ViewTransform::fit(rect, false).to_screen(DVec2::new(10.0, 0.0));
        let b = ViewTransform::fit(rect, true).to_screen(DVec2::new(10.0, 0.0));
        assert!(a.x > rect.center().x && b.x < rect.center().x);
    }

    #[test]
    fn clicks_find_cars() {
        let w = World::new(ScenarioConfig::default(), 1).unwrap();
        assert_eq!(hit_test(&w, w.position(EGO)), Some(EGO));
        let car = (1..N_SLOTS).find(|s| w.is_present(*s)).unwrap();
        assert_eq!(hit_test(&w, w.position(car) + DVec2::new(2.0, 0.5)), Some(car));
        assert_eq!(hit_test(&w, DVec2::new(0.0, 9.5)), None);
    }
}
