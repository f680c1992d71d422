//! Regression comparison of two report bundles (DESIGN "Report bundles and comparisons"):
//! selections per stage, determinants (log ratio), success per strategy (one-sided Fisher
//! exact test) and every pair of recorded trials with the same strategy and trial index
//! (phase-aligned deviation of the tool centre point and of the orientation).
//!
//! The verdict is `same` when nothing differs at all (two runs of an unchanged tree with the
//! same seed), `within_tolerance` when every difference is within its tolerance, and
//! `regression` otherwise.

use crate::error::{Error, McapError, Result, SettingsError};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::coords::Pose3;
use crate::metrics::Metrics;
use crate::replay::runs::{RecordedRun, read_runs};
use crate::replay::sweep::SuccessCount;
use crate::skill::{Skill, Strategy};

/// What counts as a regression. Every field has a documented default; a TOML file may set
/// any of them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tolerances {
    /// Largest `|log10(candidate / baseline)|` of a stage's determinant in a system
    /// (default 0.1, a factor of 1.26).
    pub determinant_log10: f64,
    /// Significance level of the one-sided Fisher exact test on each strategy's success
    /// (default 0.05): a drop with a p-value below it is a regression.
    pub alpha: f64,
    /// Largest deviation of the tool centre point between paired trials, metres (default
    /// 0.01).
    pub position_m: f64,
    /// Largest orientation deviation between paired trials, degrees (default 5).
    pub orientation_deg: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            determinant_log10: 0.1,
            alpha: 0.05,
            position_m: 0.01,
            orientation_deg: 5.0,
        }
    }
}

impl Tolerances {
    /// Checks that every tolerance is finite and positive (alpha in (0, 1)).
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, v: f64| {
            SettingsError::Invalid {
                field,
                reason: format!("must be finite and positive, got {v}"),
            }
            .into()
        };
        for (f, v) in [
            ("determinant_log10", self.determinant_log10),
            ("position_m", self.position_m),
            ("orientation_deg", self.orientation_deg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(f, v));
            }
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(SettingsError::Invalid {
                field: "alpha",
                reason: format!("must be in (0, 1), got {}", self.alpha),
            }
            .into());
        }
        Ok(())
    }

    /// Reads tolerances from a TOML file (defaults for anything left out).
    pub fn from_file(path: &Path) -> Result<Self> {
        let t: Self = crate::settings::read_toml(path, "tolerances")?;
        t.validate()?;
        Ok(t)
    }
}

/// The verdict of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Nothing differs.
    Same,
    /// Differences, each within its tolerance.
    WithinTolerance,
    /// At least one difference beyond its tolerance.
    Regression,
}

impl Verdict {
    /// The verdict's name as printed and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Same => "same",
            Self::WithinTolerance => "within_tolerance",
            Self::Regression => "regression",
        }
    }
}

/// One differing field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Difference {
    /// Its path, e.g. `stages[2].selected` or `success.optimal`.
    pub field: String,
    /// The baseline's value.
    pub baseline: serde_json::Value,
    /// The candidate's value.
    pub candidate: serde_json::Value,
    /// The tolerance applied (`null` where any change is a regression).
    pub tolerance: Option<f64>,
    /// The test: `equal`, `log10_ratio`, `fisher_one_sided`, `max_deviation`.
    pub test: String,
    /// The test's p-value (Fisher's test only).
    pub p_value: Option<f64>,
    /// Whether it is a regression.
    pub regression: bool,
}

/// How a trial's strategy is shown: its name, `run` for two runs compared on their own.
pub fn strategy_label(strategy: Option<Strategy>) -> &'static str {
    strategy.map_or("run", Strategy::name)
}

/// The deviation between a pair of trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialDeviation {
    /// The strategy (none for two runs compared with `compare_runs`).
    pub strategy: Option<Strategy>,
    /// The trial index (`-unperturbed` twins are compared as `<k>-unperturbed`).
    pub trial: String,
    /// RMS distance of the tool centre point, metres, over the baseline's samples.
    pub rms_m: f64,
    /// Largest distance, metres.
    pub max_m: f64,
    /// RMS orientation difference, degrees.
    pub rms_deg: f64,
    /// Largest orientation difference, degrees.
    pub max_deg: f64,
    /// Baseline time at which the distance or the orientation difference first exceeds its
    /// tolerance, seconds (`None`: never).
    pub first_exceeded_s: Option<f64>,
    /// RMS joint-position difference, rad (runs with the same joints only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_joint_rad: Option<f64>,
    /// Largest joint-position difference, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_joint_rad: Option<f64>,
}

