//! The paper's four scenes, compiled in so tests, benchmarks and the default node need no
//! files. The text is that of `params/scenes/*.yaml` (the files are the source of truth).

use crate::world::{SceneError, World};
use std::path::Path;

pub const TRAINING: &str = include_str!("../../../params/scenes/training.yaml");
pub const TEST1_OBSTACLES: &str = include_str!("../../../params/scenes/test1_obstacles.yaml");
pub const TEST2_CROWD: &str = include_str!("../../../params/scenes/test2_crowd.yaml");
pub const TEST3_INDOOR: &str = include_str!("../../../params/scenes/test3_indoor.yaml");

/// `(file name, text)` of every built-in scene.
pub const ALL: [(&str, &str); 4] = [
    ("training.yaml", TRAINING),
    ("test1_obstacles.yaml", TEST1_OBSTACLES),
    ("test2_crowd.yaml", TEST2_CROWD),
    ("test3_indoor.yaml", TEST3_INDOOR),
];

/// A built-in scene by name (`training`, `test1_obstacles`, `test2_crowd`, `test3_indoor`).
pub fn builtin(name: &str) -> Option<Result<World, SceneError>> {
    ALL.iter()
        .find(|(file, _)| file.trim_end_matches(".yaml") == name)
        .map(|(file, text)| World::from_yaml(text, Path::new(file)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotParams;

    #[test]
    fn builtin_scenes_load_with_the_papers_counts() {
        let fp = RobotParams::default().footprint;
        let counts = [
            ("training", 17, 0),
            ("test1_obstacles", 19, 9),
            ("test2_crowd", 31, 0),
            ("test3_indoor", 7, 4),
        ];
        for (name, people, obstacles) in counts {
            let w = builtin(name).expect("known").expect("valid");
            w.check_footprint(&fp, Path::new(name)).expect("robot fits");
            assert_eq!(w.routes.len(), people, "{name}");
            assert_eq!(w.obstacles.len(), obstacles, "{name}");
        }
        assert!(builtin("nope").is_none());
    }

    #[test]
    fn every_scene_file_in_params_is_valid() {
        // Guards files added to params/scenes/ later, not only the built-in four.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params/scenes");
        let fp = RobotParams::default().footprint;
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).expect("params/scenes") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "yaml") {
                let w = World::load(&path).unwrap_or_else(|e| panic!("{e}"));
                w.check_footprint(&fp, &path)
                    .unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 4);
        let missing = World::load(&dir.join("missing.yaml")).expect_err("no such file");
        assert!(
            matches!(missing, SceneError::Io { .. })
                && missing.to_string().contains("missing.yaml")
        );
    }
}
