//! When a stopped robot backs out (a stall, or static failures in a row at rest), and which
//! back-out arc it takes; the arc's geometry is [`crate::recovery`]'s.

use super::collision::{GRID_RIPPLE_M, body_samples, static_clearance_at};
use super::*;

impl Planner {
    /// Watches for a stall (standing with a forward plan) and, once it has lasted
    /// `replan.stall_timeout_s`, backs out; `Some` is this cycle's output then.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn stall_recovery(
        params: &StPlannerParams,
        state: &mut PlannerState,
        status: &mut PlannerStatus,
        robot: &RobotState,
        people: &[(u64, MovingDisc)],
        input: &PlannerInput<'_>,
        goal: Goal,
    ) -> Option<PlannerOutput> {
        let r = &params.replan;
        let here = robot.pose.position();
        // A forward plan that still has somewhere to go: standing at the end of a plan to a
        // stand-in for an unreachable goal is not a stall.
        let forward_plan = state.plan.as_ref().is_some_and(|p| {
            let end = p.trajectory.eval_rel(p.trajectory.duration_s()).position_m;
            !p.braking && !p.reverse && (end - here).length() > r.stall_distance_m
        });
        // Held by failed replans (braking, or a back-out that could not move), for any reason
        // but the way ending here.
        let blocked = state.last_failure.is_some()
            && !matches!(state.last_failure, Some(FailureReason::Unreachable));
        let timeout_s = if forward_plan {
            r.stall_timeout_s
        } else if blocked {
            r.blocked_timeout_s
        } else {
            0.0
        };
        if timeout_s <= 0.0 {
            state.stall = None;
            return None;
        }
        let now = input.now;
        match state.stall {
            Some((since, at)) if (here - at).length() <= r.stall_distance_m && now >= since => {
                if now.secs_since(since) < timeout_s {
                    return None;
                }
            }
            _ => {
                state.stall = Some((now, here));
                return None;
            }
        }
        // Stalled: whatever happens now, the next stall is timed afresh.
        state.stall = Some((now, here));
        let trajectory = back_out(params, robot, people, input, &goal)?;
        status.replan_reason = Some(ReplanReason::Stalled);
        status.success = true;
        state.last_replan = Some(now);
        state.total_replans += 1;
        let tail = BoundaryState {
            position_m: goal.position_m,
            velocity_mps: goal.end_velocity(),
            acceleration_mps2: DVec2::ZERO,
        };
        Self::adopt_back_out(state, status, trajectory, goal, tail);
        status.consecutive_failures = 0;
        Some(Self::output(state, status.clone()))
    }

    /// Makes a back-out arc the plan; the forward attempts after it count afresh toward
    /// another one.
    pub(super) fn adopt_back_out(
        state: &mut PlannerState,
        status: &mut PlannerStatus,
        trajectory: PolyTrajectory,
        goal: Goal,
        tail: BoundaryState,
    ) {
        status.source = PlanSource::Optimised;
        status.recovering = true;
        state.consecutive_failures = 0;
        state.plan = Some(Plan {
            trajectory,
            goal,
            tail,
            waypoints: Vec::new(),
            durations: Vec::new(),
            braking: false,
            reverse: true,
        });
    }
}

/// A failed plan whose collision with a person comes this soon, with the clearance already
/// negative, is a person pressed against the robot rather than one in its way ahead, s.
pub(super) const PRESSED_WITHIN_S: f64 = 0.2;

