//! The settings of an analysis, as `analyses/*.toml` hold them, with their defaults in one place.

use crate::error::{Error, Result, SettingsError};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::coords::System;
use crate::select::Criterion;
use crate::stats::GmmSettings;

/// How the samples are segmented into stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Staging {
    /// A GMM by EM on `[phase, position]`, time-based initialisation; each sample to its most
    /// responsible component (Sec. 5.4, the real-robot experiments). The default.
    #[default]
    Gmm,
    /// K equal phase intervals (pbdlib's time-based slices), each sample to its own; the
    /// staging GMM is the Gaussians of the slices, without EM. For demonstrations whose stages
    /// are known by construction (the paper segments its simulated ones by hand, App. B.1) and
    /// whose spatial spread would otherwise make EM cluster in space rather than in time.
    Phase,
}

impl std::str::FromStr for Staging {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "gmm" => Ok(Self::Gmm),
            "phase" => Ok(Self::Phase),
            _ => Err(SettingsError::Invalid {
                field: "staging",
                reason: format!("`{s}` is not one of gmm, phase"),
            }
            .into()),
        }
    }
}

/// How each candidate system's reference GMM over `[phase, pose]` is fitted (the components
/// its GMR conditions on phase).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceFit {
    /// K equal phase intervals, each component the Gaussian of its interval's samples on the
    /// system's manifold (the Fréchet mean of eq. 10 and the joint covariance over
    /// `[phase, Log]`), without EM: pbdlib's time-based GMM, and the paper's "GMR with the
    /// staging GMM" (Sec. 5.4), whose components are phase intervals. Every component averages
    /// every demonstration at its phases, so where the demonstrations disagree (the baseball
    /// grasped from several sides) the reference is their mean and the covariance their spread.
    /// The default.
    #[default]
    Phase,
    /// EM from those intervals on the joint density of `[phase, pose]` (`[reference_em]` sets
    /// its stopping rule). Where the demonstrations disagree the EM may give components to
    /// subsets of them: on the bundled baseball its cylindrical-z fit alternates between two
    /// mixtures to its iteration limit, and the GMR reference then turns its orientation by
    /// about 150 degrees between phases 0.28 and 0.42 and back, between one subset's mean and
    /// another's.
    Em,
}

impl std::str::FromStr for ReferenceFit {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "phase" => Ok(Self::Phase),
            "em" => Ok(Self::Em),
            _ => Err(SettingsError::Invalid {
                field: "reference_fit",
                reason: format!("`{s}` is not one of phase, em"),
            }
            .into()),
        }
    }
}

/// Default number of stages.
pub const DEFAULT_STAGES: usize = 4;
/// Default `lambda` of `Sigma + lambda I`.
pub const DEFAULT_REGULARIZATION: f64 = 1e-6;
/// Default number of phases on the reference grid.
pub const DEFAULT_REFERENCE_POINTS: usize = 101;

fn default_stages() -> usize {
    DEFAULT_STAGES
}
fn default_regularization() -> f64 {
    DEFAULT_REGULARIZATION
}
fn default_points() -> usize {
    DEFAULT_REFERENCE_POINTS
}

/// An analysis, as `analyses/*.toml` describe it. `name` and `recordings` are required; the
/// other fields have the defaults of [`AnalysisSettings::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSettings {
    /// Name; the report goes to `reports/<name>/`.
    pub name: String,
    /// Recordings: files, folders (their `*.mcap`), or `folder/prefix*suffix` patterns.
    /// Relative paths are relative to the analysis file's folder.
    pub recordings: Vec<PathBuf>,
    /// Number of stages (staging GMM components). Default 4.
    #[serde(default = "default_stages")]
    pub stages: usize,
    /// How the stages are found. Default `gmm`.
    #[serde(default)]
    pub staging: Staging,
    /// Candidate systems; default: all for the poses' dimension.
    #[serde(default)]
    pub candidates: Option<Vec<System>>,
    /// The deciding criterion. Default `metric`.
    #[serde(default)]
    pub criterion: Criterion,
    /// `lambda`, added to covariances for densities and precisions. Default 1e-6.
    #[serde(default = "default_regularization")]
    pub regularization: f64,
    /// Seed (for anything random). Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Number of phases at which references and precisions are evaluated. Default 101.
    #[serde(default = "default_points")]
    pub reference_points: usize,
    /// Components of each system's GMR over [phase, pose] that gives its reference. Default
    /// (`None`) four times the stages with `reference_fit = "phase"`, twice with `em`: the
    /// conditional mean of one component is linear in phase, and with one component per stage
    /// a stage that moves and then pauses (a grasp held at its end) gets a reference that
    /// overshoots the pause (on the bundled bowl at phase 1, where the demonstrations all end
    /// on the rim, 2.4 cm below it with EM and 1.2 cm with phase intervals). Fixed intervals
    /// cannot gather where the motion bends as EM's components can, so there are more of
    /// them: on the bundled baseball and chips can (closed
    /// loop, optimal, seeds 0-9, 500 trials each) 8 intervals gave 410 and 417 successes, 12
    /// gave 415 and 428, 16 gave 414 and 427, and the EM's 8 components 421 and 426; on the
    /// planar box opening (three stages) 9 intervals 473, 12 and the EM's 6 components 478.
    #[serde(default)]
    pub reference_components: Option<usize>,
    /// How the references' GMMs are fitted. Default `phase`.
    #[serde(default)]
    pub reference_fit: ReferenceFit,
    /// How long each reference's EM may run (only with `reference_fit = "em"`). Default
    /// (`None`): at most 200 iterations, stopped when the log-likelihood's relative change is at
    /// most 1e-10 ([`GmmSettings`]'s defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_em: Option<ReferenceEmSettings>,
}