/// The first differing field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FirstDifference {
    /// Its path.
    pub field: String,
    /// The baseline's value.
    pub baseline: serde_json::Value,
    /// The candidate's value.
    pub candidate: serde_json::Value,
}

/// The result of a comparison (`geomimic compare --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The verdict.
    pub verdict: Verdict,
    /// The first differing field (a regression first, else any difference).
    pub first_difference: Option<FirstDifference>,
    /// Every difference, in comparison order.
    pub differences: Vec<Difference>,
    /// Every pair of trials compared.
    pub trials: Vec<TrialDeviation>,
}

/// A comparison with what it was made from, for its page and recording
/// ([`crate::report::compare_page`], [`crate::report::rrd::compare_recording`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Compared {
    /// The comparison (what `--json` prints).
    pub comparison: Comparison,
    /// The trial pairs compared.
    pub pairs: Vec<TrialPair>,
    /// `(baseline, candidate)` success counts (bundles only).
    pub success: Option<(Vec<SuccessCount>, Vec<SuccessCount>)>,
}

/// `ln C(n, k)` by sums of logarithms (exact to rounding for the sizes of Table 4).
fn ln_choose(n: u64, k: u64) -> f64 {
    let k = k.min(n - k);
    (0..k)
        .map(|i| ((n - i) as f64).ln() - ((i + 1) as f64).ln())
        .sum()
}

/// One-sided Fisher exact test that the candidate's success rate is below the baseline's:
/// with `a` of `n1` baseline successes and `b` of `n2` candidate successes, the margins
/// fixed (`K = a + b` successes of `N = n1 + n2` trials), the candidate's count is
/// hypergeometric and
/// `p = P(X <= b) = sum_{k = max(0, K - n1)}^{b} C(K, k) C(N - K, n2 - k) / C(N, n2)`.
pub fn fisher_one_sided(a: u64, n1: u64, b: u64, n2: u64) -> Result<f64> {
    if a > n1 || b > n2 {
        return Err(SettingsError::Invalid {
            field: "success",
            reason: format!("{a}/{n1} or {b}/{n2}: more successes than trials"),
        }
        .into());
    }
    let (k_total, n) = (a + b, n1 + n2);
    let lo = k_total.saturating_sub(n1);
    let denom = ln_choose(n, n2);
    let p: f64 = (lo..=b.min(k_total))
        .map(|k| (ln_choose(k_total, k) + ln_choose(n - k_total, n2 - k) - denom).exp())
        .sum();
    Ok(p.min(1.0))
}

fn read_bundle(dir: &Path) -> Result<(Metrics, Skill)> {
    if !dir.is_dir() {
        return Err(Error::Io {
            path: dir.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such bundle folder"),
        });
    }
    Ok((
        Metrics::read(&dir.join("metrics.json"))?,
        Skill::read(&dir.join("analysis.json"))?,
    ))
}

/// A recorded trial of the baseline and the candidate's trial of the same strategy and seed.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialPair {
    /// The strategy (none for two runs compared with `compare_runs`).
    pub strategy: Option<Strategy>,
    /// The trial's name: its index, `<k>-unperturbed` for the twin of a pushed trial.
    pub name: String,
    /// The baseline's trial.
    pub baseline: Track,
    /// The candidate's trial.
    pub candidate: Track,
}

/// The recorded trials of two bundles paired by strategy, trial seed and push, in the
/// baseline's order.
pub fn paired_trials(baseline: &Path, candidate: &Path) -> Result<Vec<TrialPair>> {
    let rb = read_runs(baseline)?;
    let rc = read_runs(candidate)?;
    let mut out = Vec::new();
    for x in &rb {
        let Some(y) = rc
            .iter()
            .find(|r| r.strategy == x.strategy && r.seed == x.seed && r.perturbed == x.perturbed)
        else {
            continue;
        };
        out.push(TrialPair {
            strategy: Some(x.strategy),
            name: x.name(),
            baseline: Track::from_run(x),
            candidate: Track::from_run(y),
        });
    }
    Ok(out)
}

