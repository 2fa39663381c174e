//! The checks a trajectory must pass: the footprint's clearance to static obstacles (through
//! its covering circles, on the distance field) and to people moved at constant velocity.

use super::backout::reverse_clear_of_people;
use super::*;

/// A collision found along a trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collision {
    /// Seconds after the check's start.
    pub time_s: f64,
    pub clearance_m: f64,
    pub with_person: Option<u64>,
    /// Where the robot (flat output) is at that time.
    pub position_m: DVec2,
}

impl From<Collision> for FailureReason {
    fn from(c: Collision) -> Self {
        FailureReason::InCollision {
            time_s: c.time_s,
            clearance_m: c.clearance_m,
            with_person: c.with_person,
            position_m: c.position_m,
        }
    }
}

/// The first time after `from_s` (trajectory-relative) at which the footprint comes closer
/// than `replan.collision_margin_m` to a static obstacle (through the covering circles, up to
/// the trajectory's end) or, within `people_horizon_s`, closer than
/// `replan.people_collision_margin_m` to a person (moved at constant
/// velocity from positions given at trajectory time `from_s`). Constant-velocity predictions
/// are only trusted over the horizon; static obstacles are checked to the end, so a plan that
/// ends in a wall is never accepted.
///
/// A body that starts inside the static margin (but no deeper than
/// [`ESCAPE_MIN_CLEARANCE_M`]) may leave it: until its clearance first reaches the margin it
/// must only never get closer than where it started (less [`GRID_RIPPLE_M`]), and it must
/// reach the margin before the trajectory ends. Without this a robot the tracker or a push
/// left a centimetre too close to a jamb could plan nothing at all, forwards or back.
#[allow(clippy::too_many_arguments)]
pub fn first_collision(
    params: &StPlannerParams,
    trajectory: &PolyTrajectory,
    from_s: f64,
    people_horizon_s: f64,
    start_heading: DVec2,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
) -> Option<Collision> {
    first_collision_directed(
        params,
        trajectory,
        from_s,
        people_horizon_s,
        start_heading,
        people,
        field,
        false,
    )
}

/// [`first_collision`] for a trajectory driven forwards or (`reverse`) backwards: backwards,
/// the body's heading is the velocity's opposite.
#[allow(clippy::too_many_arguments)]
pub fn first_collision_directed(
    params: &StPlannerParams,
    trajectory: &PolyTrajectory,
    from_s: f64,
    people_horizon_s: f64,
    start_heading: DVec2,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
    reverse: bool,
) -> Option<Collision> {
    let fp = FootprintModel::new(params);
    let margin = Margins::of(params);
    let end = trajectory.duration_s();
    // Some(floor) while the body is leaving the margin it started in.
    let mut escaping: Option<f64> = None;
    let mut last: Option<(f64, DVec2, f64)> = None;
    for (k, (t, position, heading)) in
        body_samples(params, trajectory, from_s, end, start_heading, reverse, 0).enumerate()
    {
        let rel = t - from_s;
        let mut m = margin;
        if escaping.is_some() || k == 0 {
            let c = static_clearance_at(&fp, field, position, heading);
            if k == 0 && c < margin.static_m && c >= ESCAPE_MIN_CLEARANCE_M {
                escaping = Some(c - GRID_RIPPLE_M);
            } else if escaping.is_some() && c >= margin.static_m {
                escaping = None;
            }
            if let Some(floor) = escaping {
                m.static_m = floor;
            }
            last = Some((rel, position, c));
        }
        let hit = collision_at(
            &fp,
            m,
            position,
            heading,
            rel,
            rel <= people_horizon_s,
            people,
            field,
        );
        if hit.is_some() {
            return hit;
        }
    }
    match (escaping, last) {
        // Still inside the margin at the end: it never got out.
        (Some(_), Some((rel, position, c))) => Some(Collision {
            time_s: rel,
            clearance_m: c,
            with_person: None,
            position_m: position,
        }),
        _ => None,
    }
}

/// How far inside an obstacle (by the covering circles, which reach up to a few centimetres
/// beyond the body's sides) a body may start and still plan its way out, metres.
pub(super) const ESCAPE_MIN_CLEARANCE_M: f64 = -0.02;

/// The distance field is bilinear in the distances at 0.1 m cell centres, so along a path
/// parallel to a wall or past a corner the clearance it gives wavers by up to about 3 cm
/// (measured beside the scene-3 door jamb); "never closer than at the start" allows that.
pub(super) const GRID_RIPPLE_M: f64 = 0.03;

/// Static clearance of the covering circles with the body at `p` facing `heading`, metres.
pub(super) fn static_clearance_at(
    fp: &FootprintModel,
    field: &dyn DistanceField,
    p: DVec2,
    heading: DVec2,
) -> f64 {
    fp.circle_offsets_m
        .iter()
        .map(|&o| field.distance_and_gradient(p + o * heading).0 - fp.circle_radius_m)
        .fold(f64::INFINITY, f64::min)
}

