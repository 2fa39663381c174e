//! The objective of paper eq. 6 over MINCO trajectories, with its exact gradient.
//!
//! `J = J_u + W_T T + W_f J_f + W_yawrate J_yawrate + W_s J_s + W_h J_h`, where each
//! `W_k = w_k * scale_k` (weights from the policy, base scales from params). The penalties are
//! time integrals of the smoothed L1 relaxation (see [`crate::smooth::smoothed_l1`]) sampled
//! at `samples_per_piece + 1` points per piece with trapezoidal weights:
//! - `J_f`: `L1(|v|^2 - v_th^2) + L1(|a|^2 - a_th^2) + L1(kappa^2 - kappa_max^2)`, where the
//!   curvature `kappa = cross(v, a) / (|v|^2 + eps^2)^(3/2)` is the flat output's, against the
//!   car's `tan(max_steer) / wheelbase`;
//! - `J_yawrate`: `L1(yaw_rate^2 - yaw_rate_th^2)`, `yaw_rate = cross(v, a) / (|v|^2 + eps^2)`
//!   (the regularised flat-output yaw rate, well defined at standstill);
//! - `J_s`: `mean_k P(D(c_k) - r)` over circles of radius `r` covering the footprint, centred
//!   at `c_k = p + o_k h` along the heading `h = v / |v|`, with the clearance penalty
//!   `P(d) = L1(d_th - d) + k_coll L1(d_hard - d)` (the paper's term plus a steeper part near
//!   overlap);
//! - `J_h`: `sum_people P(d)`, with `d` the exact signed distance between the footprint
//!   rectangle (at `p`, heading `h`) and the person's disc moved at constant velocity. The
//!   disc is the exact shape `swan_common::Person` describes (its radius); the gradient is the
//!   exact one outside the rectangle and a subgradient on the rectangle's medial axis inside.
//!   People farther than the threshold plus both bounding radii are skipped per sample.
//!
//! The decision vector is `[q_1.x, q_1.y, ..., q_{n-1}.x, q_{n-1}.y, tau_1, ..., tau_n]`:
//! intermediate waypoints and virtual times, `T_i = T_min + f(tau_i)`
//! ([`crate::smooth::virtual_to_duration`]).

use crate::minco::{BoundaryState, Minco, MincoError, basis};
use crate::params::StPlannerParams;
use crate::smooth::{duration_to_virtual, smoothed_l1, virtual_to_duration};
use glam::DVec2;
use swan_common::{DistanceField, PlannerWeights, PolyPiece};

/// Which terms an evaluation includes (all for planning; one at a time for gradient checks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TermMask {
    pub jerk: bool,
    pub time: bool,
    pub feasibility: bool,
    pub yaw_rate: bool,
    pub static_obstacle: bool,
    pub dynamic_obstacle: bool,
}

impl TermMask {
    pub const ALL: TermMask = TermMask {
        jerk: true,
        time: true,
        feasibility: true,
        yaw_rate: true,
        static_obstacle: true,
        dynamic_obstacle: true,
    };
    pub const NONE: TermMask = TermMask {
        jerk: false,
        time: false,
        feasibility: false,
        yaw_rate: false,
        static_obstacle: false,
        dynamic_obstacle: false,
    };
}

impl Default for TermMask {
    fn default() -> Self {
        Self::ALL
    }
}

/// Unweighted, unscaled values of each term at the last evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CostTerms {
    /// `J_u`, jerk energy, m^2/s^5.
    pub jerk: f64,
    /// `T`, total duration, seconds.
    pub time_s: f64,
    /// `J_f`.
    pub feasibility: f64,
    /// `J_yawrate`.
    pub yaw_rate: f64,
    /// `J_s`.
    pub static_obstacle: f64,
    /// `J_h`.
    pub dynamic_obstacle: f64,
}

