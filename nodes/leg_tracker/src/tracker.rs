//! People tracking: a constant-velocity Kalman filter per person, global nearest-neighbour
//! assignment (Hungarian) with Mahalanobis and Euclidean gates, confirmed births and timed
//! deaths.
//!
//! Measurement noise is isotropic and the process noise acts on each axis alone, so a track
//! whose covariance starts block-diagonal stays so: the filter runs as two independent
//! two-state (position, velocity) filters, exactly, at a quarter of the 4x4 cost.

use crate::hungarian;
use crate::params::TrackingParams;
use serde::Serialize;
use swan_common::{DVec2, Person, Time};

/// A person candidate from one scan: two paired legs or one lone leg.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PersonMeasurement {
    /// In odom, metres.
    pub position_m: DVec2,
    /// Standard deviation of `position_m` on each axis, metres.
    pub std_m: f64,
    /// Classifier confidence of the person, 0..1.
    pub probability: f64,
    /// Number of legs behind the measurement (1 or 2).
    pub legs: u8,
}

/// Position-velocity filter on one axis: state `(p, v)`, covariance `[[pp, pv], [pv, vv]]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
struct Axis {
    p: f64,
    v: f64,
    pp: f64,
    pv: f64,
    vv: f64,
}

impl Axis {
    fn predict(&mut self, dt: f64, q: f64) {
        self.p += self.v * dt;
        // P <- F P F^T + Q with F = [[1, dt], [0, 1]], Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]].
        let pp = self.pp + 2.0 * dt * self.pv + dt * dt * self.vv + q * dt * dt * dt / 3.0;
        let pv = self.pv + dt * self.vv + q * dt * dt / 2.0;
        let vv = self.vv + q * dt;
        self.pp = pp;
        self.pv = pv;
        self.vv = vv;
    }

    fn update(&mut self, z: f64, r: f64) {
        let s = self.pp + r;
        let (kp, kv) = (self.pp / s, self.pv / s);
        let nu = z - self.p;
        self.p += kp * nu;
        self.v += kv * nu;
        // Joseph-free form is fine here: the gain is optimal and s > r > 0.
        let (pp, pv, vv) = (self.pp, self.pv, self.vv);
        self.pp = (1.0 - kp) * pp;
        self.pv = (1.0 - kp) * pv;
        self.vv = vv - kv * pv;
    }
}

/// One tracked person.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Track {
    pub id: u64,
    x: Axis,
    y: Axis,
    /// Time the state refers to.
    pub time: Time,
    pub born: Time,
    pub last_update: Time,
    pub hits: u32,
    pub confirmed: bool,
    /// Smoothed measurement confidence, 0..1.
    score: f64,
    birth_position_m: DVec2,
    /// Largest distance from the birth position so far, metres: tells a person who walked
    /// and stopped from a static object that was never seen to move.
    pub travelled_m: f64,
}

impl Track {
    pub fn position_m(&self) -> DVec2 {
        DVec2::new(self.x.p, self.y.p)
    }
    pub fn velocity_mps(&self) -> DVec2 {
        DVec2::new(self.x.v, self.y.v)
    }
    /// Position standard deviation (the larger axis), metres.
    pub fn position_std_m(&self) -> f64 {
        self.x.pp.max(self.y.pp).max(0.0).sqrt()
    }
    /// Age since birth at `t`, seconds.
    pub fn age_s(&self, t: Time) -> f64 {
        t.secs_since(self.born)
    }
    /// Reliability at `t`: smoothed confidence, fading while the track coasts.
    pub fn reliability(&self, p: &TrackingParams, t: Time) -> f64 {
        let coast = t.secs_since(self.last_update).max(0.0);
        (self.score * (1.0 - coast / p.track_timeout_s)).clamp(0.0, 1.0)
    }

    fn predict(&mut self, p: &TrackingParams, t: Time) {
        let dt = t.secs_since(self.time);
        if dt > 0.0 {
            self.x.predict(dt, p.process_noise_m2ps3);
            self.y.predict(dt, p.process_noise_m2ps3);
            self.time = t;
        }
    }

    /// Innovation and its covariance (isotropic per axis) against measurement `m`.
    fn innovation(&self, m: &PersonMeasurement) -> (DVec2, f64, f64) {
        let r = m.std_m * m.std_m;
        (
            m.position_m - self.position_m(),
            self.x.pp + r,
            self.y.pp + r,
        )
    }

