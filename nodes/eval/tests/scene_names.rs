//! Results name scenes by their `name`, not by the path they were loaded from.

use swan_eval::protocol::scene_labels;

const SCENE: &str = r#"
name: NAME
bounds: [-6, -3, 6, 3]
walls:
  - points: [[-5, -1.6], [5, -1.6]]
  - points: [[-5, 1.6], [5, 1.6]]
pedestrians:
  - route: [[4, 0.5], [-4, 0.5]]
robot:
  starts: [[-4, 0, 0]]
  goals: [[4, 0]]
"#;

#[test]
fn a_scene_file_is_named_by_its_name_and_two_of_one_name_are_refused() {
    let dir = std::env::temp_dir().join(format!("swan-scene-names-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("b")).expect("dir");
    let a = dir.join("corridor.yaml");
    let b = dir.join("b").join("corridor.yaml");
    let c = dir.join("b").join("other.yaml");
    std::fs::write(&a, SCENE.replace("NAME", "corridor_3m")).expect("write");
    std::fs::write(&b, SCENE.replace("NAME", "corridor_3m_b")).expect("write");
    std::fs::write(&c, SCENE.replace("NAME", "corridor_3m")).expect("write");
    let path = |p: &std::path::Path| p.display().to_string();

    let labels = scene_labels(&[path(&a), path(&b), "test2_crowd".into()]).expect("labels");
    assert_eq!(labels, ["corridor_3m", "corridor_3m_b", "test2_crowd"]);

    let e = scene_labels(&[path(&a), path(&c)])
        .expect_err("two scenes named corridor_3m")
        .to_string();
    assert!(e.contains("corridor_3m") && e.contains("other.yaml"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_suite_is_every_scene_file_of_its_folder_and_an_empty_one_is_refused() {
    let args = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let suite = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/scenarios");
    let parsed = swan_eval::cli::parse(&args(&["--suite", suite, "--runs", "2"]))
        .expect("parse")
        .expect("not --help");
    let scenes = &parsed.protocol.scenes;
    assert!(scenes.len() >= 10, "{scenes:?}");
    assert!(scenes.windows(2).all(|w| w[0] < w[1]), "sorted: {scenes:?}");
    assert!(scenes.iter().all(|s| s.ends_with(".yaml")), "{scenes:?}");
    let labels = scene_labels(scenes).expect("labels");
    assert!(
        labels.contains(&"corridor_3m_two_way".to_string()),
        "{labels:?}"
    );

    let empty = std::env::temp_dir().join(format!("swan-empty-suite-{}", std::process::id()));
    std::fs::create_dir_all(&empty).expect("dir");
    let e = swan_eval::cli::parse(&args(&["--suite", &empty.display().to_string()]))
        .expect_err("empty suite")
        .to_string();
    assert!(e.contains("no scene files"), "{e}");
    let e = swan_eval::cli::parse(&args(&["--suite", "/no/such/folder"]))
        .expect_err("missing suite")
        .to_string();
    assert!(e.contains("/no/such/folder"), "{e}");
    let _ = std::fs::remove_dir_all(&empty);
}
