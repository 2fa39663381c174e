//! The binary's code path on a small protocol: 2 scenes x 2 runs x 2 methods.

use swan_eval::cli;

#[test]
fn smoke_run_writes_the_results_directory() {
    let out = std::env::temp_dir().join(format!("swan-eval-smoke-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let args: Vec<String> = [
        "--scenes",
        "test2_crowd,test3_indoor",
        "--runs",
        "2",
        "--methods",
        "ST(all=1),dwa",
        "--threads",
        "2",
        "--time-limit-s",
        "6",
        "--no-progress",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(std::iter::once(out.display().to_string()))
    .collect();
    let parsed = cli::parse(&args).expect("arguments").expect("not --help");
    let o = cli::run(&parsed, "swan-eval (smoke test)").expect("run");
    assert_eq!(o.records.len(), 8);
    // Paired: every method ran the same seeds in every scene.
    for scene in ["test2_crowd", "test3_indoor"] {
        for m in ["ST(all=1)", "DWA"] {
            let seeds: Vec<u64> = o
                .records
                .iter()
                .filter(|r| r.scene == scene && r.method == m)
                .map(|r| r.seed)
                .collect();
            assert_eq!(seeds, vec![1, 2], "{scene} {m}");
        }
    }
    assert_eq!(o.summaries.len(), 4);
    let md = std::fs::read_to_string(out.join("table.md")).expect("table.md");
    assert!(
        md.contains("| ST(all=1) |") && md.contains("| DWA |"),
        "{md}"
    );
    let csv = std::fs::read_to_string(out.join("table.csv")).expect("table.csv");
    assert_eq!(csv.lines().count(), 5, "{csv}");
    // Six seconds complete nothing: each scene's row says 0 of 2 for both methods.
    let overview = std::fs::read_to_string(out.join("overview.md")).expect("overview.md");
    assert!(
        overview.contains("| test2_crowd | 0/2 (") && overview.contains("| test3_indoor | 0/2 ("),
        "{overview}"
    );
    assert!(overview.contains("| DWA | 4 | 0 |"), "{overview}");
    let scene = std::fs::read_to_string(out.join("scenes/test3_indoor.md")).expect("scene table");
    assert!(
        scene.contains("test3_indoor: Complete") && !scene.contains("test2_crowd"),
        "{scene}"
    );
    let contacts = std::fs::read_to_string(out.join("contacts.csv")).expect("contacts.csv");
    let logged: usize = o.records.iter().map(|r| r.contacts.len()).sum();
    assert_eq!(contacts.lines().count(), 1 + logged, "{contacts}");
    assert!(
        contacts.starts_with("scene,method,seed,start_s,"),
        "{contacts}"
    );
    let cmd = std::fs::read_to_string(out.join("command.txt")).expect("command.txt");
    assert!(cmd.contains("seeds (every method): 1,2"), "{cmd}");
    for f in [
        "plots/bars_tcc.png",
        "plots/sample_test2_crowd_ST_all_1.png",
        "plots/weights_test3_indoor_DWA.png",
    ] {
        let bytes = std::fs::read(out.join(f)).expect(f);
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
    // Six seconds are too short to reach any goal: nothing completes, and the time means are
    // undefined rather than zero.
    assert!(
        o.summaries
            .iter()
            .all(|s| s.complete.count == 0 && s.mean_time_s.is_nan())
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_arguments_are_errors() {
    for bad in [
        vec!["--runs", "0"],
        vec!["--methods", "nope"],
        vec!["--perception", "x"],
        vec!["--frobnicate"],
        vec!["--runs"],
    ] {
        let args: Vec<String> = bad.iter().map(|s| s.to_string()).collect();
        assert!(cli::parse(&args).is_err(), "{bad:?}");
    }
    assert!(cli::parse(&["--help".to_string()]).expect("ok").is_none());
}