    fn update(&mut self, p: &TrackingParams, m: &PersonMeasurement, t: Time) {
        let r = m.std_m * m.std_m;
        self.x.update(m.position_m.x, r);
        self.y.update(m.position_m.y, r);
        let speed = self.velocity_mps().length();
        if speed > p.max_speed_mps {
            let k = p.max_speed_mps / speed;
            self.x.v *= k;
            self.y.v *= k;
        }
        self.hits += 1;
        self.last_update = t;
        self.travelled_m = self
            .travelled_m
            .max(self.position_m().distance(self.birth_position_m));
        self.score += 0.3 * (m.probability - self.score);
    }
}

/// The tracker's state.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Tracker {
    pub tracks: Vec<Track>,
    /// Confirmed tracks deleted within the last `reid_window_s`, for re-identification.
    pub lost: Vec<Track>,
    next_id: u64,
    /// Scratch for the cost matrix, kept to avoid allocating every scan.
    #[serde(skip)]
    cost: Vec<f64>,
}

/// Per-step association result, for markers and tests.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StepReport {
    /// For each measurement, the id of the track it updated or started, if any.
    pub measurement_track: Vec<Option<u64>>,
    pub births: u32,
    pub deaths: u32,
}

const FORBIDDEN: f64 = 1e9;

impl Tracker {
    /// Predicts every track to `t`, associates `meas`, updates, and manages births and deaths.
    pub fn step(&mut self, p: &TrackingParams, t: Time, meas: &[PersonMeasurement]) -> StepReport {
        let mut report = StepReport {
            measurement_track: vec![None; meas.len()],
            ..StepReport::default()
        };
        for tr in &mut self.tracks {
            tr.predict(p, t);
        }
        let (nt, nm) = (self.tracks.len(), meas.len());
        self.cost.clear();
        self.cost.resize(nt * nm, FORBIDDEN);
        let gate_d2 = p.gate_max_distance_m * p.gate_max_distance_m;
        for (i, tr) in self.tracks.iter().enumerate() {
            for (j, m) in meas.iter().enumerate() {
                let (nu, sx, sy) = tr.innovation(m);
                let d2 = nu.x * nu.x / sx + nu.y * nu.y / sy;
                if d2 <= p.gate_mahalanobis2 && nu.length_squared() <= gate_d2 {
                    // Negative log-likelihood, so that a tight track is not beaten by a vague
                    // one that happens to have a smaller normalised distance.
                    self.cost[i * nm + j] = d2 + (sx * sy).ln();
                }
            }
        }
        let a = hungarian::assign(&self.cost, nt, nm, FORBIDDEN);
        let mut used = vec![false; nm];
        let mut ready = Vec::new();
        for (i, j) in a.iter().enumerate() {
            let Some(j) = *j else { continue };
            if self.cost[i * nm + j] >= FORBIDDEN {
                continue;
            }
            used[j] = true;
            let tr = &mut self.tracks[i];
            tr.update(p, &meas[j], t);
            if !tr.confirmed && tr.hits >= p.confirm_hits {
                ready.push((tr.id, tr.travelled_m >= p.confirm_min_travel_m));
            }
            report.measurement_track[j] = Some(tr.id);
        }
        for (id, moved) in ready {
            // A track that has not moved yet is still confirmed when it takes over a person
            // lost a moment ago: the old track gave the motion evidence.
            let taken = self.reidentify(p, t, id);
            if !moved && taken.is_none() {
                continue;
            }
            let now_id = taken.unwrap_or(id);
            if let Some(tr) = self.tracks.iter_mut().find(|tr| tr.id == now_id) {
                tr.confirmed = true;
            }
            if let Some(old) = taken {
                for m in report.measurement_track.iter_mut() {
                    if *m == Some(id) {
                        *m = Some(old);
                    }
                }
            }
        }

        let before = self.tracks.len();
        let mut kept = Vec::with_capacity(self.tracks.len());
        for tr in self.tracks.drain(..) {
            let silent = t.secs_since(tr.last_update);
            let alive = if tr.confirmed {
                silent <= p.track_timeout_s
            } else {
                // Hits within the window, then (when motion is required) kept while seen.
                tr.age_s(t) <= p.confirm_window_s
                    || (tr.hits >= p.confirm_hits
                        && silent <= p.confirm_window_s
                        && tr.age_s(t) <= p.tentative_max_age_s)
            };
            if alive && tr.position_std_m() <= p.max_position_std_m {
                kept.push(tr);
            } else if tr.confirmed {
                self.lost.push(tr);
            }
        }
        self.tracks = kept;
        self.lost
            .retain(|tr| t.secs_since(tr.last_update) <= p.reid_window_s);
        self.remove_duplicates(p);
        report.deaths = (before - self.tracks.len()) as u32;

        for (j, m) in meas.iter().enumerate() {
            if used[j] || m.probability < p.birth_threshold || u32::from(m.legs) < p.birth_min_legs
            {
                continue;
            }
            let crowded = self
                .tracks
                .iter()
                .any(|tr| tr.position_m().distance(m.position_m) < p.min_birth_separation_m);
            if crowded {
                continue;
            }
            let r = m.std_m * m.std_m;
            let vv = p.initial_velocity_std_mps * p.initial_velocity_std_mps;
            let axis = |z: f64| Axis {
                p: z,
                v: 0.0,
                pp: r,
                pv: 0.0,
                vv,
            };
            self.next_id += 1;
            let tr = Track {
                id: self.next_id,
                x: axis(m.position_m.x),
                y: axis(m.position_m.y),
                time: t,
                born: t,
                last_update: t,
                hits: 1,
                confirmed: p.confirm_hits <= 1,
                score: m.probability,
                birth_position_m: m.position_m,
                travelled_m: 0.0,
            };
            report.measurement_track[j] = Some(tr.id);
            report.births += 1;
            self.tracks.push(tr);
        }
        report
    }

