//! Pixel-exact goldens of the observation maps, rendered by the independent numpy
//! implementation in `tests/golden/make_goldens.py` (see `tests/golden/README.md`).

use serde::Deserialize;
use std::path::{Path, PathBuf};
use swan_common::{DVec2, GridMap, Person, PolyPiece, PolyTrajectory, Pose2, Time};
use swan_local_maps::{OBS_CELLS, ObsParams, encode_observation};

#[derive(Deserialize)]
struct Spec {
    obs_params: ObsParams,
    scenes: Vec<Scene>,
}

#[derive(Deserialize)]
struct Scene {
    name: String,
    now_ns: i64,
    robot: [f64; 3],
    grid: Grid,
    people: Vec<ScenePerson>,
    trajectory: Option<Trajectory>,
}

#[derive(Deserialize)]
struct Grid {
    origin: [f64; 2],
    resolution: f64,
    width: usize,
    height: usize,
    fill: i8,
    boxes: Vec<[i64; 5]>,
}

#[derive(Deserialize)]
struct ScenePerson {
    position: [f64; 2],
    velocity: [f64; 2],
    radius: f64,
    reliability: f64,
}

#[derive(Deserialize)]
struct Trajectory {
    start_ns: i64,
    pieces: Vec<Piece>,
}

#[derive(Deserialize)]
struct Piece {
    duration: f64,
    coeffs: [[f64; 6]; 2],
}

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn spec() -> Spec {
    let text = std::fs::read_to_string(dir().join("scenes.json")).expect("scenes.json");
    serde_yaml_ng::from_str(&text).expect("scenes.json parses")
}

/// Reads a golden PGM (north up) into map order (row 0 the lowest y).
fn read_pgm(path: &Path) -> Vec<i8> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = format!("P5\n{OBS_CELLS} {OBS_CELLS}\n100\n");
    assert!(
        bytes.starts_with(header.as_bytes()),
        "{}: unexpected header",
        path.display()
    );
    let pixels = &bytes[header.len()..];
    assert_eq!(pixels.len(), OBS_CELLS * OBS_CELLS, "{}", path.display());
    let mut out = vec![0i8; OBS_CELLS * OBS_CELLS];
    for (img_row, chunk) in pixels.chunks(OBS_CELLS).enumerate() {
        let row = OBS_CELLS - 1 - img_row;
        for (col, &v) in chunk.iter().enumerate() {
            out[row * OBS_CELLS + col] = i8::try_from(v).expect("values <= 100");
        }
    }
    out
}

fn diff(name: &str, got: &[i8], want: &[i8]) -> Option<String> {
    let bad: Vec<String> = (0..got.len())
        .filter(|&i| got[i] != want[i])
        .map(|i| {
            format!(
                "(row {}, col {}): got {} want {}",
                i / OBS_CELLS,
                i % OBS_CELLS,
                got[i],
                want[i]
            )
        })
        .collect();
    (!bad.is_empty()).then(|| format!("{name}: {} cells differ: {}", bad.len(), bad.join(", ")))
}

#[test]
fn scene_params_are_the_defaults() {
    // The goldens pin the encoding the policy is trained on; changing a default must come
    // with regenerated goldens (and retrained weights).
    assert_eq!(spec().obs_params, ObsParams::default());
}

#[test]
fn observation_maps_match_goldens() {
    let spec = spec();
    assert!(spec.scenes.len() >= 4);
    let mut failures = Vec::new();
    for s in &spec.scenes {
        let g = &s.grid;
        let mut grid = GridMap::new(
            "odom",
            DVec2::from_array(g.origin),
            g.resolution,
            g.width,
            g.height,
            g.fill,
        );
        for &[ix0, iy0, ix1, iy1, v] in &g.boxes {
            for iy in iy0..iy1 {
                for ix in ix0..ix1 {
                    *grid
                        .get_mut(ix as usize, iy as usize)
                        .expect("box inside grid") = i8::try_from(v).expect("cost fits i8");
                }
            }
        }
        let people: Vec<Person> = s
            .people
            .iter()
            .enumerate()
            .map(|(i, p)| Person {
                id: i as u64,
                position_m: DVec2::from_array(p.position),
                velocity_mps: DVec2::from_array(p.velocity),
                radius_m: p.radius,
                reliability: p.reliability,
            })
            .collect();
        let trajectory = s.trajectory.as_ref().map(|t| PolyTrajectory {
            start_time: Time::from_nanos(t.start_ns),
            pieces: t
                .pieces
                .iter()
                .map(|p| PolyPiece {
                    duration_s: p.duration,
                    coeffs: p.coeffs,
                })
                .collect(),
        });
        let (maps, _) = encode_observation(
            &spec.obs_params,
            Time::from_nanos(s.now_ns),
            Pose2::new(s.robot[0], s.robot[1], s.robot[2]),
            &grid,
            &people,
            trajectory.as_ref(),
        )
        .expect("finite pose");
        let want_s = read_pgm(&dir().join(format!("{}_static.pgm", s.name)));
        let want_p = read_pgm(&dir().join(format!("{}_people.pgm", s.name)));
        // A golden with nothing in it would pass vacuously.
        assert!(want_s.iter().any(|&v| v != 0) && want_p.iter().any(|&v| v != 0));
        failures.extend(diff(
            &format!("{} I_s", s.name),
            &maps.static_map.data,
            &want_s,
        ));
        failures.extend(diff(
            &format!("{} I_p", s.name),
            &maps.people_map.data,
            &want_p,
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