/// The back-out arc for a robot stopped where no forward plan is collision-free: among arcs
/// of `replan.recovery_distance_m` (or half that) at a few curvatures up to 90 % of the
/// steering limit, the collision-free one (static obstacles to its end, people over the
/// check horizon) after which the robot points most nearly at the way on: the front end's
/// path 1.5 m ahead (the goal itself without a costmap). `None` when every arc collides.
pub(super) fn back_out(
    params: &StPlannerParams,
    robot: &RobotState,
    people: &[(u64, MovingDisc)],
    input: &PlannerInput<'_>,
    goal: &Goal,
) -> Option<PolyTrajectory> {
    let start = robot.pose;
    let here = start.position();
    let mut toward = goal.position_m;
    if let Some(grid) = input.costmap
        && let Ok(path) = front_end::plan_path(params, grid, here, goal.position_m)
        && path.points.len() >= 2
    {
        let len = front_end::polyline_length(&path.points);
        toward = front_end::point_at(&path.points, len.min(1.5));
    }
    let r = &params.replan;
    let k_max = 0.9 * params.max_curvature_per_m();
    let heading = start.heading();
    let fp = FootprintModel::new(params);
    let mut best: Option<(f64, PolyTrajectory)> = None;
    for length in [r.recovery_distance_m, 0.5 * r.recovery_distance_m] {
        for c in [0.0, 0.5, -0.5, 1.0, -1.0] {
            let curvature = c * k_max;
            let end = recovery::back_out_pose(start, curvature, length);
            let to = toward - end.position();
            let err = if to.length() > 1e-6 {
                swan_common::geometry::wrap_angle(to.y.atan2(to.x) - end.yaw_rad).abs()
            } else {
                0.0
            };
            // A shorter arc only where it points clearly better (it leaves less room).
            let score = err
                + if length < r.recovery_distance_m {
                    0.1
                } else {
                    0.0
                };
            if best.as_ref().is_some_and(|(b, _)| *b <= score) {
                continue;
            }
            if !backs_out_clear(params, &fp, input.field, start, curvature, length) {
                continue;
            }
            let tr = recovery::back_out_trajectory(
                start,
                curvature,
                length,
                r.recovery_speed_mps,
                input.now,
            );
            if reverse_clear_of_people(params, &fp, &tr, 0.0, heading, people) {
                best = Some((score, tr));
            }
        }
    }
    best.map(|(_, tr)| tr)
}

/// Static clearance of the footprint's covering circles at `pose`, metres.
pub(super) fn static_clearance(fp: &FootprintModel, field: &dyn DistanceField, pose: Pose2) -> f64 {
    static_clearance_at(fp, field, pose.position(), pose.heading())
}

/// Whether backing along the arc keeps clear of static obstacles. The covering circles reach a
/// few centimetres beyond the body, so a robot stopped close to a jamb may already be "in
/// collision" by the planner's check (exactly where it gets stuck): backing out is then
/// allowed as long as it never gets closer than where it starts and ends farther away.
pub(super) fn backs_out_clear(
    params: &StPlannerParams,
    fp: &FootprintModel,
    field: &dyn DistanceField,
    start: Pose2,
    curvature: f64,
    length: f64,
) -> bool {
    let c0 = static_clearance(fp, field, start);
    let floor = c0.min(params.replan.collision_margin_m) - GRID_RIPPLE_M;
    let steps = ((length / 0.02).ceil() as usize).max(1);
    let mut c = c0;
    for k in 1..=steps {
        let pose = recovery::back_out_pose(start, curvature, length * k as f64 / steps as f64);
        c = static_clearance(fp, field, pose);
        if c.is_nan() || c < floor - 1e-9 {
            return false;
        }
    }
    c >= params.replan.collision_margin_m || c > c0 + 0.02
}

/// Whether backing along `trajectory` from its time `from_s` (over the collision horizon)
/// keeps clear of the people: clear of everyone by `people_collision_margin_m`, except that a
/// person already closer than that at the start (pressed against the robot, which in a
/// doorway neither can pass) must only never get closer and end farther away, the way
/// [`backs_out_clear`] treats a jamb the robot stands against. `heading` is the body's heading
/// at `from_s`; backwards, it stays opposite to the velocity.
pub(super) fn reverse_clear_of_people(
    params: &StPlannerParams,
    fp: &FootprintModel,
    trajectory: &PolyTrajectory,
    from_s: f64,
    heading: DVec2,
    people: &[(u64, MovingDisc)],
) -> bool {
    let margin = params.replan.people_collision_margin_m;
    let end = trajectory
        .duration_s()
        .min(from_s + params.replan.collision_horizon_s.max(0.0));
    let start_heading = if heading.length() > 0.5 {
        heading.normalize()
    } else {
        DVec2::X
    };
    let start = trajectory.eval_rel(from_s).position_m;
    let start_clearance: Vec<f64> = people
        .iter()
        .map(|(_, q)| {
            fp.person_distance(start, start_heading, q.at(0.0), q.radius_m)
                .0
        })
        .collect();
    let mut last = start_clearance.clone();
    let mut steps = 0;
    for (t, position, heading) in body_samples(params, trajectory, from_s, end, heading, true, 1) {
        steps += 1;
        for (i, (_, q)) in people.iter().enumerate() {
            let d = fp
                .person_distance(position, heading, q.at(t - from_s), q.radius_m)
                .0;
            if d.is_nan() || d < start_clearance[i].min(margin) - 1e-9 {
                return false;
            }
            last[i] = d;
        }
    }
    start_clearance
        .iter()
        .zip(&last)
        .all(|(&d0, &d)| d0 >= margin || d > d0 + 0.02 || steps == 0)
}