    /// A track just confirmed may be a person the tracker lost a moment ago (occluded behind
    /// others, or out of the gate after a sudden turn): if a confirmed track that has been
    /// silent for `reid_min_silence_s`, or one deleted within `reid_window_s`, is predicted
    /// within `reid_distance_m`, the new track takes over its identity (and age) and the old
    /// one is dropped. Returns the identity taken over.
    fn reidentify(&mut self, p: &TrackingParams, t: Time, new_id: u64) -> Option<u64> {
        if p.reid_distance_m <= 0.0 {
            return None;
        }
        let ni = self.tracks.iter().position(|tr| tr.id == new_id)?;
        let here = self.tracks[ni].position_m();
        let predicted = |tr: &Track| {
            // From where the person was last seen, walking on for at most a second: constant
            // velocity is not trusted for long, a lost person may have stopped or turned.
            let seen = tr.position_m() - tr.velocity_mps() * tr.time.secs_since(tr.last_update);
            seen + tr.velocity_mps() * t.secs_since(tr.last_update).clamp(0.0, 1.0)
        };
        let mut best: Option<(f64, bool, usize)> = None;
        for (k, tr) in self.tracks.iter().enumerate() {
            if k == ni || !tr.confirmed || t.secs_since(tr.last_update) < p.reid_min_silence_s {
                continue;
            }
            let d = predicted(tr).distance(here);
            if d <= p.reid_distance_m && best.is_none_or(|(bd, _, _)| d < bd) {
                best = Some((d, true, k));
            }
        }
        for (k, tr) in self.lost.iter().enumerate() {
            let d = predicted(tr).distance(here);
            if d <= p.reid_distance_m && best.is_none_or(|(bd, _, _)| d < bd) {
                best = Some((d, false, k));
            }
        }
        let (_, alive, k) = best?;
        let old = if alive {
            let old = self.tracks.remove(k);
            if k < ni {
                // Index of the new track shifted by the removal.
                return Some(self.adopt(ni - 1, old));
            }
            old
        } else {
            self.lost.remove(k)
        };
        Some(self.adopt(ni, old))
    }

    fn adopt(&mut self, i: usize, old: Track) -> u64 {
        let tr = &mut self.tracks[i];
        tr.id = old.id;
        tr.born = old.born;
        tr.birth_position_m = old.birth_position_m;
        tr.travelled_m = tr.travelled_m.max(old.travelled_m);
        old.id
    }

    /// Two tracks on the same spot are one person seen twice (e.g. each leg alone): keep the
    /// older, better-established one.
    fn remove_duplicates(&mut self, p: &TrackingParams) {
        let lim = 0.5 * p.min_birth_separation_m;
        let mut i = 0;
        while i < self.tracks.len() {
            let mut drop = None;
            for j in 0..self.tracks.len() {
                if i == j {
                    continue;
                }
                let (a, b) = (&self.tracks[i], &self.tracks[j]);
                if a.position_m().distance(b.position_m()) < lim {
                    let a_worse = (a.confirmed, a.hits, std::cmp::Reverse(a.id))
                        < (b.confirmed, b.hits, std::cmp::Reverse(b.id));
                    drop = Some(if a_worse { i } else { j });
                    break;
                }
            }
            match drop {
                Some(k) => {
                    self.tracks.remove(k);
                    if k < i {
                        i -= 1;
                    }
                }
                None => i += 1,
            }
        }
    }