/// Compares two bundles. Bundles of different analyses are an error
/// ([`Error::DifferentAnalyses`]).
///
/// # Example
///
/// A bundle compared with itself is the same.
///
/// ```
/// use geomimic::compare::{Tolerances, Verdict, compare_bundles};
/// let b = std::path::Path::new("reports/baselines/planar-grasp");
/// let c = compare_bundles(b, b, &Tolerances::default())?;
/// assert_eq!(c.comparison.verdict, Verdict::Same);
/// assert!(c.comparison.differences.is_empty());
/// # Ok::<(), geomimic::Error>(())
/// ```
pub fn compare_bundles(baseline: &Path, candidate: &Path, tol: &Tolerances) -> Result<Compared> {
    tol.validate()?;
    let (mb, sb) = read_bundle(baseline)?;
    let (mc, sc) = read_bundle(candidate)?;
    if mb.name != mc.name || sb.stages.len() != sc.stages.len() {
        return Err(Error::DifferentAnalyses {
            baseline: baseline.to_path_buf(),
            candidate: candidate.to_path_buf(),
            reason: format!(
                "`{}` with {} stages against `{}` with {} stages",
                mb.name,
                sb.stages.len(),
                mc.name,
                sc.stages.len()
            ),
        });
    }
    let mut changed = false;
    let mut diffs = stage_differences(&sb, &sc, tol, &mut changed);
    diffs.extend(success_differences(&mb, &mc, tol, &mut changed)?);
    let mut trials = Vec::new();
    let pairs = paired_trials(baseline, candidate)?;
    for pair in &pairs {
        let (tx, ty, name) = (&pair.baseline, &pair.candidate, &pair.name);
        let x = &pair;
        let matches = phase_matches(
            tx.phase.as_deref().unwrap_or(&[]),
            ty.phase.as_deref().unwrap_or(&[]),
        );
        let d = deviation(tx, ty, &matches, x.strategy, name, tol);
        if d.max_m > 0.0 || d.rms_deg > 0.0 {
            changed = true;
        }
        diffs.extend(exceeded(
            &format!("trials.{}.{}", strategy_label(x.strategy), name),
            &d,
            tol,
        ));
        trials.push(d);
    }
    Ok(Compared {
        comparison: conclude(diffs, changed, trials),
        pairs,
        success: Some((mb.success, mc.success)),
    })
}

/// The stages' differences: a changed selection (a regression), and each candidate's
/// determinants by the log10 of their ratio. Sets `changed` where a number moved.
fn stage_differences(
    sb: &Skill,
    sc: &Skill,
    tol: &Tolerances,
    changed: &mut bool,
) -> Vec<Difference> {
    let mut diffs = Vec::new();
    for (i, (x, y)) in sb.stages.iter().zip(&sc.stages).enumerate() {
        if x.selected != y.selected {
            diffs.push(Difference {
                field: format!("stages[{i}].selected"),
                baseline: x.selected.name().into(),
                candidate: y.selected.name().into(),
                tolerance: None,
                test: "equal".into(),
                p_value: None,
                regression: true,
            });
        }
        for cx in &x.candidates {
            let Some(cy) = y.candidates.iter().find(|c| c.system == cx.system) else {
                continue;
            };
            let (Some(fx), Some(fy)) = (&cx.fit, &cy.fit) else {
                continue;
            };
            for (name, dx, dy) in [
                ("determinant", fx.determinant, fy.determinant),
                (
                    "metric_determinant",
                    fx.metric_determinant,
                    fy.metric_determinant,
                ),
            ] {
                if dx == dy {
                    continue;
                }
                let ratio = if dx > 0.0 && dy > 0.0 {
                    (dy / dx).log10().abs()
                } else {
                    f64::INFINITY
                };
                let regression = ratio > tol.determinant_log10;
                *changed = true;
                diffs.push(Difference {
                    field: format!("stages[{i}].{}.{name}", cx.system.name()),
                    baseline: dx.into(),
                    candidate: dy.into(),
                    tolerance: Some(tol.determinant_log10),
                    test: "log10_ratio".into(),
                    p_value: None,
                    regression,
                });
            }
        }
    }
    diffs
}