impl CostTerms {
    pub fn is_finite(&self) -> bool {
        [
            self.jerk,
            self.time_s,
            self.feasibility,
            self.yaw_rate,
            self.static_obstacle,
            self.dynamic_obstacle,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// A pedestrian disc moving at constant velocity, in plan time (t = 0 at the plan's start).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingDisc {
    pub position_m: DVec2,
    pub velocity_mps: DVec2,
    pub radius_m: f64,
}

impl MovingDisc {
    #[inline]
    pub fn at(&self, t_s: f64) -> DVec2 {
        self.position_m + self.velocity_mps * t_s
    }
}

/// Footprint geometry precomputed for the cost and the collision check.
#[derive(Clone, Debug, PartialEq)]
pub struct FootprintModel {
    /// Rectangle centre along the heading from the flat output, metres.
    pub centre_offset_m: f64,
    /// Half length and half width, metres.
    pub half_extent_m: DVec2,
    /// Radius of the circle around the rectangle centre that holds it, metres.
    pub bounding_radius_m: f64,
    /// Offsets of the covering circles along the heading, metres.
    pub circle_offsets_m: Vec<f64>,
    /// Radius of the covering circles, metres.
    pub circle_radius_m: f64,
    /// Pedestrian polygon (empty: exact disc): vertex directions scaled so that a person of
    /// radius `r` is the polygon circumscribing the disc, with vertices at `c + r * v_k`.
    pub polygon_vertices: Vec<DVec2>,
    /// Outward unit edge normals of that polygon (its apothem is `r`).
    pub polygon_normals: Vec<DVec2>,
    /// Circumradius over radius of a person's shape (1 for the disc).
    pub person_reach_factor: f64,
}

impl FootprintModel {
    pub fn new(params: &StPlannerParams) -> Self {
        let f = &params.footprint;
        let len = f.length_m();
        let n = if params.static_circles > 0 {
            params.static_circles as usize
        } else {
            // 1.5 circles per width keeps the cover within ~5 cm of the rectangle's sides.
            ((1.5 * len / f.width_m).ceil() as usize).clamp(1, 16)
        };
        let step = len / n as f64;
        let half = DVec2::new(0.5 * len, 0.5 * f.width_m);
        let sides = params.pedestrian_polygon_sides.clamp(0, 64) as usize;
        let (polygon_vertices, polygon_normals, person_reach_factor) = if sides >= 3 {
            let half_angle = std::f64::consts::PI / sides as f64;
            let scale = 1.0 / half_angle.cos();
            (
                (0..sides)
                    .map(|k| DVec2::from_angle(2.0 * half_angle * k as f64) * scale)
                    .collect(),
                (0..sides)
                    .map(|k| DVec2::from_angle(2.0 * half_angle * k as f64 + half_angle))
                    .collect(),
                scale,
            )
        } else {
            (Vec::new(), Vec::new(), 1.0)
        };
        Self {
            centre_offset_m: 0.5 * (f.front_m - f.rear_m),
            half_extent_m: half,
            bounding_radius_m: half.length(),
            circle_offsets_m: (0..n)
                .map(|k| -f.rear_m + (k as f64 + 0.5) * step)
                .collect(),
            circle_radius_m: (0.25 * step * step + half.y * half.y).sqrt(),
            polygon_vertices,
            polygon_normals,
            person_reach_factor,
        }
    }

    /// Signed distance between the rectangle at `(p, h)` and a person of radius `radius` at
    /// `centre` (a disc, or the polygon of `pedestrian_polygon_sides`), with the gradients with
    /// respect to the person's centre and the heading vector (for `p`: minus the first).
    ///
    /// The polygon distance is the exact separating-axis value: the largest gap over the
    /// rectangle's and the polygon's face normals. It is the true signed distance when the
    /// shapes overlap and a lower bound (conservative) when the closest features are two
    /// vertices; its gradient is that of the maximising axis (a subgradient at ties).
    #[inline]
    pub fn person_distance(
        &self,
        p: DVec2,
        h: DVec2,
        centre: DVec2,
        radius: f64,
    ) -> (f64, DVec2, DVec2) {
        if self.polygon_vertices.is_empty() {
            return self.disc_distance(p, h, centre, radius);
        }
        let w = centre - p;
        let n = DVec2::new(-h.y, h.x);
        let (a, b) = (self.half_extent_m.x, self.half_extent_m.y);
        let cx = self.centre_offset_m;
        let mut best = (f64::NEG_INFINITY, DVec2::ZERO, DVec2::ZERO);
        for (along_heading, sigma) in [(true, 1.0), (true, -1.0), (false, 1.0), (false, -1.0)] {
            let u = if along_heading { sigma * h } else { sigma * n };
            // The polygon's vertex reaching furthest back toward the rectangle face.
            let mut support = f64::NEG_INFINITY;
            let mut vk = DVec2::ZERO;
            for &v in &self.polygon_vertices {
                let val = -u.dot(v);
                if val > support {
                    support = val;
                    vk = v;
                }
            }
            let (gap, g_h) = if along_heading {
                (
                    sigma * (h.dot(w) - cx) - a - radius * support,
                    sigma * w + radius * sigma * vk,
                )
            } else {
                (
                    sigma * n.dot(w) - b - radius * support,
                    sigma * DVec2::new(w.y, -w.x) + radius * sigma * DVec2::new(vk.y, -vk.x),
                )
            };
            if gap > best.0 {
                best = (gap, u, g_h);
            }
        }
        for &u in &self.polygon_normals {
            let (uh, un) = (u.dot(h), u.dot(n));
            let gap = -u.dot(w) + cx * uh - a * uh.abs() - b * un.abs() - radius;
            if gap > best.0 {
                let g_h = cx * u - a * uh.signum() * u - b * un.signum() * DVec2::new(u.y, -u.x);
                best = (gap, -u, g_h);
            }
        }
        best
    }

    /// Signed distance between the rectangle at `(p, h)` and a disc, with the gradients with
    /// respect to the disc centre and to the heading vector (the one for `p` is minus the first).
    #[inline]
    pub fn disc_distance(
        &self,
        p: DVec2,
        h: DVec2,
        centre: DVec2,
        radius: f64,
    ) -> (f64, DVec2, DVec2) {
        let w = centre - p;
        let perp = DVec2::new(-h.y, h.x);
        let q = DVec2::new(h.dot(w) - self.centre_offset_m, perp.dot(w));
        let (sd, gq) = crate::fields::box_signed_distance(q, DVec2::ZERO, self.half_extent_m);
        let g_centre = gq.x * h + gq.y * perp;
        let g_h = gq.x * w + gq.y * DVec2::new(w.y, -w.x);
        (sd - radius, g_centre, g_h)
    }
}

/// The clearance penalty `L1(d_th - d) + k L1(d_hard - d)` as a function of `x = d_th - d`,
/// with its derivative with respect to `x`. The second part makes (near) overlap much dearer
/// than a small clearance: with the paper's linear penalty alone, driving straight through a
/// person quickly (little time in overlap) can cost less than a detour past a wall. Optima of
/// such exact penalties sit on the kink, so it starts at a small positive clearance `d_hard`.
#[inline]
fn clearance_penalty(x: f64, d: f64, eps: f64, k: f64, hard: f64) -> (f64, f64) {
    let (l, dl) = smoothed_l1(x, eps);
    if d < hard && k > 0.0 {
        let (lc, dlc) = smoothed_l1(hard - d, eps);
        (l + k * lc, dl + k * dlc)
    } else {
        (l, dl)
    }
}

/// The objective for one planning problem, reusable across evaluations without allocating.
pub struct Problem<'a> {
    params: &'a StPlannerParams,
    /// `w_k * scale_k` in the order time, feasibility, yaw rate, static, dynamic.
    w_time: f64,
    w_feas: f64,
    w_yaw: f64,
    w_static: f64,
    w_dynamic: f64,
    pub mask: TermMask,
    head: BoundaryState,
    tail: BoundaryState,
    start_heading: DVec2,
    pieces: usize,
    people: &'a [MovingDisc],
    field: &'a dyn DistanceField,
    footprint: FootprintModel,
    kappa_max: f64,
    minco: Minco,
    waypoints: Vec<DVec2>,
    durations: Vec<f64>,
    dt_dtau: Vec<f64>,
    gc: Vec<DVec2>,
    gt: Vec<f64>,
    gq: Vec<DVec2>,
    sample_gt: Vec<f64>,
    near: Vec<usize>,
    terms: CostTerms,
}

impl std::fmt::Debug for Problem<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Problem")
            .field("pieces", &self.pieces)
            .field("people", &self.people.len())
            .field("head", &self.head)
            .field("tail", &self.tail)
            .finish_non_exhaustive()
    }
}

