//! The trait-inference VAE pipeline (`method.md` §5, step 5 of §6):
//! [`collect()`] records labelled history windows of IDM social cars while
//! the ego waits, [`train`] pretrains the VAE on them and saves the `vae`
//! checkpoint, and [`crate::eval::vae_report`] measures how well the latent mean μ
//! separates the two traits on held-out episodes (also on its own, for a
//! saved checkpoint: `vae-report`).
//!
//! The data set is one safetensors file of parallel arrays, one entry per
//! window (see [`WindowSet`]).

pub mod collect;
pub mod resume;
pub mod train;

pub use collect::{CollectArgs, collect};
pub use train::{PretrainVaeArgs, pretrain_vae};

use anyhow::{Context, Result, bail, ensure};
use candle_core::{DType, Device, Tensor};
use std::collections::HashMap;
use std::path::Path;
use tjunction_core::obs::HIST_OBS_DIM;

/// Where `collect` writes and `pretrain-vae` reads by default.
pub const DEFAULT_DATA: &str = "data/vae_windows.safetensors";

/// Labelled history windows, as parallel arrays over windows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WindowSet {
    /// Flat history rows, `len × HIST_OBS_DIM` (`obs::history` layout).
    pub rows: Vec<f32>,
    /// Trait of the car: 1 = conservative, 0 = aggressive.
    pub label: Vec<u8>,
    /// 1 where the window belongs to a held-out episode (never trained on).
    pub held_out: Vec<u8>,
    /// 1 for an upper-lane (eastbound) car, 0 for a lower-lane one.
    pub upper_lane: Vec<u8>,
    /// Episode the window came from (unique within the file), so splits
    /// can keep a car's windows together.
    pub episode: Vec<u32>,
    /// 1 for a car driven by a learned social policy (its `label` is then
    /// meaningless: the trait reports score IDM cars only), 0 for IDM.
    /// Sets written before this field existed load as all IDM.
    pub learned: Vec<u8>,
}

impl WindowSet {
    /// Number of windows.
    pub fn len(&self) -> usize {
        self.label.len()
    }

    /// Whether there are no windows.
    pub fn is_empty(&self) -> bool {
        self.label.is_empty()
    }

