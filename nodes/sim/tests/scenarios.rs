//! The scenario suite (`params/scenarios/`): every file loads, places its people and the robot
//! clear of each other and of the walls, and runs; its name is its file's.

use std::path::{Path, PathBuf};
use swan_sim::robot::Command;
use swan_sim::sim::{Sim, SimParams};
use swan_sim::world::World;

fn suite() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params/scenarios");
    swan_sim::scenes::scene_files(&dir).expect("params/scenarios")
}

#[test]
fn every_scenario_loads_and_runs_with_its_people_clear_of_the_robot() {
    let files = suite();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        let world = World::load(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!(
            Some(world.name.as_str()),
            f.file_stem().and_then(|s| s.to_str()),
            "{}: name and file name differ",
            f.display()
        );
        let params = SimParams::default();
        let fp = params.robot.footprint;
        let sim =
            Sim::new(params, world.clone()).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        for seed in 1..=3 {
            let mut st = sim.reset(seed);
            let expected: usize = world.routes.iter().map(|r| r.group_size).sum();
            assert_eq!(st.crowd.people.len(), expected, "{}", f.display());
            let start = st.robot.pose;
            assert!(
                world.footprint_contact(&fp, &start).is_none(),
                "{}: the robot starts in a wall",
                f.display()
            );
            for p in &st.crowd.people {
                let d =
                    fp.signed_distance(start.inverse_transform_point(p.position_m)) - p.radius_m;
                assert!(
                    d > 0.3,
                    "{}: person {} starts {d} m from the robot",
                    f.display(),
                    p.id
                );
            }
            for _ in 0..50 {
                sim.step(&mut st, Command::STOP, 0.1).expect("step");
            }
            assert!(st.crowd.people.iter().all(|p| p.position_m.is_finite()));
        }
    }
}
