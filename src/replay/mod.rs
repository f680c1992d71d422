//! Closed-loop replay of a skill (paper Sec. 5): the trials' success criteria (Table 4).
//!
//! The criteria are in [`success`], the starts and the object's placement in [`protocol`]; the
//! trial loop and the recorded runs build on them.

pub mod protocol;
pub mod record;
pub mod runs;
pub mod success;
pub mod sweep;
pub mod trial;

pub use protocol::{
    PLACEMENT_BOX, Placement, StartDraw, StartSampler, TrialStart, place_object, place_trial,
};
pub use trial::{
    Perturbation, TrialRun, TrialSample, TrialSettings, TrialSetup, run_ilqr_trial,
    run_ilqr_trial_from, run_trial, run_trial_from, trial_start,
};

pub use success::{
    Opening, PoseMatch, Symmetry, TrialPath, Verdict, check_opening, judge, match_final_pose,
};