    /// The history row of window `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.rows[i * HIST_OBS_DIM..(i + 1) * HIST_OBS_DIM]
    }

    /// Appends one window.
    pub fn push(&mut self, row: &[f32], label: u8, held_out: u8, upper_lane: u8, episode: u32) {
        self.rows.extend_from_slice(row);
        self.label.push(label);
        self.held_out.push(held_out);
        self.upper_lane.push(upper_lane);
        self.episode.push(episode);
        self.learned.push(0);
    }

    /// Appends one window of a learned social car.
    pub fn push_learned(&mut self, row: &[f32], held_out: u8, upper_lane: u8, episode: u32) {
        self.push(row, 0, held_out, upper_lane, episode);
        if let Some(l) = self.learned.last_mut() {
            *l = 1;
        }
    }

    /// The windows of IDM cars (the ones with a trait label).
    pub fn idm_only(&self) -> WindowSet {
        let idx: Vec<usize> = (0..self.len()).filter(|&i| self.learned[i] == 0).collect();
        self.select(&idx)
    }

    /// Fraction of windows from learned cars.
    pub fn learned_fraction(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        self.learned.iter().map(|&l| l as f64).sum::<f64>() / self.len() as f64
    }

    /// The windows at `idx`, in that order.
    pub fn select(&self, idx: &[usize]) -> WindowSet {
        let mut out = WindowSet {
            rows: Vec::with_capacity(idx.len() * HIST_OBS_DIM),
            ..WindowSet::default()
        };
        for &i in idx {
            out.push(
                self.row(i),
                self.label[i],
                self.held_out[i],
                self.upper_lane[i],
                self.episode[i],
            );
            if let Some(l) = out.learned.last_mut() {
                *l = self.learned[i];
            }
        }
        out
    }

    /// The windows with `held_out == flag`.
    pub fn split(&self, flag: u8) -> WindowSet {
        let idx: Vec<usize> = (0..self.len()).filter(|&i| self.held_out[i] == flag).collect();
        self.select(&idx)
    }

    /// Fraction of conservative windows.
    pub fn conservative_fraction(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        self.label.iter().map(|&l| l as f64).sum::<f64>() / self.len() as f64
    }

    fn check(&self) -> Result<()> {
        let n = self.len();
        ensure!(
            self.rows.len() == n * HIST_OBS_DIM,
            "rows hold {} values for {n} windows",
            self.rows.len()
        );
        ensure!(
            self.held_out.len() == n
                && self.upper_lane.len() == n
                && self.episode.len() == n
                && self.learned.len() == n,
            "the arrays of the window set have different lengths"
        );
        ensure!(self.label.iter().all(|&l| l <= 1), "labels must be 0 or 1");
        ensure!(self.learned.iter().all(|&l| l <= 1), "learned flags must be 0 or 1");
        ensure!(
            self.rows.iter().all(|v| v.is_finite()),
            "history rows hold non-finite values"
        );
        Ok(())
    }

    /// Writes the set to `path` as safetensors (atomically: a temporary
    /// file, then a rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        self.check()?;
        ensure!(!self.is_empty(), "refusing to save an empty window set");
        let dev = Device::Cpu;
        let n = self.len();
        let mut t: HashMap<&str, Tensor> = HashMap::new();
        t.insert("rows", Tensor::from_slice(&self.rows, (n, HIST_OBS_DIM), &dev)?);
        t.insert("label", Tensor::from_slice(&self.label, n, &dev)?);
        t.insert("held_out", Tensor::from_slice(&self.held_out, n, &dev)?);
        t.insert("upper_lane", Tensor::from_slice(&self.upper_lane, n, &dev)?);
        t.insert("episode", Tensor::from_slice(&self.episode, n, &dev)?);
        t.insert("learned", Tensor::from_slice(&self.learned, n, &dev)?);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
        }
        let tmp = path.with_extension("safetensors.tmp");
        candle_core::safetensors::save(&t, &tmp).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
        Ok(())
    }

    /// Reads a set written by [`save`](Self::save), checking every array.
    pub fn load(path: &Path) -> Result<Self> {
        let t = candle_core::safetensors::load(path, &Device::Cpu).with_context(|| {
            format!(
                "reading window set {} (run `collect` first to create it)",
                path.display()
            )
        })?;
        let get = |name: &str, dtype: DType| -> Result<Tensor> {
            let x = t
                .get(name)
                .with_context(|| format!("{} lacks tensor `{name}`", path.display()))?;
            if x.dtype() != dtype {
                bail!(
                    "tensor `{name}` in {} has dtype {:?}, expected {dtype:?}",
                    path.display(),
                    x.dtype()
                );
            }
            Ok(x.clone())
        };
        let rows = get("rows", DType::F32)?;
        let (_, w) = rows
            .dims2()
            .with_context(|| format!("tensor `rows` in {} is not 2-D", path.display()))?;
        ensure!(
            w == HIST_OBS_DIM,
            "rows in {} have width {w}, expected {HIST_OBS_DIM}",
            path.display()
        );
        let label: Vec<u8> = get("label", DType::U8)?.to_vec1()?;
        let learned = if t.contains_key("learned") {
            get("learned", DType::U8)?.to_vec1()?
        } else {
            vec![0; label.len()]
        };
        let set = WindowSet {
            rows: rows.flatten_all()?.to_vec1()?,
            label,
            held_out: get("held_out", DType::U8)?.to_vec1()?,
            upper_lane: get("upper_lane", DType::U8)?.to_vec1()?,
            episode: get("episode", DType::U32)?.to_vec1()?,
            learned,
        };
        set.check()
            .with_context(|| format!("window set {} is inconsistent", path.display()))?;
        Ok(set)
    }
}

/// Number of valid steps of a history row.
pub fn valid_steps(row: &[f32]) -> usize {
    row[tjunction_core::obs::HIST_MASK_OFFSET..]
        .iter()
        .filter(|&&m| m > 0.5)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_set_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.safetensors");
        let mut s = WindowSet::default();
        let row: Vec<f32> = (0..HIST_OBS_DIM).map(|i| i as f32 * 0.01).collect();
        s.push(&row, 1, 0, 1, 7);
        s.push(&row, 0, 1, 0, 9);
        s.push_learned(&row, 1, 1, 10);
        s.save(&path).unwrap();
        let back = WindowSet::load(&path).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.split(1).episode, vec![9, 10]);
        assert_eq!(back.split(1).learned, vec![0, 1]);
        assert_eq!(back.idm_only().episode, vec![7, 9]);
        assert!((s.idm_only().conservative_fraction() - 0.5).abs() < 1e-12);
        assert!(WindowSet::load(&dir.path().join("missing.safetensors")).is_err());
        std::fs::write(&path, b"junk").unwrap();
        assert!(WindowSet::load(&path).is_err());
    }
}
