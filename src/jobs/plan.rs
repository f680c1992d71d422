//! The plan job (`geomimic plan`): the open-loop kinematic iLQR plan of a skill (paper
//! App. A.6-A.7), from a start configuration, with the object placed so that the start holds
//! the demonstrations' mean start pose.

use serde::{Deserialize, Serialize};

use super::robot_for;
use crate::control::{IlqrProblem, IlqrSettings, IlqrStatus, Track, frame_pose, solve_ilqr};
use crate::error::{Result, SettingsError};
use crate::replay::place_object;
use crate::skill::json::pose_seven;
use crate::skill::{Skill, Strategy};

/// What `geomimic plan` plans.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanSettings {
    /// The references planned for: the selected systems or one candidate system.
    pub strategy: Strategy,
    /// The start configuration; `None` is the robot's home.
    pub q0: Option<Vec<f64>>,
    /// Knots over the mean demonstration duration, at least 2.
    pub knots: usize,
    /// Control weight per joint: `R = r I`, positive.
    pub r: f64,
}

impl Default for PlanSettings {
    fn default() -> Self {
        Self {
            strategy: Strategy::Optimal,
            q0: None,
            knots: 100,
            r: 1e-3,
        }
    }
}

impl PlanSettings {
    /// Checks ranges: at least 2 knots, a positive finite `r`.
    pub fn validate(&self) -> Result<()> {
        if self.knots < 2 {
            return Err(SettingsError::Invalid {
                field: "knots",
                reason: format!("must be at least 2, got {}", self.knots),
            }
            .into());
        }
        crate::settings::positive("r", self.r)
    }
}

/// One knot of a plan: the joint state, the command and the reference it tracks.
#[derive(Debug, Clone, Serialize)]
pub struct PlanKnot {
    /// Time from the start (s).
    pub t: f64,
    /// The knot's phase in `[0, 1]`.
    pub phase: f64,
    /// Joint values.
    pub q: Vec<f64>,
    /// Joint velocities commanded from this knot (zero at the last).
    pub u: Vec<f64>,
    /// The system the reference is in.
    pub system: &'static str,
    /// The reference as a pose in the object's frame, `x, y, z, qw, qx, qy, qz`.
    pub reference_pose: [f64; 7],
    /// The reference's precision matrix, rows.
    pub precision: Vec<Vec<f64>>,
}

/// A skill's plan, as `geomimic plan --json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// The strategy planned for.
    pub strategy: Strategy,
    /// The robot's frame that tracks the references.
    pub frame: String,
    /// The knots' spacing (s).
    pub dt: f64,
    /// The object's pose in the robot's frame.
    #[serde(rename = "world_T_object")]
    pub world_t_object: [f64; 7],
    /// The control weights, one per joint.
    pub r: Vec<f64>,
    /// The knots.
    pub knots: Vec<PlanKnot>,
    /// The tracking part of the cost.
    pub tracking_cost: f64,
    /// The effort part of the cost.
    pub effort_cost: f64,
    /// The joint-limit barrier's part of the cost.
    pub barrier_cost: f64,
    /// The cost.
    pub cost: f64,
    /// The cost after each iteration.
    pub history: Vec<f64>,
    /// The barrier weight in force at the end.
    pub barrier_weight: f64,
    /// Where in `history` the barrier weight grew (the cost may rise there).
    pub weight_raised_at: Vec<usize>,
    /// Iterations run.
    pub iterations: usize,
    /// How the solver ended.
    pub status: IlqrStatus,
    /// The last knot's residual in the tangent coordinates of its system.
    #[serde(skip)]
    pub final_residual: Vec<f64>,
    /// The system of the last knot.
    #[serde(skip)]
    pub final_system: &'static str,
}

impl Plan {
    /// The plan as pretty JSON.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        serde_json::to_vec_pretty(self).map_err(|source| crate::Error::Json { source })
    }
}

/// Plans `skill` with `settings` on the robot it runs on ([`robot_for`]).
pub fn plan(skill: &Skill, settings: &PlanSettings) -> Result<Plan> {
    settings.validate()?;
    let (robot, home) = robot_for(skill)?;
    let frame = robot.default_frame().to_string();
    let chain = robot.chain(&frame)?;
    let q0 = settings.q0.clone().unwrap_or(home);
    chain.check(&q0)?;
    let world_t_object = place_object(&frame_pose(&chain, &q0), &skill.start_pose);
    let last = settings.knots - 1;
    let dt = skill.duration / last as f64;
    let phases: Vec<f64> = (0..=last).map(|k| k as f64 / last as f64).collect();
    let track = Track::from_skill_at(skill, settings.strategy, &phases)?;
    let problem = IlqrProblem {
        chain: &chain,
        track: &track,
        world_t_object,
        dt,
        r: vec![settings.r; chain.dof()],
        q0,
    };
    let result = solve_ilqr(&problem, &IlqrSettings::default())?;
    let knots = track
        .knots
        .iter()
        .enumerate()
        .map(|(k, knot)| {
            Ok(PlanKnot {
                t: k as f64 * dt,
                phase: knot.phase,
                q: result.q[k].iter().copied().collect(),
                u: result
                    .u
                    .get(k)
                    .map_or_else(|| vec![0.0; chain.dof()], |u| u.iter().copied().collect()),
                system: knot.system.name(),
                reference_pose: pose_seven(
                    &knot
                        .system
                        .decode_lifted(skill.dimension, knot.point.as_slice())?,
                ),
                precision: knot
                    .precision
                    .row_iter()
                    .map(|r| r.iter().copied().collect())
                    .collect(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let end = problem.object_pose(result.q[last].as_slice());
    let final_residual = track
        .residual(&track.knots[last], &end)
        .map(|e| e.iter().copied().collect())
        .unwrap_or_default();
    Ok(Plan {
        strategy: settings.strategy,
        frame,
        dt,
        world_t_object: pose_seven(&world_t_object),
        r: problem.r.clone(),
        knots,
        tracking_cost: result.tracking_cost,
        effort_cost: result.effort_cost,
        barrier_cost: result.barrier_cost,
        cost: result.cost,
        history: result.history,
        barrier_weight: result.barrier_weight,
        weight_raised_at: result.weight_raised_at,
        iterations: result.iterations,
        status: result.status,
        final_residual,
        final_system: track.knots[last].system.name(),
    })
}