    /// Positions of the confirmed tracks predicted to `t` (constant velocity), without
    /// changing the filters.
    pub fn predicted_confirmed(&self, t: Time, out: &mut Vec<DVec2>) {
        out.clear();
        out.extend(self.tracks.iter().filter(|tr| tr.confirmed).map(|tr| {
            let dt = t.secs_since(tr.time).max(0.0);
            tr.position_m() + tr.velocity_mps() * dt
        }));
    }

    /// Confirmed tracks as people at `t` (positions predicted to `t`), but not those coasting
    /// longer than `max_publish_coast_s`.
    pub fn people(&self, p: &TrackingParams, t: Time, radius_m: f64) -> Vec<Person> {
        self.tracks
            .iter()
            .filter(|tr| tr.confirmed && t.secs_since(tr.last_update) <= p.max_publish_coast_s)
            .map(|tr| {
                let dt = t.secs_since(tr.time).max(0.0);
                Person {
                    id: tr.id,
                    position_m: tr.position_m() + tr.velocity_mps() * dt,
                    velocity_mps: tr.velocity_mps(),
                    radius_m,
                    reliability: tr.reliability(p, t),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meas(x: f64, y: f64) -> PersonMeasurement {
        PersonMeasurement {
            position_m: DVec2::new(x, y),
            std_m: 0.08,
            probability: 0.9,
            legs: 2,
        }
    }

    fn at(k: usize, dt: f64) -> Time {
        Time::from_secs_f64(k as f64 * dt)
    }

    #[test]
    fn walker_is_confirmed_and_velocity_converges() {
        let p = TrackingParams::default();
        let mut tr = Tracker::default();
        for k in 0..30 {
            let x = 1.2 * k as f64 * 0.1;
            tr.step(&p, at(k, 0.1), &[meas(x, 2.0)]);
            if k == 1 {
                assert!(tr.people(&p, at(k, 0.1), 0.3).is_empty(), "needs 3 hits");
            }
        }
        let people = tr.people(&p, at(29, 0.1), 0.3);
        assert_eq!(people.len(), 1);
        assert!(
            (people[0].velocity_mps - DVec2::new(1.2, 0.0)).length() < 0.05,
            "{people:?}"
        );
        assert!(people[0].reliability > 0.8);
    }

    #[test]
    fn identity_survives_a_short_occlusion_and_dies_after_the_timeout() {
        let p = TrackingParams::default();
        let mut tr = Tracker::default();
        for k in 0..20 {
            tr.step(&p, at(k, 0.1), &[meas(1.0 * k as f64 * 0.1, 0.0)]);
        }
        let id = tr.people(&p, at(19, 0.1), 0.3)[0].id;
        for k in 20..28 {
            tr.step(&p, at(k, 0.1), &[]);
        }
        let r = tr.step(&p, at(28, 0.1), &[meas(2.8, 0.0)]);
        assert_eq!(r.measurement_track, vec![Some(id)]);
        for k in 29..50 {
            tr.step(&p, at(k, 0.1), &[]);
        }
        assert!(tr.tracks.is_empty());
    }

    #[test]
    fn a_person_lost_for_two_seconds_gets_their_identity_back() {
        let p = TrackingParams::default();
        let mut tr = Tracker::default();
        for k in 0..20 {
            tr.step(&p, at(k, 0.1), &[meas(1.0 * k as f64 * 0.1, 0.0)]);
        }
        let id = tr.people(&p, at(19, 0.1), 0.3)[0].id;
        for k in 20..40 {
            tr.step(&p, at(k, 0.1), &[]);
        }
        assert!(tr.tracks.is_empty(), "deleted after the timeout");
        // Back 2 s later, having stopped where the prediction (capped at 1 s) puts them.
        for k in 40..44 {
            tr.step(&p, at(k, 0.1), &[meas(2.9, 0.05)]);
        }
        let people = tr.people(&p, at(43, 0.1), 0.3);
        assert_eq!(people.len(), 1);
        assert_eq!(people[0].id, id);
        // With re-identification off, the same return is a new person.
        let p_off = TrackingParams {
            reid_distance_m: 0.0,
            ..p
        };
        let mut tr = Tracker::default();
        for k in 0..20 {
            tr.step(&p_off, at(k, 0.1), &[meas(1.0 * k as f64 * 0.1, 0.0)]);
        }
        for k in 20..40 {
            tr.step(&p_off, at(k, 0.1), &[]);
        }
        for k in 40..44 {
            tr.step(&p_off, at(k, 0.1), &[meas(2.9, 0.05)]);
        }
        // ... which, never seen to move, is not confirmed at all (motion evidence), and with
        // hits alone is confirmed under a new identity.
        assert!(tr.people(&p_off, at(43, 0.1), 0.3).is_empty());
        let p_hits = TrackingParams {
            confirm_min_travel_m: 0.0,
            ..p_off
        };
        let mut tr = Tracker::default();
        for k in 0..20 {
            tr.step(&p_hits, at(k, 0.1), &[meas(1.0 * k as f64 * 0.1, 0.0)]);
        }
        for k in 20..40 {
            tr.step(&p_hits, at(k, 0.1), &[]);
        }
        for k in 40..44 {
            tr.step(&p_hits, at(k, 0.1), &[meas(2.9, 0.05)]);
        }
        assert_ne!(tr.people(&p_hits, at(43, 0.1), 0.3)[0].id, id);
    }

    #[test]
    fn a_still_object_is_not_confirmed_and_a_coasting_track_is_not_published() {
        let p = TrackingParams::default();
        let mut tr = Tracker::default();
        // A chair leg: hit every scan for 5 s, never moving.
        for k in 0..50 {
            tr.step(&p, at(k, 0.1), &[meas(2.0, 1.0)]);
            assert!(tr.people(&p, at(k, 0.1), 0.3).is_empty(), "step {k}");
        }
        // A walker is confirmed once it has moved, then coasts: published for
        // `max_publish_coast_s`, then kept unpublished.
        let mut tr = Tracker::default();
        for k in 0..10 {
            tr.step(&p, at(k, 0.1), &[meas(0.1 * k as f64, 0.0)]);
        }
        assert_eq!(tr.people(&p, at(9, 0.1), 0.3).len(), 1);
        for k in 10..30 {
            tr.step(&p, at(k, 0.1), &[]);
            let silent = (k - 9) as f64 * 0.1;
            let published = !tr.people(&p, at(k, 0.1), 0.3).is_empty();
            assert_eq!(
                published,
                silent <= p.max_publish_coast_s + 1e-9,
                "{silent} s"
            );
            // Kept (for its identity) past the publishing limit; gone after the timeout (or
            // sooner, once its position is too uncertain).
            if silent <= p.max_publish_coast_s + 0.2 {
                assert_eq!(tr.tracks.len(), 1, "{silent} s");
            }
            if silent > p.track_timeout_s + 1e-9 {
                assert!(tr.tracks.is_empty(), "{silent} s");
            }
        }
    }

    #[test]
    fn crossing_people_keep_their_ids() {
        let p = TrackingParams::default();
        let mut tr = Tracker::default();
        let mut ids = None;
        for k in 0..40 {
            let t = k as f64 * 0.1;
            // Two people walking towards each other, passing 0.7 m apart.
            let a = meas(-2.0 + 1.0 * t, 0.35);
            let b = meas(2.0 - 1.0 * t, -0.35);
            let r = tr.step(&p, at(k, 0.1), &[a, b]);
            if k == 10 {
                ids = Some(r.measurement_track.clone());
            }
            if k > 10 {
                assert_eq!(Some(&r.measurement_track), ids.as_ref(), "step {k}");
            }
        }
    }

    #[test]
    fn lidar_rates_from_7_5_to_40_hz_give_the_same_behaviour() {
        // Births, confirmation and deaths are in seconds, so the rate changes only noise.
        let p = TrackingParams::default();
        for rate in [7.5, 10.0, 25.0, 40.0] {
            let dt = 1.0 / rate;
            let mut tr = Tracker::default();
            let n = (3.0 * rate) as usize;
            for k in 0..n {
                tr.step(&p, at(k, dt), &[meas(0.8 * k as f64 * dt, 1.0)]);
                if k as f64 * dt >= 0.5 {
                    assert_eq!(
                        tr.people(&p, at(k, dt), 0.3).len(),
                        1,
                        "{rate} Hz, step {k}"
                    );
                }
            }
            let v = tr.people(&p, at(n - 1, dt), 0.3)[0].velocity_mps;
            assert!((v - DVec2::new(0.8, 0.0)).length() < 0.05, "{rate} Hz: {v}");
            let mut k = n;
            while (k - n) as f64 * dt <= p.track_timeout_s + 0.1 {
                tr.step(&p, at(k, dt), &[]);
                k += 1;
            }
            assert!(tr.tracks.is_empty(), "{rate} Hz: died after the timeout");
        }
    }

    #[test]
    fn single_clutter_hit_is_never_published() {
        let p = TrackingParams::default();
        let mut tr = Tracker::default();
        tr.step(&p, at(0, 0.1), &[meas(1.0, 1.0)]);
        for k in 1..20 {
            tr.step(&p, at(k, 0.1), &[meas(5.0, k as f64)]);
            assert!(tr.people(&p, at(k, 0.1), 0.3).is_empty());
        }
    }
}
