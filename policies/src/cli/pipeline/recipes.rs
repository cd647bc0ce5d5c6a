//! What the pipeline trains: each ego's recipe ([`Ego`]: its flags, seed
//! and budget) and the shipped training budgets ([`budget`]).

/// An ego the pipeline trains: its checkpoint, its `train-ego` flags (but
/// the seed and the directories), its shipped seed and its budget.
#[derive(Clone, Copy)]
pub(super) struct Ego {
    pub(super) name: &'static str,
    pub(super) flags: &'static [&'static str],
    /// Its learned social set (`--social`), if not IDM only.
    pub(super) social: Option<&'static str>,
    pub(super) seed: u64,
    pub(super) samples: u64,
    /// Whether it trains `--seeds` seeds (else one).
    pub(super) seeded: bool,
}

/// Checkpoint selection of the baselines, trained on IDM traffic: [L]
/// shipped a chosen checkpoint, not its last, and so does every ego here,
/// by validation over the second half of its run on episodes of its own
/// training distribution ([`crate::train::ego::validation_set`]).
pub(super) const SELECT_IDM: [&str; 2] = ["--select-from", "0.5"];
/// The flags of the robust egos but their social set: the mixed VAE,
/// learned cars in half the episodes, and selection as for the baselines
/// but, since validation among learned cars costs about 5× as much, on half
/// the episodes, 2.5× as far apart.
pub(super) const ROBUST: &[&str] = &[
    "--vae",
    "vae_mixed",
    "--social-episode-prob",
    "0.5",
    "--select-from",
    "0.5",
    "--select-every",
    "250",
    "--select-episodes",
    "500",
];

pub(super) const LIU: Ego = Ego {
    name: "ego_liu2022",
    flags: &["--lr", "1e-3", SELECT_IDM[0], SELECT_IDM[1]],
    social: None,
    seed: 50,
    samples: budget::EGO_LIU,
    seeded: true,
};
pub(super) const OURS: Ego = Ego {
    name: "ego_ours",
    flags: ROBUST,
    social: Some("meta"),
    seed: 51,
    samples: budget::EGO_OURS,
    seeded: true,
};
pub(super) const OURS_WO_GUIDES: Ego = Ego {
    name: "ego_ours_wo_guides",
    flags: ROBUST,
    social: Some("meta_wo_guides"),
    seed: 51,
    samples: budget::EGO_OURS,
    seeded: true,
};
/// Beyond the paper: the robust ego trained over the whole dial, its
/// learned episodes from `meta_u-3_3` (β ~ U(−3, 3), where `ours` meets
/// β ~ U[−1, 3]). Most of `ours`' collisions among `meta_u-3_3` cars are
/// with cars of β ≤ −1, outside its training range; this row says what
/// training on them buys, with `meta_u-3_3` (and `meta`) in distribution.
/// The same seed as `ours`, so the training set is the only difference.
pub(super) const OURS_U33: Ego = Ego {
    name: "ego_ours_u-3_3",
    flags: ROBUST,
    social: Some("meta_u-3_3"),
    seed: 51,
    samples: budget::EGO_OURS,
    seeded: false,
};
pub(super) const MA2020: Ego = Ego {
    name: "ego_ma2020",
    flags: &["--traits", "labels", "--vae", "none", SELECT_IDM[0], SELECT_IDM[1]],
    social: None,
    seed: 52,
    samples: budget::EGO_MA,
    seeded: false,
};

/// The shipped training budgets (samples), used at `--scale 1`.
pub(super) mod budget {
    pub const VAE_WINDOWS: u64 = 500_000;
    pub const EGO_LIU: u64 = 10_000_000;
    /// The social budgets. The guides: 3 M agent-samples (the curves of
    /// 2026-12-16).
    pub const GUIDES: u64 = 3_000_000;
    /// The meta-policy and its ablation, each. Fresh runs with [K]'s
    /// anti-stall term lifted the baseline ego's success among β = 2 cars
    /// from 0.556 ± 0.169 (3 M) to 0.730 ± 0.070 (6 M) and 0.769 ± 0.055
    /// (12 M) over three seeds; seed 60, the weakest at 12 M (0.707), gave
    /// 0.833 at 24 M, with all three properties of a working dial
    /// (`docs/record/social-anti-stall-2026-12-21`).
    pub const META: u64 = 24_000_000;
    /// Seeds of each, the validated best shipping (`social::seeds`): at
    /// 3 M one seed in nine collapsed, and at 12 M three seeds spread over
    /// 0.71–0.81 at β = 2.
    pub const META_SEEDS: usize = 3;
    /// Validation episodes per β of that choice.
    pub const META_SELECT_EPISODES: u64 = 300;
    /// Each A2C driver: at 2 M every one (learning rate 3e-3) is a trained
    /// policy (entropy 0.01–0.58 of ln 3 = 1.10), but with the anti-stall
    /// term the driver of β = 3 still beat the baseline ego at 2 M (its
    /// success 0.060) and let it through 0.733 at 8 M (probe of
    /// 2026-12-21). At 8 M the returns of the drivers of β ≥ 1 still rose
    /// (β = 1: 3.3 → 4.9 over the last third); at 24 M those of β = 1 and
    /// 2 flatten after 16–20 M, and the baseline ego's success among the
    /// drivers of β = 1, 2, 3 is 0.794, 0.776, 0.778 (0.786, 0.620, 0.720
    /// at 8 M; `docs/record/social-a2c-24m-2026-12-21`). At 48 M the
    /// driver of β = 3 gains return but not cooperation (0.736;
    /// `docs/record/social-a2c-b3-48m-2026-12-21`). About 6 min a driver.
    pub const A2C: u64 = 24_000_000;
    pub const SOCIAL_EVAL: u64 = 100_000;
    /// The robust egos: at 12 M their training success still rose by
    /// about 0.04 per million samples (0.78 → 0.84 over the last 2 M).
    pub const EGO_OURS: u64 = 24_000_000;
    pub const EGO_MA: u64 = 10_000_000;
    pub const CROSS_EVAL_EPISODES: u64 = 500;
    /// The clairvoyant oracle's episodes: the cross-evaluation's 500, as
    /// every ego's row (349 s on the two cores on 2026-12-24).
    pub const ORACLE_EPISODES: u64 = 500;
    /// The causal planner's episodes: the first 500 of the
    /// cross-evaluation's, as every ego's row (issue 34; about 7,500 s on
    /// the two cores).
    pub const CAUSAL_EPISODES: u64 = 500;
    pub const DIAL_EPISODES: u64 = 500;
}
