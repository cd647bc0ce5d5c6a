//! Episode statistics: outcome counters across episodes and the ego's
//! per-step speed and reward in the current episode.

use tjunction_core::sim::Outcome;

/// How many episodes ended which way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OutcomeStats {
    /// The ego reached its goal.
    pub success: u32,
    /// The ego hit a car.
    pub collision: u32,
    /// The ego left the road (evaluations count it as a collision).
    pub off_road: u32,
    /// The time limit was reached.
    pub timeout: u32,
}

impl OutcomeStats {
    /// Counts one finished episode.
    pub fn record(&mut self, outcome: Outcome) {
        match outcome {
            Outcome::Success => self.success += 1,
            Outcome::Collision => self.collision += 1,
            Outcome::OffRoad => self.off_road += 1,
            // Only a trainer switches deadlock endings on; they are ego failures.
            Outcome::Deadlock => self.collision += 1,
            Outcome::Timeout => self.timeout += 1,
        }
    }

    /// Finished episodes.
    pub fn total(&self) -> u32 {
        self.success + self.collision + self.off_road + self.timeout
    }

    /// Collisions and off-road exits together.
    pub fn failures(&self) -> u32 {
        self.collision + self.off_road
    }
}

/// The ego's speed and reward at every step of the current episode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeSeries {
    /// (step, speed in m/s), starting with step 0.
    pub speed: Vec<[f64; 2]>,
    /// (step, reward r⁰ of that step).
    pub reward: Vec<[f64; 2]>,
    /// Sum of the rewards so far.
    pub episode_return: f64,
}

impl EpisodeSeries {
    /// A series starting at speed `v0`.
    pub fn new(v0: f64) -> Self {
        Self {
            speed: vec![[0.0, v0]],
            ..Default::default()
        }
    }

    /// Appends step `step`.
    pub fn push(&mut self, step: u32, speed: f64, reward: f64) {
        self.speed.push([step as f64, speed]);
        self.reward.push([step as f64, reward]);
        self.episode_return += reward;
    }
}

/// The outcome counters of every ego as a small table: a column per ego
/// (`#1`, `#2`, as the views are numbered; its name on hover), a row per
/// outcome, counts and shares. `egos`: each ego's name and counters, in the
/// order of the views (the caller reads them off the runner's seats, so
/// this file need not know them).
pub fn show(ui: &mut egui::Ui, egos: &[(String, OutcomeStats)]) {
    let Some((_, first)) = egos.first() else {
        return;
    };
    let n = first.total();
    ui.strong(format!("Outcomes ({n} episode{})", if n == 1 { "" } else { "s" }));
    let cell = |stats: &OutcomeStats, k: u32| {
        if stats.total() == 0 {
            k.to_string()
        } else {
            format!("{k} ({:.0}%)", 100.0 * k as f64 / stats.total() as f64)
        }
    };
    egui::Grid::new("outcomes").num_columns(1 + egos.len()).show(ui, |ui| {
        if egos.len() > 1 {
            ui.label("");
            for (i, (name, _)) in egos.iter().enumerate() {
                ui.strong(format!("#{}", i + 1)).on_hover_text(name);
            }
            ui.end_row();
        }
        type Count = fn(&OutcomeStats) -> u32;
        let rows: [(&str, Count); 4] = [
            ("success", |s| s.success),
            ("collision", |s| s.collision),
            ("off road", |s| s.off_road),
            ("timeout", |s| s.timeout),
        ];
        for (label, count) in rows {
            ui.label(label);
            for (_, stats) in egos {
                ui.label(cell(stats, count(stats)));
            }
            ui.end_row();
        }
    });
}
