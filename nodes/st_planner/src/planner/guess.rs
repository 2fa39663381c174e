//! Initial guesses for the optimiser: a cold start along the front end's path, and a warm
//! start from the plan in force shifted to now, with detours around what blocks it.

use super::*;

pub(super) fn cold_guess(
    params: &StPlannerParams,
    input: &PlannerInput<'_>,
    head: BoundaryState,
    goal: &Goal,
    status: &mut PlannerStatus,
) -> Option<ColdGuess> {
    let start = head.position_m;
    let mut points = vec![start, goal.position_m];
    let mut reachable = None;
    if let Some(grid) = input.costmap {
        match front_end::plan_path(params, grid, start, goal.position_m) {
            Ok(path) => {
                status.front_end_reached_goal = Some(path.reached_goal || path.exits_toward_goal);
                let mut pts = path.points;
                if let Some(&end) = pts.last() {
                    if path.reached_goal || path.exits_toward_goal {
                        if (end - goal.position_m).length() > 1e-9 {
                            pts.push(goal.position_m);
                        }
                    } else if let Some(cut) = pull_back(&pts, params.footprint.front_m) {
                        // A* plans the flat output (rear axle) with a half-width margin;
                        // stopping there would leave the front overhang in the obstacle.
                        pts = cut;
                        reachable = pts.last().copied();
                    } else {
                        // Nowhere to go: the caller brakes rather than drive into the obstacle.
                        return None;
                    }
                }
                if pts.len() >= 2 {
                    points = pts;
                }
            }
            Err(e) => status.front_end_error = Some(e),
        }
    }
    let v_end = if reachable.is_some() {
        0.0
    } else {
        goal.speed_mps
    };
    Some(ColdGuess {
        points,
        v_start: head.velocity_mps.length(),
        v_end,
        reachable,
    })
}

/// A guess that turns forward toward a goal behind the robot: a half circle of `radius` to the
/// goal's side, then straight to the goal.
pub(super) fn forward_turn(start: DVec2, heading: DVec2, goal: DVec2, radius: f64) -> Vec<DVec2> {
    let h = heading.normalize_or(DVec2::X);
    let side = if h.perp_dot(goal - start) < 0.0 {
        -1.0
    } else {
        1.0
    };
    let n = h.perp() * side;
    vec![
        start,
        start + h * radius + n * radius,
        start + n * 2.0 * radius,
        goal,
    ]
}

/// The front end's path and speeds for a cold start.
pub(super) struct ColdGuess {
    pub(super) points: Vec<DVec2>,
    pub(super) v_start: f64,
    pub(super) v_end: f64,
    /// Set when the goal is unreachable: the stand-in end point.
    pub(super) reachable: Option<DVec2>,
}

/// The polyline shortened by `by_m` at its end, if enough of it remains to move at all.
pub(super) fn pull_back(points: &[DVec2], by_m: f64) -> Option<Vec<DVec2>> {
    let len = front_end::polyline_length(points);
    let keep = len - by_m.max(0.0);
    if keep < 0.1 {
        return None;
    }
    let mut out = vec![points[0]];
    let mut acc = 0.0;
    for w in points.windows(2) {
        let l = (w[1] - w[0]).length();
        if acc + l >= keep {
            out.push(w[0] + (w[1] - w[0]) * ((keep - acc) / l.max(1e-12)));
            return Some(out);
        }
        acc += l;
        out.push(w[1]);
    }
    Some(out)
}

/// Left and right detours of a path around the point where its optimised trajectory hit a
/// person: the initial guess that passed through the person is a saddle of the objective (by
/// symmetry the gradient has no sideways component), so the optimiser needs a guess on one side.
pub(super) fn detours(points: &[DVec2], at: DVec2, offset_m: f64) -> [Vec<DVec2>; 2] {
    // Insert the detour vertex at the projection of `at` onto the nearest segment.
    let mut best = (f64::INFINITY, 0usize, at, DVec2::X);
    for (i, w) in points.windows(2).enumerate() {
        let d = w[1] - w[0];
        let l2 = d.length_squared();
        let s = if l2 > 0.0 {
            ((at - w[0]).dot(d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let proj = w[0] + d * s;
        let dist = (proj - at).length();
        if dist < best.0 {
            best = (dist, i, proj, d.normalize_or(DVec2::X));
        }
    }
    let (_, seg, proj, dir) = best;
    let normal = dir.perp();
    [1.0, -1.0].map(|side| {
        let mut out = points[..=seg].to_vec();
        out.push(proj + normal * side * offset_m);
        out.extend_from_slice(&points[seg + 1..]);
        out
    })
}

/// The previous plan's waypoints and durations with the elapsed time cut off the front.
pub(super) fn shift_plan(
    params: &StPlannerParams,
    plan: &Plan,
    now: Time,
) -> Option<(Vec<DVec2>, Vec<f64>)> {
    let elapsed = now.secs_since(plan.trajectory.start_time);
    if !elapsed.is_finite() || elapsed < 0.0 || plan.durations.is_empty() {
        return None;
    }
    let min_first = 2.0 * params.min_piece_duration_s;
    let mut t_end = 0.0;
    for (i, &d) in plan.durations.iter().enumerate() {
        t_end += d;
        if t_end - elapsed > min_first {
            let mut durations = vec![t_end - elapsed];
            durations.extend_from_slice(&plan.durations[i + 1..]);
            let waypoints = plan.waypoints[i.min(plan.waypoints.len())..].to_vec();
            return Some((waypoints, durations));
        }
    }
    None
}
