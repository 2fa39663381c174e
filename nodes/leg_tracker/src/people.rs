//! Pairing leg detections of one scan into person measurements.

use crate::params::{PeopleParams, TrackingParams};
use crate::tracker::PersonMeasurement;
use swan_common::DVec2;

/// A leg-classified cluster, as pairing sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegCandidate {
    pub centre_m: DVec2,
    pub probability: f64,
    /// Cluster width; a cluster wider than a leg is usually both legs seen as one.
    pub width_m: f64,
}

/// Pairs legs into person measurements. First, each tracked person (`tracks`: positions
/// predicted to the scan time) claims up to two legs within `track_leg_radius_m`, nearest
/// pairs first, so that in a crowd the right leg of one person is not paired with the left
/// leg of the next. The remaining legs pair closest-first within `max_leg_pair_distance_m`
/// (greedy: it never pairs across a closer partner). Unpaired legs become one-leg candidates
/// when allowed. `leg_to_measurement[i]` receives the index in `out` of leg `i`'s measurement.
pub fn pair_legs(
    p: &PeopleParams,
    t: &TrackingParams,
    legs: &[LegCandidate],
    tracks: &[DVec2],
    out: &mut Vec<PersonMeasurement>,
    leg_to_measurement: &mut Vec<Option<usize>>,
) {
    out.clear();
    leg_to_measurement.clear();
    leg_to_measurement.resize(legs.len(), None);
    let n = legs.len();
    let mut taken = vec![false; n];
    if p.track_leg_radius_m > 0.0 && !tracks.is_empty() {
        let r2 = p.track_leg_radius_m * p.track_leg_radius_m;
        let mut near: Vec<(f64, usize, usize)> = Vec::new();
        for (k, tp) in tracks.iter().enumerate() {
            for (i, l) in legs.iter().enumerate() {
                let d2 = l.centre_m.distance_squared(*tp);
                if d2 <= r2 {
                    near.push((d2, k, i));
                }
            }
        }
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut claimed: Vec<[Option<usize>; 2]> = vec![[None, None]; tracks.len()];
        let mut owner = vec![false; n];
        for (_, k, i) in near {
            if owner[i] {
                continue;
            }
            let c = &mut claimed[k];
            if c[0].is_none() {
                c[0] = Some(i);
                owner[i] = true;
            } else if c[1].is_none() {
                c[1] = Some(i);
                owner[i] = true;
            }
        }
        // Only complete pairs are decided here; a track with one leg near it leaves that leg
        // to the general pairing below (its partner may lie just outside the radius).
        let lim2 = p.max_leg_pair_distance_m * p.max_leg_pair_distance_m;
        for c in claimed {
            if let [Some(i), Some(j)] = c
                && legs[i].centre_m.distance_squared(legs[j].centre_m) <= lim2
            {
                taken[i] = true;
                taken[j] = true;
                leg_to_measurement[i] = Some(out.len());
                leg_to_measurement[j] = Some(out.len());
                out.push(pair(t, &legs[i], &legs[j]));
            }
        }
    }
    let lim2 = p.max_leg_pair_distance_m * p.max_leg_pair_distance_m;
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for i in (0..n).filter(|&i| !taken[i]) {
        for j in (i + 1..n).filter(|&j| !taken[j]) {
            let d2 = legs[i].centre_m.distance_squared(legs[j].centre_m);
            if d2 <= lim2 {
                pairs.push((d2, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, i, j) in pairs {
        if taken[i] || taken[j] {
            continue;
        }
        taken[i] = true;
        taken[j] = true;
        leg_to_measurement[i] = Some(out.len());
        leg_to_measurement[j] = Some(out.len());
        out.push(pair(t, &legs[i], &legs[j]));
    }
    if !p.allow_single_leg {
        return;
    }
    for (i, l) in legs.iter().enumerate() {
        if taken[i] || l.probability < p.single_leg_threshold {
            continue;
        }
        // A wide cluster is most likely both legs together: its centre is the person's.
        let both = l.width_m > 0.2;
        leg_to_measurement[i] = Some(out.len());
        out.push(PersonMeasurement {
            position_m: l.centre_m,
            std_m: if both {
                t.pair_measurement_std_m
            } else {
                t.single_measurement_std_m
            },
            probability: l.probability,
            legs: if both { 2 } else { 1 },
        });
    }
}

fn pair(t: &TrackingParams, a: &LegCandidate, b: &LegCandidate) -> PersonMeasurement {
    PersonMeasurement {
        position_m: 0.5 * (a.centre_m + b.centre_m),
        std_m: t.pair_measurement_std_m,
        // Two independent leg detections make a person likelier than either alone.
        probability: 1.0 - (1.0 - a.probability) * (1.0 - b.probability),
        legs: 2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leg(x: f64, y: f64, p: f64) -> LegCandidate {
        LegCandidate {
            centre_m: DVec2::new(x, y),
            probability: p,
            width_m: 0.1,
        }
    }

    #[test]
    fn closest_legs_pair_and_lone_legs_stand_alone() {
        let (pp, tp) = (PeopleParams::default(), TrackingParams::default());
        let (mut out, mut map) = (Vec::new(), Vec::new());
        let legs = [
            leg(0.0, 0.0, 0.9),
            leg(0.3, 0.0, 0.8),
            leg(3.0, 0.0, 0.9),
            leg(6.0, 0.0, 0.55),
        ];
        pair_legs(&pp, &tp, &legs, &[], &mut out, &mut map);
        assert_eq!(map, vec![Some(0), Some(0), Some(1), None]);
        assert_eq!(out.len(), 2, "{out:?}");
        assert_eq!(out[0].legs, 2);
        assert!((out[0].position_m - DVec2::new(0.15, 0.0)).length() < 1e-12);
        assert!(out[0].probability > 0.97);
        assert_eq!(out[1].legs, 1);
        assert_eq!(out[1].std_m, tp.single_measurement_std_m);
    }

    #[test]
    fn a_middle_leg_goes_to_its_nearest_partner() {
        let (pp, tp) = (PeopleParams::default(), TrackingParams::default());
        let (mut out, mut map) = (Vec::new(), Vec::new());
        let legs = [leg(0.0, 0.0, 0.9), leg(0.2, 0.0, 0.9), leg(0.5, 0.0, 0.9)];
        pair_legs(&pp, &tp, &legs, &[], &mut out, &mut map);
        assert_eq!(out[0].position_m, DVec2::new(0.1, 0.0));
        assert_eq!(out[1].legs, 1);
    }

    #[test]
    fn tracked_people_keep_their_own_legs() {
        let (pp, tp) = (PeopleParams::default(), TrackingParams::default());
        let (mut out, mut map) = (Vec::new(), Vec::new());
        // Two people 0.58 m apart side by side, legs 0.32 m apart each: the inner legs are
        // closest (0.26 m), so blind pairing joins them; the tracks know better.
        let legs = [
            leg(0.0, 0.0, 0.9),
            leg(0.32, 0.0, 0.9),
            leg(0.58, 0.0, 0.9),
            leg(0.9, 0.0, 0.9),
        ];
        pair_legs(&pp, &tp, &legs, &[], &mut out, &mut map);
        assert_eq!(
            map,
            vec![Some(1), Some(0), Some(0), Some(2)],
            "blind: the inner legs pair, the outer ones stand alone"
        );
        let tracks = [DVec2::new(0.16, 0.0), DVec2::new(0.74, 0.0)];
        pair_legs(&pp, &tp, &legs, &tracks, &mut out, &mut map);
        assert_eq!(map, vec![Some(0), Some(0), Some(1), Some(1)]);
        assert!((out[0].position_m - DVec2::new(0.16, 0.0)).length() < 1e-12);
    }
}
