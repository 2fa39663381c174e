//! The policy's input from what arrives on the wire: the two observation maps (as
//! `nav_msgs/OccupancyGrid` converted to [`GridMap<i8>`] at the edge) and the odometry. The
//! tensor is written by the same code as in training
//! ([`ObservationMaps::write_tensor`], [`policy_state`]), so the node's input equals the
//! training environment's bit for bit.

use swan_common::{GridMap, Time};
use swan_local_maps::{
    OBS_CELLS, OBS_RESOLUTION_M, ObservationMaps, STATE_LEN, TENSOR_LEN, policy_state,
};

/// The robot's motion as `/odom` gives it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OdomInput {
    /// `twist.linear.x`, m/s (forward, in the base frame).
    pub speed_mps: f64,
    /// `twist.angular.z`, rad/s.
    pub yaw_rate_radps: f64,
    /// Yaw of the pose in the odometry frame, rad.
    pub yaw_rad: f64,
}

/// One inference's input, in the contract's layout.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicyInput {
    /// `[2][50][50]`: `I_s` then `I_p`.
    pub maps: Vec<f32>,
    pub state: [f32; STATE_LEN],
}

impl Default for PolicyInput {
    fn default() -> Self {
        Self {
            maps: vec![0.0; TENSOR_LEN],
            state: [0.0; STATE_LEN],
        }
    }
}

/// Why an observation cannot be given to the policy.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    #[error("{which} map is {width} x {height} with {cells} cells, the policy needs 50 x 50")]
    MapSize {
        which: &'static str,
        width: usize,
        height: usize,
        cells: usize,
    },
    #[error("{which} map has resolution {resolution_m} m, the policy needs 0.1 m")]
    MapResolution {
        which: &'static str,
        resolution_m: f64,
    },
    #[error("{which} map is in frame `{found}`, the policy needs `{expected}`")]
    MapFrame {
        which: &'static str,
        found: String,
        expected: String,
    },
    #[error(
        "the two maps are not of one cycle: origins ({:.3}, {:.3}) and ({:.3}, {:.3})",
        a.0, a.1, b.0, b.1
    )]
    MapsDisagree { a: (f64, f64), b: (f64, f64) },
    #[error("odometry is in frame `{found}`, the policy needs `{expected}`")]
    OdomFrame { found: String, expected: String },
    #[error("odometry {field} = {value} is not finite")]
    OdomNotFinite { field: &'static str, value: f64 },
}

fn check_map(which: &'static str, g: &GridMap<i8>, frame: &str) -> Result<(), InputError> {
    if g.width != OBS_CELLS || g.height != OBS_CELLS || g.data.len() != OBS_CELLS * OBS_CELLS {
        return Err(InputError::MapSize {
            which,
            width: g.width,
            height: g.height,
            cells: g.data.len(),
        });
    }
    // The wire carries the resolution as f32: 0.1 comes back as 0.100000001490116.
    let close = (g.resolution_m - OBS_RESOLUTION_M).abs() < 1e-6;
    if !close {
        return Err(InputError::MapResolution {
            which,
            resolution_m: g.resolution_m,
        });
    }
    if g.frame_id != frame {
        return Err(InputError::MapFrame {
            which,
            found: g.frame_id.clone(),
            expected: frame.to_string(),
        });
    }
    Ok(())
}

/// Writes the policy input for `I_s` = `static_map`, `I_p` = `people_map` and the odometry
/// into `out`. Both maps must be 50 x 50 at 0.1 m in `frame` with the same origin (one
/// cycle's pair), the odometry in `frame` too (`odom_frame`) and finite.
pub fn build_input(
    static_map: &GridMap<i8>,
    people_map: &GridMap<i8>,
    frame: &str,
    odom_frame: &str,
    odom: &OdomInput,
    out: &mut PolicyInput,
) -> Result<(), InputError> {
    check_map("static (I_s)", static_map, frame)?;
    check_map("people (I_p)", people_map, frame)?;
    let (a, b) = (static_map.origin_m, people_map.origin_m);
    let same = (a - b).length() < 1e-6;
    if !same {
        return Err(InputError::MapsDisagree {
            a: (a.x, a.y),
            b: (b.x, b.y),
        });
    }
    if odom_frame != frame {
        return Err(InputError::OdomFrame {
            found: odom_frame.to_string(),
            expected: frame.to_string(),
        });
    }
    for (field, value) in [
        ("twist.linear.x", odom.speed_mps),
        ("twist.angular.z", odom.yaw_rate_radps),
        ("yaw", odom.yaw_rad),
    ] {
        if !value.is_finite() {
            return Err(InputError::OdomNotFinite { field, value });
        }
    }
    // The maps are moved into the encoder's own type so the one write_tensor writes them.
    let maps = ObservationMaps {
        static_map: static_map.clone(),
        people_map: people_map.clone(),
    };
    out.maps.resize(TENSOR_LEN, 0.0);
    // Sizes were checked above, so this cannot fail; map it anyway rather than panic.
    maps.write_tensor(&mut out.maps)
        .map_err(|_| InputError::MapSize {
            which: "static (I_s)",
            width: static_map.width,
            height: static_map.height,
            cells: static_map.data.len(),
        })?;
    out.state = policy_state(odom.speed_mps, odom.yaw_rate_radps, odom.yaw_rad);
    Ok(())
}