/// The strategies' success counts: a missing strategy is a regression, a drop is one where the
/// one-sided Fisher test's p-value is below `alpha`. Sets `changed` where a count moved.
fn success_differences(
    mb: &Metrics,
    mc: &Metrics,
    tol: &Tolerances,
    changed: &mut bool,
) -> Result<Vec<Difference>> {
    let mut diffs = Vec::new();
    for cb in &mb.success {
        let Some(cc) = mc.success.iter().find(|c| c.strategy == cb.strategy) else {
            diffs.push(Difference {
                field: format!("success.{}", cb.strategy),
                baseline: format!("{}/{}", cb.successes, cb.trials).into(),
                candidate: serde_json::Value::Null,
                tolerance: None,
                test: "equal".into(),
                p_value: None,
                regression: true,
            });
            continue;
        };
        if cb.successes == cc.successes && cb.trials == cc.trials {
            continue;
        }
        let p = fisher_one_sided(
            cb.successes as u64,
            cb.trials as u64,
            cc.successes as u64,
            cc.trials as u64,
        )?;
        *changed = true;
        diffs.push(Difference {
            field: format!("success.{}", cb.strategy),
            baseline: format!("{}/{}", cb.successes, cb.trials).into(),
            candidate: format!("{}/{}", cc.successes, cc.trials).into(),
            tolerance: Some(tol.alpha),
            test: "fisher_one_sided".into(),
            p_value: Some(p),
            regression: p < tol.alpha,
        });
    }
    Ok(diffs)
}

/// The verdict of `diffs` (a regression if any is one; within tolerance if anything changed)
/// and the first difference to show: the first regression, else the first difference.
fn conclude(diffs: Vec<Difference>, changed: bool, trials: Vec<TrialDeviation>) -> Comparison {
    let verdict = if diffs.iter().any(|d| d.regression) {
        Verdict::Regression
    } else if changed || !diffs.is_empty() {
        Verdict::WithinTolerance
    } else {
        Verdict::Same
    };
    let first_difference = diffs
        .iter()
        .find(|d| d.regression)
        .or(diffs.first())
        .map(|d| FirstDifference {
            field: d.field.clone(),
            baseline: d.baseline.clone(),
            candidate: d.candidate.clone(),
        });
    Comparison {
        verdict,
        first_difference,
        differences: diffs,
        trials,
    }
}

/// A recorded trajectory as the comparison needs it: times from its start, the tool centre
/// point in the world, and where the run has them the phase estimate and the joint positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Seconds from the first sample.
    pub t: Vec<f64>,
    /// The tool centre point in the world (robot base) frame.
    pub pose: Vec<Pose3>,
    /// The phase estimate of each sample (replays only).
    pub phase: Option<Vec<f64>>,
    /// Joint names and positions of each sample (runs with joint states).
    pub joints: Option<(Vec<String>, Vec<Vec<f64>>)>,
}

impl Track {
    fn from_run(r: &RecordedRun) -> Self {
        let t0 = r.samples.first().map_or(0.0, |s| s.t);
        Self {
            t: r.samples.iter().map(|s| s.t - t0).collect(),
            pose: r.samples.iter().map(|s| s.ee_world).collect(),
            phase: Some(r.samples.iter().map(|s| s.phase).collect()),
            joints: None,
        }
    }

