//! Conversions at the edge that need a core's types (the generic ones are
//! `swan_msgs::convert`, which knows only `swan-common`).

use swan_msgs::convert;
use swan_msgs::swan_msgs::PlannerStatus as StatusMsg;
use swan_st_planner::node::{Hold, StatusReport, WeightsOrigin};
use swan_st_planner::{PlanSource, ReplanReason};

/// `swan_msgs/PlannerStatus.replan_reason` for a cycle's reason; a cycle that did not replan
/// reads as `PERIODIC` (the message has no "none").
pub fn replan_reason_code(r: Option<ReplanReason>) -> u8 {
    match r {
        Some(ReplanReason::Initial | ReplanReason::NewGoal) => StatusMsg::NEW_GOAL,
        Some(ReplanReason::NewWeights) => StatusMsg::NEW_WEIGHTS,
        Some(ReplanReason::PredictedCollision) => StatusMsg::PREDICTED_COLLISION,
        Some(ReplanReason::TrackingError) => StatusMsg::TRACKING_ERROR,
        Some(ReplanReason::PlanExhausted) => StatusMsg::PLAN_EXHAUSTED,
        Some(ReplanReason::Stalled) => StatusMsg::STALLED,
        Some(ReplanReason::Periodic) | None => StatusMsg::PERIODIC,
    }
}

/// An episode event for `/sim/events`, its header in `frame_id` (the map frame).
pub fn event_to_msg(
    e: &swan_sim::node::EpisodeEvent,
    frame_id: &str,
) -> swan_msgs::swan_msgs::EpisodeEvent {
    use swan_msgs::swan_msgs::EpisodeEvent as Msg;
    use swan_sim::node::EventKind;
    let m = &e.metrics;
    Msg {
        header: convert::header(e.stamp, frame_id),
        episode: e.episode,
        kind: match e.kind {
            EventKind::Start => Msg::START,
            EventKind::GoalReached => Msg::GOAL_REACHED,
            EventKind::Collision => Msg::COLLISION,
            EventKind::Timeout => Msg::TIMEOUT,
            EventKind::End => Msg::END,
        },
        value: e.value,
        detail: e.detail.clone(),
        seed: e.seed,
        start: convert::pose_to_msg(&e.start),
        goal: swan_msgs::geometry_msgs::Point {
            x: e.goal.x,
            y: e.goal.y,
            z: 0.0,
        },
        metrics: swan_msgs::swan_msgs::EpisodeMetrics {
            complete: m.complete,
            time_s: m.time_s,
            distance_m: m.distance_m,
            collided: m.collided,
            active_collisions: m.active_collisions,
            contact_samples: m.contact_samples,
            person_contact_samples: m.person_contact_samples,
            static_contact_samples: m.static_contact_samples,
            min_person_distance_m: m.min_person_distance_m,
            intimate_intrusions: m.intimate_intrusions,
            personal_intrusions: m.personal_intrusions,
            intimate_time_s: m.intimate_time_s,
            personal_time_s: m.personal_time_s,
            invalid_commands: m.invalid_commands,
            straight_line_m: m.straight_line_m,
            stopped_time_s: m.stopped_time_s,
            longest_stop_near_people_s: m.longest_stop_near_people_s,
            froze: m.froze,
            min_ttc_s: m.min_ttc_s,
            rms_jerk_mps3: m.rms_jerk_mps3,
            turning_rad: m.turning_rad,
            min_turning_rad: m.min_turning_rad,
        },
    }
}

/// A planner status report for `/st_planner/status`, its header in `frame_id`.
pub fn status_to_msg(r: &StatusReport, frame_id: &str) -> StatusMsg {
    let s = &r.planner;
    let w = s.weights;
    StatusMsg {
        header: convert::header(r.stamp, frame_id),
        success: s.success,
        replan_reason: replan_reason_code(s.replan_reason),
        message: r.message.clone(),
        iterations: u32::try_from(s.iterations).unwrap_or(u32::MAX),
        solve_time_s: r.solve_time_s,
        j_control: s.terms.jerk,
        j_time: s.terms.time_s,
        j_feasibility: s.terms.feasibility,
        j_yaw_rate: s.terms.yaw_rate,
        j_static: s.terms.static_obstacle,
        j_dynamic: s.terms.dynamic_obstacle,
        total: s.cost,
        plan_source: match s.source {
            PlanSource::None => StatusMsg::PLAN_NONE,
            PlanSource::Unchanged => StatusMsg::PLAN_UNCHANGED,
            PlanSource::Optimised => StatusMsg::PLAN_OPTIMISED,
            PlanSource::KeptPrevious => StatusMsg::PLAN_KEPT_PREVIOUS,
            PlanSource::Braking => StatusMsg::PLAN_BRAKING,
        },
        hold: match r.hold {
            None => StatusMsg::HOLD_NONE,
            Some(Hold::NoOdom) => StatusMsg::HOLD_ODOM,
            Some(Hold::NoCostmap) => StatusMsg::HOLD_COSTMAP,
            Some(Hold::NoPeople) => StatusMsg::HOLD_PEOPLE,
            Some(Hold::GoalUnavailable) => StatusMsg::HOLD_GOAL_UNAVAILABLE,
            Some(Hold::Cancelled) => StatusMsg::HOLD_CANCELLED,
        },
        weights_source: weights_source_code(&r.weights_origin),
        w_time: w.w_time,
        w_feasibility: w.w_feasibility,
        w_yaw_rate: w.w_yaw_rate,
        w_static: w.w_static,
        w_dynamic: w.w_dynamic,
        consecutive_failures: s.consecutive_failures,
    }
}

/// `swan_msgs/PlannerStatus.weights_source` for where the weights in force came from.
pub fn weights_source_code(o: &WeightsOrigin) -> u8 {
    match o {
        WeightsOrigin::Defaults => StatusMsg::WEIGHTS_DEFAULT,
        WeightsOrigin::Policy { .. } => StatusMsg::WEIGHTS_POLICY,
        WeightsOrigin::Fixed { .. } => StatusMsg::WEIGHTS_FIXED,
        WeightsOrigin::PolicyFallback { .. } => StatusMsg::WEIGHTS_POLICY_FALLBACK,
        WeightsOrigin::Timeout { .. } => StatusMsg::WEIGHTS_TIMEOUT,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replan_reasons_have_their_own_codes() {
        use ReplanReason as R;
        use StatusMsg as S;
        let code = |r| replan_reason_code(Some(r));
        assert_eq!(code(R::Stalled), S::STALLED);
        assert_eq!(code(R::Initial), S::NEW_GOAL);
        assert_eq!(replan_reason_code(None), S::PERIODIC);
        let mut all: Vec<u8> = [
            R::NewWeights,
            R::PredictedCollision,
            R::NewGoal,
            R::TrackingError,
            R::Periodic,
            R::PlanExhausted,
            R::Stalled,
        ]
        .into_iter()
        .map(code)
        .collect();
        all.sort_unstable();
        assert_eq!(all, vec![0, 1, 2, 3, 4, 5, 6]);
    }
}
