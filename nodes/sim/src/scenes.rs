//! The paper's four scenes, compiled in so tests, benchmarks and the default node need no
//! files. The text is that of `params/scenes/*.yaml` (the files are the source of truth).

use crate::procgen;
use crate::world::{SceneError, World};
use std::path::{Path, PathBuf};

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

/// A built-in scene by name (`training`, `test1_obstacles`, `test2_crowd`, `test3_indoor`), or
/// a generated one (`procgen:SEED`, `procgen:FAMILY:SEED`, see [`crate::procgen`]).
pub fn builtin(name: &str) -> Option<Result<World, SceneError>> {
    if let Some(parsed) = procgen::parse_name(name) {
        return Some(generated(name, parsed));
    }
    ALL.iter()
        .find(|(file, _)| file.trim_end_matches(".yaml") == name)
        .map(|(file, text)| World::from_yaml(text, Path::new(file)))
}

fn generated(
    name: &str,
    parsed: Result<procgen::ProcgenName, String>,
) -> Result<World, SceneError> {
    let parse_error = |message: String| SceneError::Parse {
        path: name.into(),
        message,
    };
    let p = parsed.map_err(parse_error)?;
    let seed = p.seed.ok_or_else(|| {
        parse_error(format!(
            "`{name}` is a distribution of worlds (for training); one world needs a seed, \
             e.g. `{name}:7`"
        ))
    })?;
    Ok(procgen::generate(p.family, seed))
}

/// A scene's name from what a user typed: a file's stem (`params/scenes/x.yaml` is `x`), else
/// the name itself (a built-in or generated scene).
pub fn scene_name(scene: &str) -> String {
    if procgen::parse_name(scene).is_some() {
        return scene.to_string();
    }
    Path::new(scene)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(scene)
        .to_string()
}

/// The scene files of a folder (`*.yaml`, `*.yml`), sorted by path: a scenario suite.
pub fn scene_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
        .collect();
    files.sort();
    Ok(files)
}

/// Where [`find`] got a scene from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SceneSource {
    File(std::path::PathBuf),
    Builtin(&'static str),
    /// A `procgen:` name.
    Generated(String),
}

/// A scene by what a user typed: a file if the path exists, else a built-in scene by name or
/// by file name (so `params/scenes/training.yaml` works from any directory, as `training`).
pub fn find(scene: &str) -> Result<(World, SceneSource), SceneError> {
    let path = Path::new(scene);
    if path.is_file() {
        return Ok((World::load(path)?, SceneSource::File(path.to_path_buf())));
    }
    if let Some(parsed) = procgen::parse_name(scene) {
        return Ok((
            generated(scene, parsed)?,
            SceneSource::Generated(scene.to_string()),
        ));
    }
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or(scene);
    match ALL
        .iter()
        .find(|(file, _)| file.trim_end_matches(".yaml") == stem)
    {
        Some((file, text)) => Ok((
            World::from_yaml(text, Path::new(file))?,
            SceneSource::Builtin(file.trim_end_matches(".yaml")),
        )),
        None => Err(SceneError::Unknown {
            name: scene.to_string(),
            builtin: ALL
                .iter()
                .map(|(f, _)| f.trim_end_matches(".yaml"))
                .collect::<Vec<_>>()
                .join(", "),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotParams;

    #[test]
    fn find_takes_files_builtin_names_and_names_the_unknown() {
        let (_, src) = find("test3_indoor").expect("built-in");
        assert_eq!(src, SceneSource::Builtin("test3_indoor"));
        let (_, src) = find("/nowhere/params/scenes/training.yaml").expect("by file name");
        assert_eq!(src, SceneSource::Builtin("training"));
        let here = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../params/scenes/test2_crowd.yaml"
        );
        assert!(matches!(find(here).expect("file").1, SceneSource::File(_)));
        let e = find("atlantis").expect_err("unknown");
        assert!(
            e.to_string().contains("`atlantis`") && e.to_string().contains("test2_crowd"),
            "{e}"
        );
    }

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