/// The body along `trajectory` every `collision_check_dt_s` from `from_s` to `end`
/// (trajectory-relative), from the `first`-th sample on: `(t, position, heading)`. The
/// heading follows the velocity (its opposite when `reverse`), starting from
/// `start_heading` and held where the speed is too low to tell.
pub(super) fn body_samples<'a>(
    params: &'a StPlannerParams,
    trajectory: &'a PolyTrajectory,
    from_s: f64,
    end: f64,
    start_heading: DVec2,
    reverse: bool,
    first: usize,
) -> impl Iterator<Item = (f64, DVec2, DVec2)> + 'a {
    let dt = params.replan.collision_check_dt_s.max(1e-3);
    let mut heading = if start_heading.length() > 0.5 {
        start_heading.normalize()
    } else {
        DVec2::X
    };
    let steps = (((end - from_s) / dt).ceil().max(0.0) as usize).min(100_000);
    (first..=steps).map(move |k| {
        let t = (from_s + k as f64 * dt).min(end);
        let st = trajectory.eval_rel(t);
        let speed = st.velocity_mps.length();
        if speed >= params.heading_speed_eps_mps {
            heading = st.velocity_mps / speed;
            if reverse {
                heading = -heading;
            }
        }
        (t, st.position_m, heading)
    })
}

/// The clearances below which a sample collides.
#[derive(Clone, Copy, Debug)]
pub(super) struct Margins {
    pub(super) static_m: f64,
    pub(super) people_m: f64,
}

impl Margins {
    fn of(params: &StPlannerParams) -> Self {
        Self {
            static_m: params.replan.collision_margin_m,
            people_m: params.replan.people_collision_margin_m,
        }
    }
}

/// The footprint at `p` facing `heading` against the people (moved `rel` seconds, checked
/// only if `with_people`) and the static field: one sample of [`first_collision_directed`].
#[allow(clippy::too_many_arguments)]
pub(super) fn collision_at(
    fp: &FootprintModel,
    margin: Margins,
    p: DVec2,
    heading: DVec2,
    rel: f64,
    with_people: bool,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
) -> Option<Collision> {
    if with_people {
        for &(id, person) in people {
            let c = person.at(rel);
            let (d, _, _) = fp.person_distance(p, heading, c, person.radius_m);
            if d < margin.people_m {
                return Some(Collision {
                    time_s: rel,
                    clearance_m: d,
                    with_person: Some(id),
                    position_m: p,
                });
            }
        }
    }
    for &o in &fp.circle_offsets_m {
        let (dist, _) = field.distance_and_gradient(p + o * heading);
        let d = dist - fp.circle_radius_m;
        if d < margin.static_m || dist.is_nan() {
            return Some(Collision {
                time_s: rel,
                clearance_m: d,
                with_person: None,
                position_m: p,
            });
        }
    }
    None
}

/// Where every candidate plan from `head` fails [`first_collision`] at its first sample: the
/// start pose itself (the heading that check gives the start) is in collision.
pub(super) fn start_collision(
    params: &StPlannerParams,
    head: &BoundaryState,
    start_heading: DVec2,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
) -> Option<Collision> {
    let speed = head.velocity_mps.length();
    let heading = if speed >= params.heading_speed_eps_mps {
        head.velocity_mps / speed
    } else if start_heading.length() > 0.5 {
        start_heading.normalize()
    } else {
        DVec2::X
    };
    // Inside the static margin but not deeper than the escape floor, a plan may still lead out
    // (see [`first_collision_directed`]); only deeper is every plan doomed.
    let mut margins = Margins::of(params);
    margins.static_m = margins.static_m.min(ESCAPE_MIN_CLEARANCE_M);
    collision_at(
        &FootprintModel::new(params),
        margins,
        head.position_m,
        heading,
        0.0,
        params.replan.collision_horizon_s >= 0.0,
        people,
        field,
    )
}

/// Whether the plan in force collides from its time `rel` on: a forward plan by
/// [`first_collision_directed`]; a back-out arc against the people by
/// [`reverse_clear_of_people`] (its static side was checked when it was made).
pub(super) fn plan_collides(
    params: &StPlannerParams,
    plan: &Plan,
    rel: f64,
    robot_heading: DVec2,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
) -> bool {
    if plan.reverse {
        let fp = FootprintModel::new(params);
        return !reverse_clear_of_people(params, &fp, &plan.trajectory, rel, robot_heading, people);
    }
    first_collision_directed(
        params,
        &plan.trajectory,
        rel,
        params.replan.collision_horizon_s,
        robot_heading,
        people,
        plan_field(plan, field),
        false,
    )
    .is_some()
}

/// The static field a plan is re-checked against: a back-out arc was checked against it when
/// made (it may start inside the covering circles' margin, see [`backs_out_clear`], which the
/// plain check would flag every cycle), so only people are re-checked; the tracker's safety
/// stop watches the rear scan while it reverses.
pub(super) fn plan_field<'a>(plan: &Plan, field: &'a dyn DistanceField) -> &'a dyn DistanceField {
    if plan.reverse { &NoObstacles } else { field }
}

/// A field without obstacles: the people-only part of a collision check.
pub(super) struct NoObstacles;

impl DistanceField for NoObstacles {
    fn distance_and_gradient(&self, _: DVec2) -> (f64, DVec2) {
        (f64::INFINITY, DVec2::ZERO)
    }
}

/// The first time the trajectory's direction of travel flips by more than 90 degrees between
/// samples 0.05 s apart (ignoring speeds below 5 cm/s, where stopping wobbles), if any.
pub fn first_reversal(trajectory: &PolyTrajectory, params: &StPlannerParams) -> Option<f64> {
    let dt = params.replan.collision_check_dt_s.max(1e-3);
    let end = trajectory.duration_s();
    let steps = ((end / dt).ceil().max(0.0) as usize).min(100_000);
    let mut last: Option<DVec2> = None;
    for k in 0..=steps {
        let t = (k as f64 * dt).min(end);
        let v = trajectory.eval_rel(t).velocity_mps;
        if v.length() < 0.05 {
            continue;
        }
        if let Some(prev) = last
            && prev.dot(v) < 0.0
        {
            return Some(t);
        }
        last = Some(v);
    }
    None
}
