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

impl WeightSource {
    pub fn as_str(self) -> &'static str {
        match self {
            WeightSource::Policy => "policy",
            WeightSource::Fallback => "fallback",
            WeightSource::Fixed => "fixed",
        }
    }
}

/// What one `/st_planner/weights` message tells the planner.
#[derive(Clone, Debug, PartialEq)]
pub enum WeightsCommand {
    /// Plan on the policy's weights.
    Policy(PlannerWeights),
    /// Plan on weights a user or an evaluation fixed.
    Fixed(PlannerWeights),
    /// The policy cannot speak (no model, stale observation, failed inference; `reason` says
    /// which): plan on the planner's own `default_weights`. One knob for the weights without
    /// a policy, the planner's, whether the policy says so or falls silent.
    Fallback { reason: String },
}

impl WeightsCommand {
    pub fn source(&self) -> WeightSource {
        match self {
            WeightsCommand::Policy(_) => WeightSource::Policy,
            WeightsCommand::Fixed(_) => WeightSource::Fixed,
            WeightsCommand::Fallback { .. } => WeightSource::Fallback,
        }
    }

    /// The weights to plan on; `None` for a fallback (the planner's defaults).
    pub fn weights(&self) -> Option<&PlannerWeights> {
        match self {
            WeightsCommand::Policy(w) | WeightsCommand::Fixed(w) => Some(w),
            WeightsCommand::Fallback { .. } => None,
        }
    }

    /// The weights checked ([`PlannerWeights::validate`]); a fallback is always valid.
    pub fn validate(&self) -> Result<(), InvalidWeight> {
        self.weights().map_or(Ok(()), PlannerWeights::validate)
    }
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
        self.validate().is_ok()
    }

    /// The one check of a weight set (the wire, the params, weights files and the planner all
    /// call it): every weight finite and >= 0, else the first that is not, by name.
    pub fn validate(&self) -> Result<(), InvalidWeight> {
        check_weights(&Self::NAMES, &self.to_array())
    }

    /// The weights a policy action means: `w_i = 10^(ACTION_DECADES * clamp(a_i, -1, 1))`
    /// around the balanced set `all = 1`, so a zero action is the paper's `ST(all = 1)` and
    /// each weight spans [0.032, 31.6]. The training environment and the inference node both
    /// call this; a non-finite action is an error, never a weight.
    pub fn from_action(action: &[f32; 5]) -> Result<Self, NonFiniteAction> {
        let mut w = [0.0; 5];
        for (i, a) in action.iter().enumerate() {
            w[i] = weight_from_action(1.0, *a, i)?;
        }
        Ok(Self::from_array(w))
    }
}

/// A weight that is NaN, infinite or negative: a negative weight would reward what the
/// planner should avoid.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("weight {name} = {value} is not usable: allowed a finite value >= 0")]
pub struct InvalidWeight {
    pub name: &'static str,
    pub value: f64,
}

/// Every weight of a set (any controller's: `names[i]` is `values[i]`'s) finite and >= 0,
/// else the first that is not, by name.
pub fn check_weights(names: &[&'static str], values: &[f64]) -> Result<(), InvalidWeight> {
    match names
        .iter()
        .zip(values)
        .find(|(_, w)| !(w.is_finite() && **w >= 0.0))
    {
        Some((name, &value)) => Err(InvalidWeight { name, value }),
        None => Ok(()),
    }
}

/// How many decades either side of its base a weight can move under a policy action.
pub const ACTION_DECADES: f64 = 1.5;

/// A policy produced a NaN or infinite action component.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("policy action component {index} is {value}, not a finite number")]
pub struct NonFiniteAction {
    pub index: usize,
    pub value: f32,
}

/// `base * 10^(ACTION_DECADES * clamp(a, -1, 1))`: the one action-to-weight mapping, for the
/// planner's weights and the DWA baseline's alike. `index` only names the component in the
/// error.
pub fn weight_from_action(base: f64, a: f32, index: usize) -> Result<f64, NonFiniteAction> {
    if !a.is_finite() {
        return Err(NonFiniteAction { index, value: a });
    }
    let a = f64::from(a).clamp(-1.0, 1.0);
    Ok(base * 10f64.powf(ACTION_DECADES * a))
}

#[cfg(test)]
mod action_tests {
    use super::*;

    #[test]
    fn zero_action_is_all_ones_and_range_is_clamped() {
        let w = PlannerWeights::from_action(&[0.0; 5]).expect("finite");
        assert_eq!(w, PlannerWeights::uniform(1.0));
        let hi = PlannerWeights::from_action(&[1.0, 5.0, -1.0, -9.0, 0.5]).expect("finite");
        let top = 10f64.powf(ACTION_DECADES);
        assert!((hi.w_time - top).abs() < 1e-9 && (hi.w_feasibility - top).abs() < 1e-9);
        assert!((hi.w_yaw_rate - 1.0 / top).abs() < 1e-12);
        assert!((hi.w_static - 1.0 / top).abs() < 1e-12);
        assert!((hi.w_dynamic - 10f64.powf(0.75)).abs() < 1e-9);
    }

    #[test]
    fn non_finite_action_is_an_error() {
        let e =
            PlannerWeights::from_action(&[0.0, 0.0, f32::NAN, 0.0, 0.0]).expect_err("NaN refused");
        assert_eq!(e.index, 2);
        assert!(PlannerWeights::from_action(&[f32::INFINITY, 0.0, 0.0, 0.0, 0.0]).is_err());
    }
}
