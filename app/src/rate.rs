//! Measured rates: frames drawn per second and lockstep simulation steps
//! per second over the last second, from the frame times egui reports (no
//! clock of its own), so the viewer can show how fast it really runs.

use std::collections::VecDeque;

/// The span of the measurement (s).
pub const WINDOW_S: f64 = 1.0;

/// The frames of the last [`WINDOW_S`] seconds: (time in s, steps taken so far).
#[derive(Clone, Debug, Default)]
pub struct RateMeter {
    samples: VecDeque<(f64, u64)>,
}

impl RateMeter {
    /// Records a frame drawn at `time` (s, increasing) after `total_steps` steps in all.
    pub fn record(&mut self, time: f64, total_steps: u64) {
        if self.samples.back().is_some_and(|(t, _)| time < *t) {
            self.samples.clear();
        }
        self.samples.push_back((time, total_steps));
        while self.samples.len() > 2 && self.samples.front().is_some_and(|(t, _)| time - t > WINDOW_S) {
            self.samples.pop_front();
        }
    }

    fn span(&self) -> Option<(f64, u64, usize)> {
        let (t0, s0) = *self.samples.front()?;
        let (t1, s1) = *self.samples.back()?;
        (t1 > t0).then(|| (t1 - t0, s1.saturating_sub(s0), self.samples.len() - 1))
    }

    /// Frames per second, once two frames are known.
    pub fn frames_per_s(&self) -> Option<f64> {
        self.span().map(|(dt, _, frames)| frames as f64 / dt)
    }

    /// Simulation steps per second, once two frames are known.
    pub fn steps_per_s(&self) -> Option<f64> {
        self.span().map(|(dt, steps, _)| steps as f64 / dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_over_the_last_second() {
        let mut m = RateMeter::default();
        assert_eq!(m.frames_per_s(), None);
        for i in 0..=120u64 {
            m.record(i as f64 / 60.0, 17 * i);
        }
        assert!((m.frames_per_s().unwrap() - 60.0).abs() < 1e-9);
        assert!((m.steps_per_s().unwrap() - 1020.0).abs() < 1e-6);
        m.record(0.0, 0);
        assert_eq!(m.frames_per_s(), None, "a clock that went back starts over");
    }
}
