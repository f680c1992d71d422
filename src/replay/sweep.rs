//! A sweep of trials (paper Table 4): every strategy of a skill, `trials` seeded trials each,
//! in parallel, the outcome the same whatever the thread count.
//!
//! Trial `k` draws its start from its own random stream, seeded by
//! [`trial_seed`]`(seed, k)`; every strategy replays the same `k` trials, so the columns of
//! Table 4 face the same placements. A shard `I/N` runs the trials with `k mod N = I`
//! ([`Shard`]); joining the shards' rows in (strategy, trial) order gives the unsharded rows.

use crate::error::{Error, Result, SettingsError};
use std::fmt::Write as _;
use std::str::FromStr;

use rayon::prelude::*;

use crate::replay::{
    Perturbation, TrialRun, TrialSettings, TrialSetup, TrialStart, Verdict, run_ilqr_trial_from,
    run_trial_from, trial_start,
};
use crate::rng::Rng;
use crate::robot::Chain;
use crate::skill::{Skill, Strategy};

/// How a trial is executed; written and read as its name (`impedance`, `ilqr`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Controller {
    /// Phase-driven manifold LQR command, Cartesian impedance and DLS (eqs. 12-19).
    #[default]
    Impedance,
    /// The open-loop kinematic iLQR plan (App. A.6-A.7, Fig. 7a).
    Ilqr,
}

impl Controller {
    /// `impedance` or `ilqr`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Impedance => "impedance",
            Self::Ilqr => "ilqr",
        }
    }
}

impl std::fmt::Display for Controller {
    /// [`Controller::name`], as [`Controller::from_str`] reads it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

as_name!(Controller);

impl FromStr for Controller {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "impedance" => Ok(Self::Impedance),
            "ilqr" => Ok(Self::Ilqr),
            _ => Err(SettingsError::Invalid {
                field: "controller",
                reason: format!("`{s}` is neither `impedance` nor `ilqr`"),
            }
            .into()),
        }
    }
}

/// Which trials are written as robot runs; written and read as `all`, `first:N`, `none`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Record {
    /// Every trial.
    All,
    /// Trials `0..n` of each strategy.
    First(usize),
    /// None.
    None,
}

impl Default for Record {
    /// `first:5`.
    fn default() -> Self {
        Self::First(5)
    }
}

impl Record {
    /// Whether trial `k` is recorded.
    pub fn includes(self, k: usize) -> bool {
        match self {
            Self::All => true,
            Self::First(n) => k < n,
            Self::None => false,
        }
    }
}

impl std::fmt::Display for Record {
    /// `all`, `first:N` or `none`, as [`Record::from_str`] reads them.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::All => f.write_str("all"),
            Self::First(n) => write!(f, "first:{n}"),
            Self::None => f.write_str("none"),
        }
    }
}

as_name!(Record);

impl FromStr for Record {
    type Err = Error;
    /// `all`, `first:N` or `none`.
    fn from_str(s: &str) -> Result<Self> {
        let bad = || {
            SettingsError::Invalid {
                field: "record",
                reason: format!("`{s}` is not `all`, `first:N` or `none`"),
            }
            .into()
        };
        match s {
            "all" => Ok(Self::All),
            "none" => Ok(Self::None),
            _ => {
                let n = s.strip_prefix("first:").ok_or_else(bad)?;
                n.parse().map(Self::First).map_err(|_| bad())
            }
        }
    }
}

/// One of `count` parts of a sweep: the trials `k` with `k mod count = index`; written and
/// read as `I/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Shard {
    /// `I`, 0-based, below `count`.
    pub index: usize,
    /// `N`, at least 1.
    pub count: usize,
}

impl Shard {
    /// Whether trial `k` belongs to this shard.
    pub fn includes(self, k: usize) -> bool {
        k % self.count == self.index
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

as_name!(Shard);

impl FromStr for Shard {
    type Err = Error;
    /// `I/N` with `0 <= I < N`.
    fn from_str(s: &str) -> Result<Self> {
        let bad = |reason: String| {
            SettingsError::Invalid {
                field: "shard",
                reason,
            }
            .into()
        };
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad(format!("`{s}` is not I/N")))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| bad(format!("`{i}` in `{s}` is not a whole number")))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| bad(format!("`{n}` in `{s}` is not a whole number")))?;
        if count == 0 || index >= count {
            return Err(bad(format!(
                "`{s}`: the index must be below the count (0 <= I < N)"
            )));
        }
        Ok(Self { index, count })
    }
}

