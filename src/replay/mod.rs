//! Closed-loop replay of a skill (paper Sec. 5): the trials' success criteria (Table 4).
//!
//! The criteria are in [`success`]; the trial loop and the recorded runs build on them.

pub mod success;

pub use success::{
    Opening, PoseMatch, Shape, Symmetry, TrialPath, Verdict, check_opening, judge, match_final_pose,
};