    /// A robot run or a replay run: `/robot/ee_pose`, with `/replay/state` phases and
    /// `/robot/joint_states` where present (joint states matched to poses by log time).
    pub fn read(path: &Path) -> Result<Self> {
        let take = crate::store::read_take(path)?;
        if let Some(w) = take.warnings.first() {
            return Err(McapError::Damaged {
                path: path.to_path_buf(),
                message: w.clone(),
            }
            .into());
        }
        let ee = take
            .poses
            .get(crate::store::schema::TOPIC_ROBOT_EE_POSE)
            .filter(|p| !p.is_empty())
            .ok_or_else(|| McapError::NoSuchTopic {
                path: path.to_path_buf(),
                topic: crate::store::schema::TOPIC_ROBOT_EE_POSE.into(),
                kind: "foxglove.PoseInFrame".into(),
                found: take.poses.keys().cloned().collect(),
            })?;
        let t0 = ee[0].time;
        let mut phases = Vec::new();
        crate::store::scan(path, |m| {
            if m.channel.topic == crate::replay::record::TOPIC_REPLAY_STATE {
                #[derive(Deserialize)]
                struct State {
                    phase: f64,
                }
                let st: State =
                    serde_json::from_slice(m.data).map_err(|source| McapError::AtMessage {
                        path: path.to_path_buf(),
                        topic: m.channel.topic.clone(),
                        message: phases.len() + 1,
                        log_time: m.log_time,
                        source: Box::new(Error::Json { source }),
                    })?;
                phases.push(st.phase);
            }
            Ok(())
        })?;
        let joints = if take.joint_states.len() == ee.len() {
            let names = take.joint_states[0].1.name.clone();
            Some((
                names,
                take.joint_states
                    .iter()
                    .map(|(_, j)| j.position.clone())
                    .collect(),
            ))
        } else {
            None
        };
        Ok(Self {
            t: ee.iter().map(|p| (p.time - t0) as f64 * 1e-9).collect(),
            pose: ee.iter().map(|p| p.pose).collect(),
            phase: (phases.len() == ee.len()).then_some(phases),
            joints,
        })
    }
}

/// How two runs are aligned in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// By the phase estimate (replays).
    Phase,
    /// By time from the first sample.
    Time,
    /// By dynamic time warping of the tool centre point's path.
    Dtw,
}

impl std::str::FromStr for Align {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "phase" => Ok(Self::Phase),
            "time" => Ok(Self::Time),
            "dtw" => Ok(Self::Dtw),
            _ => Err(SettingsError::Invalid {
                field: "align",
                reason: format!("`{s}`: expected phase, time or dtw"),
            }
            .into()),
        }
    }
}

/// A baseline sample matched with the candidate between samples `j - 1` and `j`, weight `w`
/// on `j` (`w = 1`: exactly sample `j`).
type Match = (usize, usize, f64);

/// The running maximum of a phase estimate (monotone; the estimate may dwell or dip).
fn monotone(phase: &[f64]) -> Vec<f64> {
    let mut m = f64::NEG_INFINITY;
    phase
        .iter()
        .map(|s| {
            m = m.max(*s);
            m
        })
        .collect()
}

/// Phase matches: both phases as their running maxima `m_x`, `m_y`; sample `i` of `x` at
/// `v = m_x[i]` meets `y` where `m_y` passes `v` (interpolated between the two samples), or,
/// where `y` dwells at exactly `v`, the sample as far into the dwell as `i` is into `x`'s (so
/// two equal runs match sample for sample).
fn phase_matches(x: &[f64], y: &[f64]) -> Vec<Match> {
    let (mx, my) = (monotone(x), monotone(y));
    let Some(last) = my.len().checked_sub(1) else {
        return Vec::new();
    };
    (0..mx.len())
        .map(|i| {
            let v = mx[i];
            let j0 = my.partition_point(|p| *p < v).min(last);
            if my[j0] == v || j0 == 0 || my[j0] < v {
                let start = mx.partition_point(|p| *p < v);
                let end = my
                    .partition_point(|p| *p <= my[j0])
                    .saturating_sub(1)
                    .max(j0);
                (i, (j0 + (i - start)).min(end), 1.0)
            } else {
                (i, j0, (v - my[j0 - 1]) / (my[j0] - my[j0 - 1]))
            }
        })
        .collect()
}

/// Time matches: sample `i` of `x` at time `t` meets `y` interpolated at `t` (its first or
/// last sample outside its span).
fn time_matches(x: &[f64], y: &[f64]) -> Vec<Match> {
    let Some(last) = y.len().checked_sub(1) else {
        return Vec::new();
    };
    x.iter()
        .enumerate()
        .map(|(i, t)| {
            let j = y.partition_point(|s| s < t).min(last);
            if j == 0 || y[j] <= *t {
                (i, j, 1.0)
            } else {
                (i, j, (t - y[j - 1]) / (y[j] - y[j - 1]))
            }
        })
        .collect()
}