/// The seed of trial `k`'s random stream: SplitMix64's finaliser of `seed + k` times the
/// golden ratio, so that neighbouring seeds and trials draw unrelated starts.
pub fn trial_seed(seed: u64, k: usize) -> u64 {
    let mut z = seed.wrapping_add(
        (k as u64)
            .wrapping_add(1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15),
    );
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The strategies named by `spec`: `all` (optimal, then every candidate system of the skill in
/// its reporting order) or a comma-separated list, in the order given, without repeats.
pub fn strategies(skill: &Skill, spec: &str) -> Result<Vec<Strategy>> {
    if spec.trim() == "all" {
        let mut list = vec![Strategy::Optimal];
        list.extend(skill.references.iter().map(|r| Strategy::System(r.system)));
        return Ok(list);
    }
    let mut list = Vec::new();
    for name in spec.split(',').map(str::trim) {
        let s: Strategy = name.parse().map_err(|_| SettingsError::Invalid {
            field: "strategies",
            reason: format!(
                "unknown strategy `{name}`; known: all, optimal, {}",
                skill
                    .references
                    .iter()
                    .map(|r| r.system.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })?;
        if let Strategy::System(system) = s
            && skill.reference(system).is_none()
        {
            return Err(SettingsError::Invalid {
                field: "strategies",
                reason: format!("`{name}` is not a candidate system of `{}`", skill.name),
            }
            .into());
        }
        if list.contains(&s) {
            return Err(SettingsError::Invalid {
                field: "strategies",
                reason: format!("`{name}` is named twice"),
            }
            .into());
        }
        list.push(s);
    }
    Ok(list)
}

/// What a sweep runs.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The strategies, in column order.
    pub strategies: Vec<Strategy>,
    /// Trials per strategy (at least 1).
    pub trials: usize,
    /// The sweep's seed.
    pub seed: u64,
    /// How trials are executed.
    pub controller: Controller,
    /// External wrenches; with any, each trial also runs unperturbed as its twin.
    pub perturbations: Vec<Perturbation>,
    /// Only this shard's trials, or all.
    pub shard: Option<Shard>,
    /// The trials' settings.
    pub settings: TrialSettings,
}

impl SweepPlan {
    /// Checks the plan.
    pub fn validate(&self) -> Result<()> {
        if self.trials == 0 {
            return Err(SettingsError::Invalid {
                field: "trials",
                reason: "must be at least 1".into(),
            }
            .into());
        }
        if self.strategies.is_empty() {
            return Err(SettingsError::Invalid {
                field: "strategies",
                reason: "none given".into(),
            }
            .into());
        }
        if self.controller == Controller::Ilqr && !self.perturbations.is_empty() {
            return Err(SettingsError::Invalid {
                field: "perturb",
                reason: "the ilqr controller is open loop: a push needs `impedance`".into(),
            }
            .into());
        }
        for p in &self.perturbations {
            if !(p.start.is_finite()
                && p.start >= 0.0
                && p.duration.is_finite()
                && p.duration > 0.0
                && p.wrench.iter().all(|w| w.is_finite()))
            {
                return Err(SettingsError::Invalid {
                    field: "perturb",
                    reason: format!("{p:?}: start >= 0, duration > 0 and finite forces needed"),
                }
                .into());
            }
        }
        self.settings.validate()
    }

    /// The (strategy index, trial) pairs this plan runs, in output order.
    pub fn jobs(&self) -> Vec<(usize, usize)> {
        (0..self.strategies.len())
            .flat_map(|s| (0..self.trials).map(move |k| (s, k)))
            .filter(|&(_, k)| self.shard.is_none_or(|sh| sh.includes(k)))
            .collect()
    }
}

/// One finished trial of a sweep.
#[derive(Debug, Clone)]
pub struct SweepTrial {
    /// The strategy.
    pub strategy: Strategy,
    /// The trial's index `k`.
    pub trial: usize,
    /// Its seed ([`trial_seed`]).
    pub seed: u64,
    /// The trial (perturbed when the plan has perturbations).
    pub run: TrialRun,
    /// The unperturbed twin (same seed), when the plan has perturbations.
    pub twin: Option<TrialRun>,
}

impl SweepTrial {
    /// Its verdict.
    pub fn verdict(&self) -> &Verdict {
        &self.run.verdict
    }

    /// The trial's length, s (its last sample's time).
    pub fn duration_s(&self) -> f64 {
        self.run.samples.last().map_or(0.0, |s| s.t)
    }
}

/// Runs the plan's trials in parallel; `each` sees every finished trial (to write its run and
/// drop its samples, or to advance a progress bar) and returns what is kept of it. The
/// results are in [`SweepPlan::jobs`] order whatever the thread count.
pub fn run_sweep<T, F>(
    skill: &Skill,
    chain: &Chain,
    home: &[f64],
    plan: &SweepPlan,
    each: F,
) -> Result<Vec<T>>
where
    T: Send,
    F: Fn(SweepTrial) -> Result<T> + Sync,
{
    plan.validate()?;
    if skill.task == "box-opening" && skill.object.hinge.is_none() {
        return Err(Error::MissingHinge {
            take: skill.takes.first().cloned().unwrap_or_default(),
        });
    }
    let setup = |strategy| TrialSetup {
        skill,
        strategy,
        chain,
        home,
        object: &skill.object,
    };
    let jobs = plan.jobs();
    // Each trial's start and placement, drawn once from its stream for all its strategies
    // (and its unperturbed twin): they depend on neither. The first error in trial order.
    let mut firsts: Vec<(usize, usize)> = jobs.iter().map(|&(si, k)| (k, si)).collect();
    firsts.sort_unstable();
    firsts.dedup_by_key(|(k, _)| *k);
    let starts: Vec<Result<TrialStart>> = firsts
        .par_iter()
        .map(|&(k, si)| {
            let mut rng = Rng::new(trial_seed(plan.seed, k));
            trial_start(&setup(plan.strategies[si]), &plan.settings, &mut rng)
        })
        .collect();
    let starts = starts.into_iter().collect::<Result<Vec<_>>>()?;
    let start_of = |k: usize| {
        firsts
            .binary_search_by_key(&k, |(k, _)| *k)
            .ok()
            .and_then(|i| starts.get(i))
    };
    jobs.into_par_iter()
        .map(|(si, k)| {
            let strategy = plan.strategies[si];
            let setup = setup(strategy);
            let seed = trial_seed(plan.seed, k);
            let placed = start_of(k).ok_or(Error::Length {
                what: "trial starts",
                expected: k + 1,
                got: starts.len(),
            })?;
            let once = |push: &[Perturbation]| -> Result<TrialRun> {
                let placed = placed.clone();
                match plan.controller {
                    Controller::Impedance => run_trial_from(&setup, &plan.settings, push, placed),
                    Controller::Ilqr => run_ilqr_trial_from(&setup, &plan.settings, placed),
                }
            };
            let run = once(&plan.perturbations)?;
            let twin = if plan.perturbations.is_empty() {
                None
            } else {
                Some(once(&[])?)
            };
            each(SweepTrial {
                strategy,
                trial: k,
                seed,
                run,
                twin,
            })
        })
        .collect()
}

/// Parses `t=1.2,duration=0.3,force=0,20,0[,tx,ty,tz],frame=object`: a wrench (N, then N m)
/// on the end effector from `t` for `duration` seconds, in the object frame's axes (`frame`
/// may be omitted; `object` is the only frame).
pub fn parse_perturbation(spec: &str) -> Result<Perturbation> {
    let bad = |reason: String| {
        SettingsError::Invalid {
            field: "perturb",
            reason: format!("`{spec}`: {reason}"),
        }
        .into()
    };
    let mut start = None;
    let mut duration = None;
    let mut wrench: Option<Vec<f64>> = None;
    let mut key = "";
    for part in spec.split(',').map(str::trim) {
        let value = if let Some((k, v)) = part.split_once('=') {
            key = k.trim();
            v.trim()
        } else if key == "force" {
            part
        } else {
            return Err(bad(format!("`{part}` is not KEY=VALUE")));
        };
        let number = || -> Result<f64> {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("`{value}` of `{key}` is not a number")))
        };
        match key {
            "t" => start = Some(number()?),
            "duration" => duration = Some(number()?),
            "force" => wrench.get_or_insert_with(Vec::new).push(number()?),
            "frame" => {
                if value != "object" {
                    return Err(bad(format!("frame `{value}`: only `object` is known")));
                }
            }
            _ => {
                return Err(bad(format!(
                    "unknown key `{key}` (t, duration, force, frame)"
                )));
            }
        }
    }
    let w = wrench.ok_or_else(|| bad("no force".into()))?;
    let mut out = [0.0; 6];
    match w.len() {
        3 | 6 => out[..w.len()].copy_from_slice(&w),
        n => {
            return Err(bad(format!(
                "force has {n} values; give 3 (N) or 6 (N, N m)"
            )));
        }
    }
    let p = Perturbation {
        start: start.ok_or_else(|| bad("no t".into()))?,
        duration: duration.ok_or_else(|| bad("no duration".into()))?,
        wrench: out,
    };
    if p.start < 0.0 || p.duration <= 0.0 {
        return Err(bad("t must be >= 0 and duration > 0".into()));
    }
    Ok(p)
}

/// Trials per strategy unless told otherwise: the paper's 50 random poses per object
/// (Sec. 5.4, Table 4).
pub const PAPER_TRIALS: usize = 50;

/// The header of `tables/trials.csv`.
pub const TRIALS_HEADER: &str = "strategy,trial,seed,success,failed_criterion,position_error_m,orientation_error_deg,min_signed_distance_m,duration_s,start_redraws,placement_redraws,run";

/// One row of `tables/trials.csv`: a trial's outcome as typed data (a shard carries its rows
/// in its manifest, so that `merge` never parses a table the program wrote).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialRow {
    /// The strategy.
    pub strategy: Strategy,
    /// The trial index `k`.
    pub trial: usize,
    /// The trial's own seed ([`trial_seed`]).
    pub seed: u64,
    /// All four criteria met.
    pub success: bool,
    /// The lowest failed criterion (1-4).
    pub failed_criterion: Option<u8>,
    /// Criterion 1's position error, metres.
    pub position_error_m: f64,
    /// Criterion 1's orientation error, degrees.
    pub orientation_error_deg: f64,
    /// Criterion 3's smallest signed distance to the object, metres (none without a shape).
    pub min_signed_distance_m: Option<f64>,
    /// The trial's duration, s.
    pub duration_s: f64,
    /// Starts redrawn because IK could not reach them.
    pub start_redraws: usize,
    /// Placements redrawn because the object stood out of reach.
    pub placement_redraws: usize,
    /// The recorded file relative to the bundle, or empty.
    pub run: String,
}

