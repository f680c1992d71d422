//! The outcome of a set of guided trials as the bundle reports it (`guide.json`,
//! `tables/guide.csv`, `tables/stiffness.csv`): per trial and in total.

use std::fmt::Write as _;

use serde::Serialize;

use super::{GuideRun, OperatorSpec, Stiffness};
use crate::error::{Error, Result};

/// One trial's outcome with and without the guides.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialSummary {
    /// The trial's index.
    pub trial: usize,
    /// The operator's goals, as object frame names, in order.
    pub goals: Vec<String>,
    /// Whether the guided trial succeeded.
    pub guided_success: bool,
    /// Whether its fully compliant twin succeeded.
    pub compliant_success: bool,
    /// The operator's effort with the guides, `integral |f| dt`, N s.
    pub guided_effort_ns: f64,
    /// The operator's effort without, N s.
    pub compliant_effort_ns: f64,
    /// [`GuideRun::intention_share`] of the guided trial.
    pub intention_share: Option<f64>,
    /// [`GuideRun::switch_delay`] of the guided trial, s.
    pub switch_delay_s: Option<f64>,
    /// Why the guided trial ended as it did.
    pub guided_reason: String,
    /// Why its twin ended as it did.
    pub compliant_reason: String,
}

impl TrialSummary {
    /// Trial `trial` from its guided run and its compliant twin; `frames` names the objects.
    pub fn new(trial: usize, guided: &GuideRun, compliant: &GuideRun, frames: &[String]) -> Self {
        Self {
            trial,
            goals: guided
                .plan
                .goals
                .iter()
                .map(|g| frames.get(g.object).cloned().unwrap_or_default())
                .collect(),
            guided_success: guided.verdict.success,
            compliant_success: compliant.verdict.success,
            guided_effort_ns: guided.effort,
            compliant_effort_ns: compliant.effort,
            intention_share: guided.intention_share(),
            switch_delay_s: guided.switch_delay(),
            guided_reason: guided.verdict.reason.clone(),
            compliant_reason: compliant.verdict.reason.clone(),
        }
    }
}

/// A placed object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectSummary {
    /// Its frame name.
    pub frame: String,
    /// Its analysis (skill name).
    pub analysis: String,
    /// Its position in the world, m.
    pub position: [f64; 3],
}

/// What a set of guided trials ran with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GuideSetup {
    /// The objects, in placement order.
    pub objects: Vec<ObjectSummary>,
    /// The seed of the placements and the trials.
    pub seed: u64,
    /// The simulated operator.
    pub operator: OperatorSpec,
    /// The guide's lookahead (a phase).
    pub lookahead: f64,
    /// The compliance threshold, m.
    pub threshold: f64,
}

/// The outcome of `geomimic guide` (`guide.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GuideSummary {
    /// What the trials ran with (its fields first in `guide.json`).
    #[serde(flatten)]
    pub setup: GuideSetup,
    /// Trials (each with its compliant twin).
    pub trials: usize,
    /// Guided trials that succeeded.
    pub guided_successes: usize,
    /// Compliant twins that succeeded.
    pub compliant_successes: usize,
    /// The mean guided effort, N s.
    pub mean_guided_effort_ns: f64,
    /// The mean compliant effort, N s.
    pub mean_compliant_effort_ns: f64,
    /// The mean of the trials' intention shares, where they have one.
    pub mean_intention_share: Option<f64>,
    /// The largest switch delay, s.
    pub largest_switch_delay_s: Option<f64>,
    /// The guides' stiffness near the end of each reference.
    pub stiffness: Vec<Stiffness>,
    /// Per cylinder, the pointing error after a 30 degree turn, degrees.
    pub pointing_error_deg: Vec<(String, f64)>,
    /// Each trial.
    pub per_trial: Vec<TrialSummary>,
}

impl GuideSummary {
    /// The totals over `per_trial`: successes, mean efforts (over every trial), the mean
    /// intention share (over the trials that have one) and the largest switch delay.
    pub fn new(
        setup: GuideSetup,
        stiffness: Vec<Stiffness>,
        pointing_error_deg: Vec<(String, f64)>,
        per_trial: Vec<TrialSummary>,
    ) -> Self {
        let n = per_trial.len().max(1) as f64;
        let shares: Vec<f64> = per_trial.iter().filter_map(|t| t.intention_share).collect();
        Self {
            setup,
            trials: per_trial.len(),
            guided_successes: per_trial.iter().filter(|t| t.guided_success).count(),
            compliant_successes: per_trial.iter().filter(|t| t.compliant_success).count(),
            mean_guided_effort_ns: per_trial.iter().map(|t| t.guided_effort_ns).sum::<f64>() / n,
            mean_compliant_effort_ns: per_trial.iter().map(|t| t.compliant_effort_ns).sum::<f64>()
                / n,
            mean_intention_share: (!shares.is_empty())
                .then(|| shares.iter().sum::<f64>() / shares.len() as f64),
            largest_switch_delay_s: per_trial
                .iter()
                .filter_map(|t| t.switch_delay_s)
                .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d)))),
            stiffness,
            pointing_error_deg,
            per_trial,
        }
    }

    /// `guide.json`: pretty JSON with a final newline.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let mut json = serde_json::to_vec_pretty(self).map_err(|source| Error::Json { source })?;
        json.push(b'\n');
        Ok(json)
    }

    /// `tables/guide.csv`: one row per trial.
    pub fn trials_csv(&self) -> String {
        let opt = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
        let mut s = String::from(
            "trial,goals,guided_success,compliant_success,guided_effort_ns,compliant_effort_ns,\
             intention_share,switch_delay_s,guided_reason,compliant_reason\n",
        );
        for r in &self.per_trial {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},\"{}\",\"{}\"",
                r.trial,
                r.goals.join(">"),
                r.guided_success,
                r.compliant_success,
                r.guided_effort_ns,
                r.compliant_effort_ns,
                opt(r.intention_share),
                opt(r.switch_delay_s),
                r.guided_reason.replace('"', "\"\""),
                r.compliant_reason.replace('"', "\"\""),
            );
        }
        s
    }

    /// `tables/stiffness.csv`: the guides' stiffness per direction, and the pointing error.
    pub fn stiffness_csv(&self) -> String {
        let mut s = String::from("object,phase,direction,newton_per_cm\n");
        for r in &self.stiffness {
            let _ = writeln!(
                s,
                "{},{},{},{}",
                r.object, r.phase, r.direction, r.newton_per_cm
            );
        }
        for (f, p) in &self.pointing_error_deg {
            let _ = writeln!(s, "{f},,pointing_error_deg_after_30deg_turn,{p}");
        }
        s
    }
}