/// Largest `n x m` dynamic time warping accepts (a 40-million-cell cost table).
pub const DTW_MAX_CELLS: usize = 40_000_000;

/// The rotation angle between two orientations (rad), 0 exactly where they are equal: the
/// composition's angle near 1 gives rounding noise of about 1e-16 rad, and two equal runs must
/// compare as `same`.
fn angle_between(a: &nalgebra::UnitQuaternion<f64>, b: &nalgebra::UnitQuaternion<f64>) -> f64 {
    if a == b { 0.0 } else { a.angle_to(b) }
}

/// Dynamic time warping of the two paths (Euclidean distance of the positions):
/// `D(i, j) = d(i, j) + min(D(i-1, j), D(i, j-1), D(i-1, j-1))`; each sample of `x` meets the
/// first sample of `y` the optimal warping path pairs it with.
fn dtw_matches(x: &[Pose3], y: &[Pose3], path: &Path) -> Result<Vec<Match>> {
    let (n, m) = (x.len(), y.len());
    if n == 0 || m == 0 {
        return Ok(Vec::new());
    }
    if n.saturating_mul(m) > DTW_MAX_CELLS {
        return Err(SettingsError::Invalid {
            field: "align",
            reason: format!(
                "{}: dtw over {n} x {m} samples exceeds {DTW_MAX_CELLS} cells; use --align time",
                path.display()
            ),
        }
        .into());
    }
    // The cumulative costs of the cells before (i, j): above, to the left, diagonal.
    let before = |d: &[f64], i: usize, j: usize| {
        let at = |i: Option<usize>, j: Option<usize>| match (i, j) {
            (Some(i), Some(j)) => d[i * m + j],
            _ => f64::INFINITY,
        };
        (
            at(i.checked_sub(1), Some(j)),
            at(Some(i), j.checked_sub(1)),
            at(i.checked_sub(1), j.checked_sub(1)),
        )
    };
    let mut d = vec![f64::INFINITY; n * m];
    for i in 0..n {
        for j in 0..m {
            let c = (x[i].position - y[j].position).norm();
            let best = if i == 0 && j == 0 {
                0.0
            } else {
                let (up, left, diag) = before(&d, i, j);
                up.min(left).min(diag)
            };
            d[i * m + j] = c + best;
        }
    }
    let mut first = vec![usize::MAX; n];
    let (mut i, mut j) = (n - 1, m - 1);
    loop {
        first[i] = j;
        if i == 0 && j == 0 {
            break;
        }
        let (up, left, diag) = before(&d, i, j);
        if diag <= up && diag <= left {
            (i, j) = (i - 1, j - 1);
        } else if up <= left {
            i -= 1;
        } else {
            j -= 1;
        }
    }
    Ok(first
        .into_iter()
        .enumerate()
        .map(|(i, j)| (i, j, 1.0))
        .collect())
}