/// The stopping rule of the references' EM (`[reference_em]` in an analysis file). Where the
/// stages' points spread round a circle or over several orientations the EM need not settle and
/// runs to its limit (`analyze` names those references); pbdlib's `EM_GMM` stops at 100
/// iterations or when the average log-likelihood changes by less than 1e-4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReferenceEmSettings {
    /// The most iterations. Default 200.
    pub max_iterations: usize,
    /// Also stop when the average log-likelihood per sample changes by at most this (after 5
    /// iterations; [`GmmSettings::average_tolerance`]). Default `None`.
    pub average_tolerance: Option<f64>,
}

impl Default for ReferenceEmSettings {
    fn default() -> Self {
        let gmm = GmmSettings::default();
        Self {
            max_iterations: gmm.max_iterations,
            average_tolerance: gmm.average_tolerance,
        }
    }
}

impl AnalysisSettings {
    /// An analysis of `recordings` named `name`, every other setting at its default.
    pub fn new(name: impl Into<String>, recordings: Vec<PathBuf>) -> Self {
        Self {
            name: name.into(),
            recordings,
            stages: DEFAULT_STAGES,
            staging: Staging::default(),
            candidates: None,
            criterion: Criterion::default(),
            regularization: DEFAULT_REGULARIZATION,
            seed: 0,
            reference_points: DEFAULT_REFERENCE_POINTS,
            reference_components: None,
            reference_fit: ReferenceFit::default(),
            reference_em: None,
        }
    }

    /// The GMR components of the references: `reference_components`, or four times the
    /// stages (phase intervals) or twice (EM).
    pub fn reference_component_count(&self) -> usize {
        let per_stage = match self.reference_fit {
            ReferenceFit::Phase => 4,
            ReferenceFit::Em => 2,
        };
        self.reference_components.unwrap_or(per_stage * self.stages)
    }

    /// Reads and validates an analysis file; recording paths are resolved against its folder.
    pub fn from_file(path: &Path) -> Result<Self> {
        let mut s: Self = crate::settings::read_toml(path, "analysis")?;
        let base = path.parent().unwrap_or(Path::new("."));
        s.recordings = s
            .recordings
            .iter()
            .map(|r| {
                if r.is_absolute() {
                    r.clone()
                } else {
                    base.join(r)
                }
            })
            .collect();
        s.validate()?;
        Ok(s)
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| {
            Err(SettingsError::Invalid { field, reason }.into())
        };
        if self.name.trim().is_empty() || self.name.contains(['/', '\\']) {
            return bad(
                "name",
                format!("`{}` is not a usable folder name", self.name),
            );
        }
        if self.recordings.is_empty() {
            return bad("recordings", "no recordings listed".into());
        }
        if self.stages == 0 {
            return bad("stages", "must be at least 1".into());
        }
        crate::settings::positive("regularization", self.regularization)?;
        if self.reference_points < 2 {
            return bad("reference_points", "must be at least 2".into());
        }
        if self.reference_components == Some(0) {
            return bad("reference_components", "must be at least 1".into());
        }
        if self.reference_em.is_some() && self.reference_fit != ReferenceFit::Em {
            return bad(
                "reference_em",
                "sets the references' EM, which runs only with reference_fit = \"em\"".into(),
            );
        }
        self.reference_gmm_settings()
            .validate()
            .map_err(|e| match e {
                Error::Settings(SettingsError::Invalid { field, reason }) => {
                    SettingsError::Invalid {
                        field: match field {
                            "max_iterations" => "reference_em.max_iterations",
                            "average_tolerance" => "reference_em.average_tolerance",
                            other => other,
                        },
                        reason,
                    }
                    .into()
                }
                other => other,
            })
    }

    /// The settings of each system's reference GMM: [`Self::reference_component_count`]
    /// components, this analysis's regularisation and seed, and `reference_em`'s
    /// stopping rule.
    pub fn reference_gmm_settings(&self) -> GmmSettings {
        let em = self.reference_em.unwrap_or_default();
        GmmSettings {
            components: self.reference_component_count(),
            regularization: self.regularization,
            seed: self.seed,
            max_iterations: em.max_iterations,
            average_tolerance: em.average_tolerance,
            ..GmmSettings::default()
        }
    }
}
