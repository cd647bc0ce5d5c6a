//! The curriculum over the dial of `train-ego --social-beta-from`: the
//! range each learned car's β is drawn from moves linearly from a start
//! range to the training range over the first part of the run, then stays.
//! Beyond the paper, whose robust ego meets one fixed range throughout.

use super::args::{TrainEgoArgs, parse_range};
use anyhow::Result;
use tjunction_core::sim::{BetaDist, ScenarioConfig};

/// Where the range starts, where it ends, and the share of the run it moves over.
#[derive(Clone, Debug, PartialEq)]
pub struct BetaCurriculum {
    from: (f64, f64),
    to: (f64, f64),
    ramp: f64,
}

impl BetaCurriculum {
    /// The curriculum of `args` over the training scenario `cfg` (whose
    /// range, `--social-beta` or the set's own, is where it ends), or `None`
    /// without `--social-beta-from`.
    pub fn from_args(args: &TrainEgoArgs, cfg: &ScenarioConfig) -> Result<Option<Self>> {
        let Some(range) = args.social_beta_from.as_deref() else {
            return Ok(None);
        };
        let from = parse_range("--social-beta-from", range)?;
        let BetaDist::Uniform { lo, hi } = cfg.social.beta else {
            anyhow::bail!(
                "--social-beta-from needs a meta-policy --social set (meta, meta_wo_guides, meta_u-3_3), got `{}`",
                args.social
            );
        };
        let ramp = args.social_beta_ramp;
        anyhow::ensure!(
            ramp > 0.0 && ramp <= 1.0,
            "--social-beta-ramp must be in (0, 1], got {ramp}"
        );
        Ok(Some(Self {
            from,
            to: (lo, hi),
            ramp,
        }))
    }

    /// The range at fraction `frac` of the run (updates done over all).
    pub fn at(&self, frac: f64) -> BetaDist {
        let t = (frac / self.ramp).clamp(0.0, 1.0);
        let mix = |a: f64, b: f64| a + t * (b - a);
        BetaDist::Uniform {
            lo: mix(self.from.0, self.to.0),
            hi: mix(self.from.1, self.to.1),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests fail loudly by design

    use super::*;
    use clap::Parser;

    fn parse(extra: &[&str]) -> TrainEgoArgs {
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            args: TrainEgoArgs,
        }
        let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/checkpoints");
        let argv = ["train-ego", "--inputs", shipped];
        Cli::try_parse_from(argv.iter().chain(extra)).unwrap().args
    }

    fn curriculum(extra: &[&str]) -> Result<Option<BetaCurriculum>> {
        let args = parse(extra);
        let (cfg, _) = super::super::run::training_scenario(&args)?;
        BetaCurriculum::from_args(&args, &cfg)
    }

    #[test]
    fn the_range_moves_from_the_start_to_the_training_range_then_stays() {
        let c = curriculum(&[
            "--social",
            "meta_u-3_3",
            "--social-beta",
            "-3,0",
            "--social-beta-from",
            "-3,3",
            "--social-beta-ramp",
            "0.5",
        ])
        .unwrap()
        .unwrap();
        assert_eq!(c.at(0.0), BetaDist::Uniform { lo: -3.0, hi: 3.0 });
        assert_eq!(c.at(0.25), BetaDist::Uniform { lo: -3.0, hi: 1.5 });
        for frac in [0.5, 0.75, 1.0] {
            assert_eq!(c.at(frac), BetaDist::Uniform { lo: -3.0, hi: 0.0 }, "at {frac}");
        }
        // Without --social-beta it ends at the set's own range.
        let own = curriculum(&["--social", "meta", "--social-beta-from", "1,3"])
            .unwrap()
            .unwrap();
        let (meta, _) = super::super::run::training_scenario(&parse(&["--social", "meta"])).unwrap();
        assert_eq!(own.at(1.0), meta.social.beta);
        assert_eq!(own.at(0.0), BetaDist::Uniform { lo: 1.0, hi: 3.0 });
        assert!(
            curriculum(&["--social", "meta"]).unwrap().is_none(),
            "none unless asked"
        );
    }

    #[test]
    fn bad_curricula_are_refused() {
        for bad in [
            "--social a2c_u-1_3 --social-beta-from -1,3",
            "--social-beta-from -1,3",
            "--social meta --social-beta-from 2,1",
            "--social meta --social-beta-from -4,1",
            "--social meta --social-beta-from x",
            "--social meta --social-beta-from -1,3 --social-beta-ramp 0",
            "--social meta --social-beta-from -1,3 --social-beta-ramp 1.5",
        ] {
            let argv: Vec<&str> = bad.split_whitespace().collect();
            let err = curriculum(&argv).err().map(|e| format!("{e:#}"));
            assert!(err.is_some_and(|e| e.contains("--social-beta")), "{bad:?}");
        }
    }
}