/// The deviation of `y` from `x` over the matches: RMS and maximum distance of the tool
/// centre point, RMS orientation difference, the first time of `x` either exceeds its
/// tolerance, and the joint-space deviation when both have the same joints.
fn deviation(
    x: &Track,
    y: &Track,
    matches: &[Match],
    strategy: Option<Strategy>,
    name: &str,
    tol: &Tolerances,
) -> TrialDeviation {
    let (mut sum, mut max, mut sum_deg, mut n) = (0.0, 0.0f64, 0.0, 0usize);
    let mut max_deg = 0.0f64;
    let (mut sum_q, mut max_q, mut nq) = (0.0, 0.0f64, 0usize);
    let joints = match (&x.joints, &y.joints) {
        (Some((nx, qx)), Some((ny, qy))) if nx == ny => Some((qx, qy)),
        _ => None,
    };
    let mut first = None;
    for &(i, j, w) in matches {
        let (position, orientation) = if w >= 1.0 || j == 0 {
            (y.pose[j].position, y.pose[j].orientation)
        } else {
            let (a, b) = (&y.pose[j - 1], &y.pose[j]);
            (
                a.position + (b.position - a.position) * w,
                a.orientation.slerp(&b.orientation, w),
            )
        };
        let p = &x.pose[i];
        let d = (p.position - position).norm();
        let deg = angle_between(&p.orientation, &orientation).to_degrees();
        sum += d * d;
        sum_deg += deg * deg;
        max = max.max(d);
        max_deg = max_deg.max(deg);
        n += 1;
        if let Some((qx, qy)) = joints {
            let (a, b) = (&qx[i], &qy[j]);
            let b0 = if w < 1.0 && j > 0 {
                Some(&qy[j - 1])
            } else {
                None
            };
            for (k, qa) in a.iter().enumerate() {
                let qb = match b0 {
                    Some(p) => p[k] + (b[k] - p[k]) * w,
                    None => b[k],
                };
                let e = (qa - qb).abs();
                sum_q += e * e;
                max_q = max_q.max(e);
                nq += 1;
            }
        }
        if first.is_none() && (d > tol.position_m || deg > tol.orientation_deg) {
            first = Some(x.t[i]);
        }
    }
    let n = n.max(1) as f64;
    TrialDeviation {
        strategy,
        trial: name.into(),
        rms_m: (sum / n).sqrt(),
        max_m: max,
        rms_deg: (sum_deg / n).sqrt(),
        max_deg,
        first_exceeded_s: first,
        rms_joint_rad: joints.map(|_| (sum_q / nq.max(1) as f64).sqrt()),
        max_joint_rad: joints.map(|_| max_q),
    }
}

/// The regressions of a trial pair: its largest distance beyond `position_m` (test
/// `max_deviation`, metres) and its largest orientation difference beyond `orientation_deg`
/// (test `max_orientation_deviation`, degrees, field `<field>.orientation`).
fn exceeded(field: &str, d: &TrialDeviation, tol: &Tolerances) -> Vec<Difference> {
    let mut out = Vec::new();
    if d.max_m > tol.position_m {
        out.push(Difference {
            field: field.into(),
            baseline: 0.0.into(),
            candidate: d.max_m.into(),
            tolerance: Some(tol.position_m),
            test: "max_deviation".into(),
            p_value: None,
            regression: true,
        });
    }
    if d.max_deg > tol.orientation_deg {
        out.push(Difference {
            field: format!("{field}.orientation"),
            baseline: 0.0.into(),
            candidate: d.max_deg.into(),
            tolerance: Some(tol.orientation_deg),
            test: "max_orientation_deviation".into(),
            p_value: None,
            regression: true,
        });
    }
    out
}

/// Compares two runs (MCAP robot runs: a real run against its replay, or two replays).
/// `Phase` needs the phase estimate in both (replays); a run without it is an error naming
/// the file.
pub fn compare_runs(
    baseline: &Path,
    candidate: &Path,
    align: Align,
    tol: &Tolerances,
) -> Result<Compared> {
    tol.validate()?;
    let x = Track::read(baseline)?;
    let y = Track::read(candidate)?;
    let matches = match align {
        Align::Time => time_matches(&x.t, &y.t),
        Align::Dtw => dtw_matches(&x.pose, &y.pose, candidate)?,
        Align::Phase => {
            let missing = |p: &Path| McapError::NoSuchTopic {
                path: p.to_path_buf(),
                topic: crate::replay::record::TOPIC_REPLAY_STATE.into(),
                kind: "geomimic.ReplayState (phase; use --align time or dtw)".into(),
                found: Vec::new(),
            };
            let px = x.phase.as_ref().ok_or_else(|| missing(baseline))?;
            let py = y.phase.as_ref().ok_or_else(|| missing(candidate))?;
            phase_matches(px, py)
        }
    };
    let name = candidate
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let d = deviation(&x, &y, &matches, None, &name, tol);
    let same = d.max_m == 0.0 && d.rms_deg == 0.0 && d.max_joint_rad.is_none_or(|q| q == 0.0);
    let diffs = exceeded("run.tcp", &d, tol);
    Ok(Compared {
        comparison: conclude(diffs, !same, vec![d.clone()]),
        pairs: vec![TrialPair {
            strategy: d.strategy,
            name: d.trial,
            baseline: x,
            candidate: y,
        }],
        success: None,
    })
}