impl TrialRow {
    /// The row of trial `t`, recorded at `run` (empty when not recorded).
    pub fn new(t: &SweepTrial, run: &str) -> Self {
        let v = t.verdict();
        Self {
            strategy: t.strategy,
            trial: t.trial,
            seed: t.seed,
            success: v.success,
            failed_criterion: v.failed_criterion,
            position_error_m: v.pose.position_error_m,
            orientation_error_deg: v.pose.orientation_error_deg,
            min_signed_distance_m: v.min_signed_distance_m,
            duration_s: t.duration_s(),
            start_redraws: t.run.start.redraws,
            placement_redraws: t.run.placement_redraws,
            run: run.to_string(),
        }
    }

    /// The row's line of `tables/trials.csv` (without its newline), the columns of
    /// [`TRIALS_HEADER`]; numbers in Rust's shortest round-trip form, absent values empty.
    pub fn csv_line(&self) -> String {
        let opt = |v: Option<String>| v.unwrap_or_default();
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            self.strategy,
            self.trial,
            self.seed,
            self.success,
            opt(self.failed_criterion.map(|c| c.to_string())),
            self.position_error_m,
            self.orientation_error_deg,
            opt(self.min_signed_distance_m.map(|d| d.to_string())),
            self.duration_s,
            self.start_redraws,
            self.placement_redraws,
            self.run
        )
    }
}