impl<'a> Problem<'a> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        params: &'a StPlannerParams,
        weights: &PlannerWeights,
        head: BoundaryState,
        tail: BoundaryState,
        start_heading: DVec2,
        pieces: usize,
        people: &'a [MovingDisc],
        field: &'a dyn DistanceField,
    ) -> Self {
        let s = &params.scales;
        let pieces = pieces.max(1);
        Self {
            params,
            w_time: weights.w_time * s.time_per_s,
            w_feas: weights.w_feasibility * s.feasibility,
            w_yaw: weights.w_yaw_rate * s.yaw_rate,
            w_static: weights.w_static * s.static_obstacle,
            w_dynamic: weights.w_dynamic * s.dynamic_obstacle,
            mask: TermMask::ALL,
            head,
            tail,
            start_heading: if start_heading.is_finite() && start_heading.length() > 0.5 {
                start_heading.normalize()
            } else {
                DVec2::X
            },
            pieces,
            people,
            field,
            footprint: FootprintModel::new(params),
            kappa_max: params.max_curvature_per_m(),
            minco: Minco::new(),
            waypoints: vec![DVec2::ZERO; pieces - 1],
            durations: vec![1.0; pieces],
            dt_dtau: vec![1.0; pieces],
            gc: vec![DVec2::ZERO; 6 * pieces],
            gt: vec![0.0; pieces],
            gq: vec![DVec2::ZERO; pieces - 1],
            sample_gt: vec![0.0; pieces],
            near: Vec::with_capacity(people.len()),
            terms: CostTerms::default(),
        }
    }

    pub fn pieces(&self) -> usize {
        self.pieces
    }

    /// Length of the decision vector.
    pub fn dim(&self) -> usize {
        3 * self.pieces - 2
    }

    /// Values of the terms at the last evaluation.
    pub fn terms(&self) -> CostTerms {
        self.terms
    }

    /// The decision vector for given waypoints and durations (durations below the minimum are
    /// raised just above it).
    pub fn pack(&self, waypoints: &[DVec2], durations: &[f64]) -> Vec<f64> {
        let tmin = self.params.min_piece_duration_s;
        let mut x = Vec::with_capacity(self.dim());
        for q in waypoints.iter().take(self.pieces - 1) {
            x.push(q.x);
            x.push(q.y);
        }
        for &t in durations.iter().take(self.pieces) {
            let extra = (t - tmin).max(1e-3 * tmin.max(1e-3));
            x.push(duration_to_virtual(extra));
        }
        x
    }

    fn unpack(&mut self, x: &[f64]) {
        let n = self.pieces;
        for i in 0..n - 1 {
            self.waypoints[i] = DVec2::new(x[2 * i], x[2 * i + 1]);
        }
        let tmin = self.params.min_piece_duration_s;
        for i in 0..n {
            let (t, d) = virtual_to_duration(x[2 * (n - 1) + i]);
            self.durations[i] = tmin + t;
            self.dt_dtau[i] = d;
        }
    }

    /// Waypoints and durations of `x`.
    pub fn decode(&mut self, x: &[f64]) -> (Vec<DVec2>, Vec<f64>) {
        self.unpack(x);
        (self.waypoints.clone(), self.durations.clone())
    }

    /// The trajectory pieces of `x`.
    pub fn pieces_of(&mut self, x: &[f64]) -> Result<Vec<PolyPiece>, MincoError> {
        self.unpack(x);
        self.minco
            .set(&self.head, &self.tail, &self.waypoints, &self.durations)?;
        Ok(self.minco.to_pieces())
    }

    /// The objective at `x` and its gradient in `grad`. Returns `+inf` (and a zero gradient)
    /// where the trajectory is undefined, which the line search treats as "too far".
    pub fn evaluate(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        let n = self.pieces;
        grad.iter_mut().for_each(|g| *g = 0.0);
        self.terms = CostTerms::default();
        if x.len() != self.dim() || grad.len() != self.dim() || x.iter().any(|v| !v.is_finite()) {
            return f64::INFINITY;
        }
        self.unpack(x);
        if self
            .minco
            .set(&self.head, &self.tail, &self.waypoints, &self.durations)
            .is_err()
        {
            return f64::INFINITY;
        }
        self.gc.iter_mut().for_each(|g| *g = DVec2::ZERO);
        self.gt.iter_mut().for_each(|g| *g = 0.0);
        let mut cost = 0.0;

        self.terms.jerk = self.minco.jerk_energy();
        if self.mask.jerk {
            cost += self.terms.jerk;
            self.minco
                .add_jerk_energy_grad(1.0, &mut self.gc, &mut self.gt);
        }
        self.terms.time_s = self.durations.iter().sum();
        if self.mask.time {
            cost += self.w_time * self.terms.time_s;
            self.gt.iter_mut().for_each(|g| *g += self.w_time);
        }

        cost += self.sample_penalties();

        self.minco
            .propagate_grad(&self.gc, &mut self.gt, &mut self.gq);
        for i in 0..n - 1 {
            grad[2 * i] = self.gq[i].x;
            grad[2 * i + 1] = self.gq[i].y;
        }
        for i in 0..n {
            grad[2 * (n - 1) + i] = self.gt[i] * self.dt_dtau[i];
        }
        if !cost.is_finite() || grad.iter().any(|g| !g.is_finite()) {
            grad.iter_mut().for_each(|g| *g = 0.0);
            return f64::INFINITY;
        }
        cost
    }

    /// Adds the sampled penalties' partial gradients to `gc`/`gt`; returns their weighted sum.
    fn sample_penalties(&mut self) -> f64 {
        let p = self.params;
        let m = self.mask;
        let k_samples = p.samples_per_piece.max(2) as usize;
        let eps = p.smooth_l1_eps;
        let v_th2 = p.v_th_mps * p.v_th_mps;
        let a_th2 = p.a_th_mps2 * p.a_th_mps2;
        let psi_th2 = p.yaw_rate_th_radps * p.yaw_rate_th_radps;
        let kappa_th2 = self.kappa_max * self.kappa_max;
        let reg2 = p.yaw_rate_speed_eps_mps * p.yaw_rate_speed_eps_mps;
        let h_eps = p.heading_speed_eps_mps;
        let fp = &self.footprint;
        let reach = fp.bounding_radius_m + p.d_dynamic_th_m;
        let need_heading = m.static_obstacle || m.dynamic_obstacle;
        let inv_circles = 1.0 / fp.circle_offsets_m.len().max(1) as f64;
        let k_coll = p.collision_penalty_factor;
        let hard = p.hard_clearance_m;

        let mut total = 0.0;
        let mut near = std::mem::take(&mut self.near);
        let mut heading = self.start_heading;
        let mut t_start = 0.0;
        let inv_k = 1.0 / k_samples as f64;
        for i in 0..self.pieces {
            let dur = self.durations[i];
            let c = self.minco.piece_coeffs(i);
            let c: [DVec2; 6] = [c[0], c[1], c[2], c[3], c[4], c[5]];
            let mut gt_piece = 0.0;
            let mut gt_moving = 0.0;
            // People who can come within reach of any of this piece's samples: the samples'
            // bounding box, grown by the reach, against each person's path over the piece.
            near.clear();
            if m.dynamic_obstacle && !self.people.is_empty() {
                let mut lo = DVec2::splat(f64::INFINITY);
                let mut hi = DVec2::splat(f64::NEG_INFINITY);
                for j in 0..=k_samples {
                    let t = j as f64 * inv_k * dur;
                    let mut pos = c[5];
                    for k in (0..5).rev() {
                        pos = pos * t + c[k];
                    }
                    lo = lo.min(pos);
                    hi = hi.max(pos);
                }
                let grow = reach + fp.centre_offset_m.abs();
                for (idx, person) in self.people.iter().enumerate() {
                    let a = person.at(t_start);
                    let b = person.at(t_start + dur);
                    let g = grow + person.radius_m * fp.person_reach_factor;
                    if a.min(b).cmple(hi + g).all() && a.max(b).cmpge(lo - g).all() {
                        near.push(idx);
                    }
                }
            }
            for j in 0..=k_samples {
                let frac = j as f64 * inv_k;
                let t = frac * dur;
                let trap = if j == 0 || j == k_samples { 0.5 } else { 1.0 };
                let omega = trap * dur * inv_k;
                let b = basis(t);
                let mut pos = DVec2::ZERO;
                let mut vel = DVec2::ZERO;
                let mut acc = DVec2::ZERO;
                let mut jerk = DVec2::ZERO;
                for k in 0..6 {
                    pos += b[0][k] * c[k];
                    vel += b[1][k] * c[k];
                    acc += b[2][k] * c[k];
                    jerk += b[3][k] * c[k];
                }
                let mut pen = 0.0;
                let mut gp = DVec2::ZERO;
                let mut gv = DVec2::ZERO;
                let mut ga = DVec2::ZERO;
                let mut g_tabs = 0.0;

                let v2 = vel.length_squared();
                let cross = vel.x * acc.y - vel.y * acc.x;
                let d_cross_dv = DVec2::new(acc.y, -acc.x);
                let d_cross_da = DVec2::new(-vel.y, vel.x);
                let den = v2 + reg2;
                if m.feasibility {
                    let (lv, dlv) = smoothed_l1(v2 - v_th2, eps);
                    let (la, dla) = smoothed_l1(acc.length_squared() - a_th2, eps);
                    let den32 = den * den.sqrt();
                    let kappa = cross / den32;
                    let (lk, dlk) = smoothed_l1(kappa * kappa - kappa_th2, eps);
                    let raw = lv + la + lk;
                    self.terms.feasibility += omega * raw;
                    pen += self.w_feas * raw;
                    gv += self.w_feas * 2.0 * dlv * vel;
                    ga += self.w_feas * 2.0 * dla * acc;
                    if dlk != 0.0 {
                        let dk_dv = d_cross_dv / den32 - 3.0 * cross * vel / (den32 * den);
                        let dk_da = d_cross_da / den32;
                        let s = self.w_feas * dlk * 2.0 * kappa;
                        gv += s * dk_dv;
                        ga += s * dk_da;
                    }
                }
                if m.yaw_rate {
                    let psi = cross / den;
                    let (l, dl) = smoothed_l1(psi * psi - psi_th2, eps);
                    self.terms.yaw_rate += omega * l;
                    pen += self.w_yaw * l;
                    if dl != 0.0 {
                        let s = self.w_yaw * dl * 2.0 * psi;
                        gv += s * (d_cross_dv / den - 2.0 * cross * vel / (den * den));
                        ga += s * d_cross_da / den;
                    }
                }
                if need_heading {
                    let speed = v2.sqrt();
                    let live = speed >= h_eps;
                    if live {
                        heading = vel / speed;
                    }
                    let h = heading;
                    let mut gh = DVec2::ZERO;
                    if m.static_obstacle {
                        let mut raw = 0.0;
                        for &o in &fp.circle_offsets_m {
                            let cpos = pos + o * h;
                            let (dist, g) = self.field.distance_and_gradient(cpos);
                            let d = dist - fp.circle_radius_m;
                            let x = p.d_static_th_m - d;
                            if x > 0.0 && dist.is_finite() && g.is_finite() {
                                let (l, dl) = clearance_penalty(x, d, eps, k_coll, hard);
                                raw += l * inv_circles;
                                let gcirc = -self.w_static * dl * inv_circles * g;
                                gp += gcirc;
                                gh += o * gcirc;
                            }
                        }
                        self.terms.static_obstacle += omega * raw;
                        pen += self.w_static * raw;
                    }
                    if m.dynamic_obstacle {
                        let t_abs = t_start + t;
                        let centre = pos + fp.centre_offset_m * h;
                        let mut raw = 0.0;
                        for &idx in &near {
                            let person = &self.people[idx];
                            let cp = person.at(t_abs);
                            let lim = reach + person.radius_m * fp.person_reach_factor;
                            if (cp - centre).length_squared() >= lim * lim {
                                continue;
                            }
                            let (d, g_centre, g_h) =
                                fp.person_distance(pos, h, cp, person.radius_m);
                            let x = p.d_dynamic_th_m - d;
                            if x > 0.0 {
                                let (l, dl) = clearance_penalty(x, d, eps, k_coll, hard);
                                raw += l;
                                let s = -self.w_dynamic * dl;
                                gp -= s * g_centre;
                                gh += s * g_h;
                                g_tabs += s * g_centre.dot(person.velocity_mps);
                            }
                        }
                        self.terms.dynamic_obstacle += omega * raw;
                        pen += self.w_dynamic * raw;
                    }
                    if live && gh != DVec2::ZERO {
                        let speed = v2.sqrt();
                        gv += (gh - heading * heading.dot(gh)) / speed;
                    }
                }

                if pen == 0.0 && gp == DVec2::ZERO && gv == DVec2::ZERO && ga == DVec2::ZERO {
                    continue;
                }
                total += omega * pen;
                let gci = &mut self.gc[6 * i..6 * i + 6];
                for k in 0..6 {
                    gci[k] += omega * (b[0][k] * gp + b[1][k] * gv + b[2][k] * ga);
                }
                gt_piece += trap * inv_k * pen
                    + omega * frac * (gp.dot(vel) + gv.dot(acc) + ga.dot(jerk) + g_tabs);
                gt_moving += omega * g_tabs;
            }
            self.gt[i] += gt_piece;
            self.sample_gt[i] = gt_moving;
            t_start += dur;
        }
        self.near = near;
        // People move with absolute time, so every earlier piece's duration shifts later samples.
        let mut later = 0.0;
        for i in (0..self.pieces).rev() {
            self.gt[i] += later;
            later += self.sample_gt[i];
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fields::ShapeField;
    use proptest::prelude::*;

    struct Scene {
        params: StPlannerParams,
        people: Vec<MovingDisc>,
        field: ShapeField,
        head: BoundaryState,
        tail: BoundaryState,
        waypoints: Vec<DVec2>,
        durations: Vec<f64>,
    }

    /// A curved trajectory that passes near a box, a disc and two walking people, with speeds,
    /// accelerations and turn rates above their thresholds somewhere, so every term is active.
    fn scene(seed: f64) -> Scene {
        let params = StPlannerParams::default();
        let head = BoundaryState {
            position_m: DVec2::ZERO,
            velocity_mps: DVec2::new(0.8, 0.1),
            acceleration_mps2: DVec2::new(0.2, 0.4),
        };
        let tail = BoundaryState {
            position_m: DVec2::new(8.0, 1.5),
            velocity_mps: DVec2::new(0.2, 0.05),
            acceleration_mps2: DVec2::ZERO,
        };
        let waypoints = vec![
            DVec2::new(2.0, 0.6 + 0.2 * seed.sin()),
            DVec2::new(4.0, -0.4 + 0.3 * seed.cos()),
            DVec2::new(6.0, 1.2),
        ];
        let durations = vec![1.3 + 0.2 * seed.sin(), 1.0, 1.6, 1.2];
        let people = vec![
            MovingDisc {
                position_m: DVec2::new(5.0, 1.5),
                velocity_mps: DVec2::new(-0.8, -0.3),
                radius_m: 0.3,
            },
            MovingDisc {
                position_m: DVec2::new(2.0, -1.2),
                velocity_mps: DVec2::new(0.5, 0.4 + 0.1 * seed),
                radius_m: 0.25,
            },
            MovingDisc {
                position_m: DVec2::new(40.0, 0.0),
                velocity_mps: DVec2::ZERO,
                radius_m: 0.3,
            },
        ];
        let field = ShapeField::open()
            .with_box(DVec2::new(3.0, 1.3), DVec2::new(4.0, 2.5))
            .with_disc(DVec2::new(6.5, -0.6), 0.4);
        Scene {
            params,
            people,
            field,
            head,
            tail,
            waypoints,
            durations,
        }
    }

    fn check_gradient(mask: TermMask, weights: PlannerWeights, seed: f64, expect_active: bool) {
        check_gradient_in(scene(seed), mask, weights, expect_active);
    }

    fn check_gradient_in(s: Scene, mask: TermMask, weights: PlannerWeights, expect_active: bool) {
        let mut pb = Problem::new(
            &s.params,
            &weights,
            s.head,
            s.tail,
            DVec2::new(1.0, 0.1),
            4,
            &s.people,
            &s.field,
        );
        pb.mask = mask;
        let x = pb.pack(&s.waypoints, &s.durations);
        let mut g = vec![0.0; x.len()];
        let f0 = pb.evaluate(&x, &mut g);
        assert!(f0.is_finite());
        if expect_active {
            assert!(
                f0 > 1e-6,
                "term inactive in the test scene: {f0} {:?}",
                pb.terms()
            );
        }
        let mut gtmp = vec![0.0; x.len()];
        for i in 0..x.len() {
            let h = 1e-6 * (1.0 + x[i].abs());
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[i] += h;
            xm[i] -= h;
            let fd = (pb.evaluate(&xp, &mut gtmp) - pb.evaluate(&xm, &mut gtmp)) / (2.0 * h);
            let tol = 1e-4 * (1.0 + fd.abs().max(g[i].abs()));
            assert!(
                (fd - g[i]).abs() < tol,
                "mask {mask:?} var {i}: finite difference {fd}, analytic {}",
                g[i]
            );
        }
    }

    fn only(f: impl Fn(&mut TermMask)) -> TermMask {
        let mut m = TermMask::NONE;
        f(&mut m);
        m
    }

    #[test]
    fn gradient_jerk() {
        check_gradient(
            only(|m| m.jerk = true),
            PlannerWeights::default(),
            0.3,
            true,
        );
    }

    #[test]
    fn gradient_time() {
        check_gradient(
            only(|m| m.time = true),
            PlannerWeights::default(),
            0.3,
            true,
        );
    }

    #[test]
    fn gradient_feasibility() {
        check_gradient(
            only(|m| m.feasibility = true),
            PlannerWeights::default(),
            0.3,
            true,
        );
    }

    #[test]
    fn gradient_yaw_rate() {
        check_gradient(
            only(|m| m.yaw_rate = true),
            PlannerWeights::default(),
            0.3,
            true,
        );
    }

    #[test]
    fn gradient_static() {
        check_gradient(
            only(|m| m.static_obstacle = true),
            PlannerWeights::default(),
            0.3,
            true,
        );
    }

    #[test]
    fn gradient_dynamic() {
        check_gradient(
            only(|m| m.dynamic_obstacle = true),
            PlannerWeights::default(),
            0.3,
            true,
        );
    }

    #[test]
    fn gradient_whole_objective() {
        check_gradient(
            TermMask::ALL,
            PlannerWeights::from_array([0.7, 1.3, 0.4, 1.8, 2.0]),
            1.1,
            true,
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        /// The whole objective's gradient matches central differences over perturbed scenes.
        #[test]
        fn gradient_whole_objective_random(seed in -2.0..2.0f64) {
            check_gradient(TermMask::ALL, PlannerWeights::default(), seed, true);
        }
    }

    /// Starting from the minimal start speed and ending at rest (where the heading freezes
    /// below `heading_speed_eps_mps`), the whole gradient still matches.
    #[test]
    fn gradient_whole_objective_from_and_to_rest() {
        let mut s = scene(0.4);
        s.head.velocity_mps = DVec2::new(s.params.min_start_speed_mps, 0.0);
        s.head.acceleration_mps2 = DVec2::ZERO;
        s.tail.velocity_mps = DVec2::ZERO;
        check_gradient_in(s, TermMask::ALL, PlannerWeights::default(), true);
    }

    /// `J_h` (with the per-piece people filter) equals a brute-force trapezoid quadrature over
    /// every person at every sample, for people scattered over the whole scene.
    #[test]
    fn dynamic_term_matches_brute_force() {
        let mut s = scene(0.2);
        for k in 0..40 {
            let a = k as f64 * 0.7;
            s.people.push(MovingDisc {
                position_m: DVec2::new(4.0 + 5.0 * a.cos(), 3.0 * (1.3 * a).sin()),
                velocity_mps: DVec2::new(0.8 * (2.1 * a).cos(), 0.8 * (0.7 * a).sin()),
                radius_m: 0.2 + 0.01 * k as f64,
            });
        }
        let w = PlannerWeights::default();
        let mut pb = Problem::new(
            &s.params,
            &w,
            s.head,
            s.tail,
            DVec2::X,
            4,
            &s.people,
            &s.field,
        );
        pb.mask = only(|m| m.dynamic_obstacle = true);
        let x = pb.pack(&s.waypoints, &s.durations);
        let mut g = vec![0.0; x.len()];
        pb.evaluate(&x, &mut g);
        let got = pb.terms().dynamic_obstacle;
        let pieces = pb.pieces_of(&x).expect("pieces");
        let fp = FootprintModel::new(&s.params);
        let k = s.params.samples_per_piece as usize;
        let mut want = 0.0;
        let mut t0 = 0.0;
        for piece in &pieces {
            for j in 0..=k {
                let t = piece.duration_s * j as f64 / k as f64;
                let st = piece.eval(t);
                let h = st.velocity_mps.normalize();
                let trap = if j == 0 || j == k { 0.5 } else { 1.0 };
                for person in &s.people {
                    let (d, _, _) =
                        fp.person_distance(st.position_m, h, person.at(t0 + t), person.radius_m);
                    let x = s.params.d_dynamic_th_m - d;
                    if x > 0.0 {
                        let (l, _) = clearance_penalty(
                            x,
                            d,
                            s.params.smooth_l1_eps,
                            s.params.collision_penalty_factor,
                            s.params.hard_clearance_m,
                        );
                        want += trap * piece.duration_s / k as f64 * l;
                    }
                }
            }
            t0 += piece.duration_s;
        }
        assert!(want > 0.1, "scene too easy: {want}");
        assert!(
            (got - want).abs() < 1e-9 * (1.0 + want),
            "filtered {got} vs brute force {want}"
        );
    }

    /// The steeper overlap part of the clearance penalty (d < hard_clearance_m): a person and a
    /// disc obstacle placed on the path, so both obstacle terms are deep in it.
    #[test]
    fn gradient_in_overlap() {
        let mut s = scene(0.5);
        s.people.push(MovingDisc {
            position_m: DVec2::new(4.5, 0.2),
            velocity_mps: DVec2::new(-0.7, 0.05),
            radius_m: 0.3,
        });
        s.field = s.field.clone().with_disc(DVec2::new(2.1, 0.5), 0.3);
        let pb_terms = {
            let w = PlannerWeights::default();
            let mut pb = Problem::new(
                &s.params,
                &w,
                s.head,
                s.tail,
                DVec2::X,
                4,
                &s.people,
                &s.field,
            );
            let x = pb.pack(&s.waypoints, &s.durations);
            let mut g = vec![0.0; x.len()];
            pb.evaluate(&x, &mut g);
            pb.terms()
        };
        // Overlap costs at least collision_penalty_factor times more than the plain term would.
        assert!(
            pb_terms.static_obstacle > 2.0 && pb_terms.dynamic_obstacle > 2.0,
            "{pb_terms:?}"
        );
        check_gradient_in(
            s,
            only(|m| m.dynamic_obstacle = true),
            PlannerWeights::default(),
            true,
        );
        let s = {
            let mut s = scene(0.5);
            s.field = s.field.clone().with_disc(DVec2::new(2.1, 0.5), 0.3);
            s
        };
        check_gradient_in(
            s,
            only(|m| m.static_obstacle = true),
            PlannerWeights::default(),
            true,
        );
    }

    /// With polygon pedestrians (octagons), `J_h`'s gradient matches too.
    #[test]
    fn gradient_dynamic_octagons() {
        let mut s = scene(0.8);
        s.params.pedestrian_polygon_sides = 8;
        check_gradient_in(
            s,
            only(|m| m.dynamic_obstacle = true),
            PlannerWeights::default(),
            true,
        );
    }

    proptest! {
        /// The polygon distance is bounded by the disc distance: the circumscribing n-gon lies
        /// between the disc and the disc grown by `r (1/cos(pi/n) - 1)`, and the SAT value
        /// never exceeds the true distance (for separated shapes it may undercut it: vertex to
        /// vertex, the face-normal gaps are shorter than the distance, which is conservative).
        #[test]
        fn polygon_distance_brackets_disc(
            x in -3.0..3.0f64, y in -3.0..3.0f64, yaw in -3.2..3.2f64, r in 0.1..0.5f64, n in 3i64..16,
        ) {
            let params = StPlannerParams { pedestrian_polygon_sides: n, ..Default::default() };
            let fp = FootprintModel::new(&params);
            let h = DVec2::from_angle(yaw);
            let c = DVec2::new(x, y);
            let (d_disc, _, _) = fp.disc_distance(DVec2::ZERO, h, c, r);
            let (d_poly, _, _) = fp.person_distance(DVec2::ZERO, h, c, r);
            prop_assert!(d_poly <= d_disc + 1e-9, "poly {d_poly} > disc {d_disc}");
            let grow = r * (fp.person_reach_factor - 1.0);
            // Overlapping shapes: SAT is the exact penetration, within the grown disc's.
            if d_disc < -0.05 {
                prop_assert!(d_poly >= d_disc - grow - 1e-9, "poly {d_poly}, disc {d_disc}");
            }
        }
    }

    /// The curvature part of `J_f` alone (speed and acceleration thresholds out of reach) on a
    /// tight turn: its gradient matches too.
    #[test]
    fn gradient_curvature_alone() {
        let mut s = scene(0.0);
        s.params.v_th_mps = 10.0;
        s.params.a_th_mps2 = 10.0;
        s.head.velocity_mps = DVec2::new(0.5, 0.0);
        s.tail = BoundaryState {
            position_m: DVec2::new(0.0, 1.6),
            velocity_mps: DVec2::new(-0.5, 0.0),
            acceleration_mps2: DVec2::ZERO,
        };
        s.waypoints = vec![
            DVec2::new(0.6, 0.2),
            DVec2::new(0.9, 0.8),
            DVec2::new(0.6, 1.4),
        ];
        s.durations = vec![1.1, 0.9, 1.0, 1.2];
        check_gradient_in(
            s,
            only(|m| m.feasibility = true),
            PlannerWeights::default(),
            true,
        );
    }

    #[test]
    fn curvature_is_penalised_in_feasibility() {
        // A tight turn at walking speed exceeds the steering limit only through curvature.
        let params = StPlannerParams {
            v_th_mps: 10.0,
            a_th_mps2: 10.0,
            ..Default::default()
        };
        let field = ShapeField::open();
        let head = BoundaryState {
            position_m: DVec2::ZERO,
            velocity_mps: DVec2::new(0.5, 0.0),
            acceleration_mps2: DVec2::ZERO,
        };
        let tail = BoundaryState {
            position_m: DVec2::new(0.0, 1.0),
            velocity_mps: DVec2::new(-0.5, 0.0),
            acceleration_mps2: DVec2::ZERO,
        };
        let mut pb = Problem::new(
            &params,
            &PlannerWeights::default(),
            head,
            tail,
            DVec2::X,
            2,
            &[],
            &field,
        );
        pb.mask = only(|m| m.feasibility = true);
        let x = pb.pack(&[DVec2::new(0.5, 0.5)], &[1.6, 1.6]);
        let mut g = vec![0.0; x.len()];
        let f = pb.evaluate(&x, &mut g);
        assert!(f > 0.0 && pb.terms().feasibility > 0.0, "{:?}", pb.terms());
    }

    #[test]
    fn malformed_decision_vector_is_infinite_not_panic() {
        let s = scene(0.0);
        let mut pb = Problem::new(
            &s.params,
            &PlannerWeights::default(),
            s.head,
            s.tail,
            DVec2::X,
            4,
            &s.people,
            &s.field,
        );
        let mut x = pb.pack(&s.waypoints, &s.durations);
        let mut g = vec![0.0; x.len()];
        x[0] = f64::NAN;
        assert_eq!(pb.evaluate(&x, &mut g), f64::INFINITY);
        assert!(g.iter().all(|v| *v == 0.0));
        let mut short = vec![0.0; 3];
        assert_eq!(pb.evaluate(&x[..3], &mut short), f64::INFINITY);
    }
}
