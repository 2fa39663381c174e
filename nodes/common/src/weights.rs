//! The five objective weights the policy sets for the planner (paper eq. 6).

use serde::{Deserialize, Serialize};

/// Where a set of weights came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightSource {
    /// The learned policy's output.
    Policy,
    /// Defaults from params: no policy, a stale policy, or a policy that failed.
    Fallback,
    /// Set by a user or an evaluation run.
    Fixed,
}

/// `w = (w_T, w_f, w_yawrate, w_s, w_h)`: time, feasibility, yaw rate, static and dynamic
/// obstacle weights. Dimensionless multipliers on the planner's base scales.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerWeights {
    pub w_time: f64,
    pub w_feasibility: f64,
    pub w_yaw_rate: f64,
    pub w_static: f64,
    pub w_dynamic: f64,
}

impl Default for PlannerWeights {
    /// The paper's balanced fixed-weight baseline, `all = 1`.
    fn default() -> Self {
        Self::uniform(1.0)
    }
}

impl PlannerWeights {
    pub const NAMES: [&'static str; 5] = [
        "w_time",
        "w_feasibility",
        "w_yaw_rate",
        "w_static",
        "w_dynamic",
    ];

    pub const fn uniform(w: f64) -> Self {
        Self {
            w_time: w,
            w_feasibility: w,
            w_yaw_rate: w,
            w_static: w,
            w_dynamic: w,
        }
    }

    pub fn to_array(&self) -> [f64; 5] {
        [
            self.w_time,
            self.w_feasibility,
            self.w_yaw_rate,
            self.w_static,
            self.w_dynamic,
        ]
    }

    pub fn from_array(a: [f64; 5]) -> Self {
        Self {
            w_time: a[0],
            w_feasibility: a[1],
            w_yaw_rate: a[2],
            w_static: a[3],
            w_dynamic: a[4],
        }
    }

    /// Weights must be finite and non-negative to define a sensible objective.
    pub fn is_valid(&self) -> bool {
        self.to_array().iter().all(|w| w.is_finite() && *w >= 0.0)
    }
}