/// Pairs `I_s` and `I_p` of one local-maps cycle (equal stamps): they arrive as two messages,
/// in either order, and the policy must never see the static map of one cycle with the
/// people of another.
#[derive(Clone, Debug, Default)]
pub struct MapPairer {
    static_map: Option<(Time, GridMap<i8>)>,
    people_map: Option<(Time, GridMap<i8>)>,
    pair: Option<(Time, GridMap<i8>, GridMap<i8>)>,
}

impl MapPairer {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push_static(&mut self, stamp: Time, map: GridMap<i8>) {
        self.static_map = Some((stamp, map));
        self.try_pair();
    }

    pub fn push_people(&mut self, stamp: Time, map: GridMap<i8>) {
        self.people_map = Some((stamp, map));
        self.try_pair();
    }

    fn try_pair(&mut self) {
        if let (Some((ts, _)), Some((tp, _))) = (&self.static_map, &self.people_map)
            && ts == tp
            && let (Some((t, s)), Some((_, p))) = (self.static_map.take(), self.people_map.take())
        {
            self.pair = Some((t, s, p));
        }
    }

    /// The newest complete pair: its stamp, `I_s`, `I_p`.
    pub fn latest(&self) -> Option<(Time, &GridMap<i8>, &GridMap<i8>)> {
        self.pair.as_ref().map(|(t, s, p)| (*t, s, p))
    }

    /// Forgets everything (time jumped back).
    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::DVec2;

    fn map(v: i8) -> GridMap<i8> {
        let mut m = ObservationMaps::new("odom").static_map;
        m.origin_m = DVec2::new(1.0, -2.0);
        m.data[3] = v;
        m
    }

    #[test]
    fn input_is_the_encoders_tensor_and_state() {
        let (s, p) = (map(50), map(100));
        let odom = OdomInput {
            speed_mps: 0.7,
            yaw_rate_radps: -0.2,
            yaw_rad: 2.0,
        };
        let mut out = PolicyInput::default();
        build_input(&s, &p, "odom", "odom", &odom, &mut out).expect("valid");
        let want = ObservationMaps {
            static_map: s.clone(),
            people_map: p.clone(),
        }
        .to_tensor();
        assert_eq!(out.maps, want);
        assert_eq!(out.maps[3], 0.5);
        assert_eq!(out.maps[2500 + 3], 1.0);
        assert_eq!(out.state, policy_state(0.7, -0.2, 2.0));
    }

    #[test]
    fn bad_inputs_are_refused() {
        let mut out = PolicyInput::default();
        let ok = OdomInput::default();
        let mut small = map(0);
        small.width = 40;
        assert!(matches!(
            build_input(&small, &map(0), "odom", "odom", &ok, &mut out),
            Err(InputError::MapSize { .. })
        ));
        let mut coarse = map(0);
        coarse.resolution_m = 0.2;
        assert!(matches!(
            build_input(&map(0), &coarse, "odom", "odom", &ok, &mut out),
            Err(InputError::MapResolution { .. })
        ));
        let mut f32_res = map(0);
        f32_res.resolution_m = f64::from(0.1f32);
        assert!(build_input(&map(0), &f32_res, "odom", "odom", &ok, &mut out).is_ok());
        let mut other = map(0);
        other.frame_id = "map".into();
        assert!(matches!(
            build_input(&other, &map(0), "odom", "odom", &ok, &mut out),
            Err(InputError::MapFrame { .. })
        ));
        let mut moved = map(0);
        moved.origin_m.x += 0.1;
        assert!(matches!(
            build_input(&map(0), &moved, "odom", "odom", &ok, &mut out),
            Err(InputError::MapsDisagree { .. })
        ));
        assert!(matches!(
            build_input(&map(0), &map(0), "odom", "map", &ok, &mut out),
            Err(InputError::OdomFrame { .. })
        ));
        let nan = OdomInput {
            yaw_rad: f64::NAN,
            ..ok
        };
        assert!(matches!(
            build_input(&map(0), &map(0), "odom", "odom", &nan, &mut out),
            Err(InputError::OdomNotFinite { field: "yaw", .. })
        ));
    }

    #[test]
    fn pairer_pairs_equal_stamps_only() {
        let t = Time::from_secs_f64;
        let mut p = MapPairer::new();
        p.push_static(t(1.0), map(1));
        assert!(p.latest().is_none());
        p.push_people(t(0.9), map(2));
        assert!(p.latest().is_none(), "stamps differ");
        p.push_people(t(1.0), map(3));
        let (stamp, s, q) = p.latest().expect("paired");
        assert_eq!((stamp, s.data[3], q.data[3]), (t(1.0), 1, 3));
        // The next cycle's people first: the old pair stands until its static map comes.
        p.push_people(t(1.1), map(4));
        assert_eq!(p.latest().map(|l| l.0), Some(t(1.0)));
        p.push_static(t(1.1), map(5));
        let (stamp, s, q) = p.latest().expect("paired");
        assert_eq!((stamp, s.data[3], q.data[3]), (t(1.1), 5, 4));
        p.clear();
        assert!(p.latest().is_none());
    }
}