/// One strategy's column of Table 4.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuccessCount {
    /// The strategy.
    pub strategy: Strategy,
    /// Successful trials.
    pub successes: usize,
    /// Trials.
    pub trials: usize,
}

/// The count of each strategy of `order` from `(strategy, success)` pairs.
pub fn success_counts(order: &[Strategy], outcomes: &[(Strategy, bool)]) -> Vec<SuccessCount> {
    order
        .iter()
        .map(|&s| {
            let mine = outcomes.iter().filter(|(o, _)| *o == s);
            SuccessCount {
                strategy: s,
                successes: mine.clone().filter(|(_, ok)| *ok).count(),
                trials: mine.count(),
            }
        })
        .collect()
}

/// `tables/success.csv`: `strategy,successes,trials`, one row per count.
pub fn success_csv(counts: &[SuccessCount]) -> String {
    let mut o = String::from("strategy,successes,trials\n");
    for c in counts {
        let _ = writeln!(o, "{},{},{}", c.strategy, c.successes, c.trials);
    }
    o
}

/// `tables/trials.csv` from its rows, in the order given.
pub fn trials_csv(rows: &[TrialRow]) -> String {
    let mut o = String::with_capacity(rows.len() * 96 + TRIALS_HEADER.len() + 1);
    o.push_str(TRIALS_HEADER);
    o.push('\n');
    for r in rows {
        o.push_str(&r.csv_line());
        o.push('\n');
    }
    o
}

/// The run file of trial `k` of `strategy`, relative to the bundle: `runs/<strategy>/trial-<k>.mcap`
/// (`trial-<k>-unperturbed.mcap` for a perturbed trial's twin).
pub fn run_path(strategy: Strategy, k: usize, twin: bool) -> String {
    if twin {
        format!("runs/{}/trial-{k}-unperturbed.mcap", strategy.name())
    } else {
        format!("runs/{}/trial-{k}.mcap", strategy.name())
    }
}
