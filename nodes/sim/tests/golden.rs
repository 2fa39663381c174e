//! Golden episodes: one fixed-seed run per built-in scene under a fixed command script, its
//! metrics and final state compared with `tests/golden/episodes.yaml`. Guards against
//! unintended changes to any model; see `tests/golden/README.md` for regenerating.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use swan_sim::robot::Command;
use swan_sim::scenes;
use swan_sim::sim::{EpisodeMetrics, Sim, SimParams};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Golden {
    metrics: EpisodeMetrics,
    robot_pose: [f64; 3],
    /// First five people: x, y.
    people: Vec<[f64; 2]>,
    /// Sum of all finite ranges of the last front scan, metres.
    last_front_scan_sum_m: f64,
}

fn run(text: &str, name: &str) -> Golden {
    let world = swan_sim::world::World::from_yaml(text, Path::new(name)).expect("scene");
    let sim = Sim::new(SimParams::default(), world).expect("sim");
    let mut st = sim.reset(1);
    let mut sum = 0.0;
    for i in 0..200 {
        let cmd = Command {
            speed_mps: 0.9,
            steer_rad: 0.25 * (i as f64 * 0.09).sin(),
        };
        let out = sim.step(&mut st, cmd, 0.1).expect("step");
        if let Some((_, s)) = out.scans.iter().rev().find(|(k, _)| *k == 0) {
            sum = s
                .scan
                .ranges_m
                .iter()
                .filter(|r| r.is_finite())
                .map(|r| *r as f64)
                .sum();
        }
    }
    let p = st.robot.pose;
    Golden {
        metrics: st.episode.metrics.clone(),
        robot_pose: [p.x_m, p.y_m, p.yaw_rad],
        people: st
            .crowd
            .people
            .iter()
            .take(5)
            .map(|q| [q.position_m.x, q.position_m.y])
            .collect(),
        last_front_scan_sum_m: sum,
    }
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn episodes_match_the_golden_file() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/episodes.yaml");
    let got: BTreeMap<String, Golden> = scenes::ALL
        .iter()
        .map(|(file, text)| (file.trim_end_matches(".yaml").to_string(), run(text, file)))
        .collect();
    if std::env::var_os("SWAN_UPDATE_GOLDEN").is_some() {
        let text = serde_yaml_ng::to_string(&got).expect("yaml");
        std::fs::write(&path, text).expect("write golden");
        return;
    }
    let text = std::fs::read_to_string(&path).expect("golden file (see tests/golden/README.md)");
    let want: BTreeMap<String, Golden> = serde_yaml_ng::from_str(&text).expect("golden yaml");
    assert_eq!(
        want.keys().collect::<Vec<_>>(),
        got.keys().collect::<Vec<_>>()
    );
    for (name, w) in &want {
        let g = &got[name];
        let (wm, gm) = (&w.metrics, &g.metrics);
        assert_eq!(
            (
                wm.complete,
                wm.collided,
                wm.active_collisions,
                wm.contact_samples,
                wm.intimate_intrusions,
                wm.personal_intrusions
            ),
            (
                gm.complete,
                gm.collided,
                gm.active_collisions,
                gm.contact_samples,
                gm.intimate_intrusions,
                gm.personal_intrusions
            ),
            "{name}: counts"
        );
        for (a, b, what) in [
            (wm.distance_m, gm.distance_m, "distance"),
            (wm.time_s, gm.time_s, "time"),
            (
                wm.min_person_distance_m,
                gm.min_person_distance_m,
                "min distance",
            ),
            (w.last_front_scan_sum_m, g.last_front_scan_sum_m, "scan sum"),
        ] {
            assert!(close(a, b), "{name}: {what} {b} != golden {a}");
        }
        for (a, b) in w.robot_pose.iter().zip(&g.robot_pose) {
            assert!(
                close(*a, *b),
                "{name}: robot pose {:?} != golden {:?}",
                g.robot_pose,
                w.robot_pose
            );
        }
        assert_eq!(w.people.len(), g.people.len());
        for (a, b) in w.people.iter().zip(&g.people) {
            assert!(
                close(a[0], b[0]) && close(a[1], b[1]),
                "{name}: person at {b:?} != golden {a:?}"
            );
        }
    }
}
