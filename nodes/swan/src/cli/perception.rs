//! `swan perception` (also `swan-perception`): the leg tracker on recorded scans against hand
//! labels, in process (the node object the robot runs, `swan_leg_tracker::labelled`).
//!
//! ```text
//! swan perception eval BAG [--labels LABELS] [--topic T] [--people-free] [--params FILE]...
//!                          [--params-dir DIR] [--model FILE] [--mount X,Y,YAW] [--odom-topic T]
//!                          [--self-filter] [--match-m 0.5] [--warmup-s S] [--out DIR]
//! ```
//! See `docs/nodes/leg_tracker.md` ("Evaluating on your own recordings").

use anyhow::{Context as _, bail};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use swan_bag::{BagReader, Filter};
use swan_common::{DVec2, Pose2, Scan, Time};
use swan_leg_tracker::LegTrackerNodeParams;
use swan_leg_tracker::labelled::{
    LabelledPerson, PerceptionEval, PerceptionEvalParams, PerceptionReport, ScanLabels,
};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::PoseArray;
use swan_msgs::nav_msgs::Odometry;
use swan_msgs::sensor_msgs::LaserScan;
use swan_sim::render::{Picture, Rgb, Shape};

const USAGE: &str = "usage:
  swan perception eval BAG [--labels LABELS] [--topic T] [--people-free] [--params FILE]...
                           [--params-dir DIR] [--model FILE] [--mount X,Y,YAW] [--odom-topic T]
                           [--self-filter] [--match-m M] [--warmup-s S] [--out DIR]

  eval   replays BAG's scans (ROS 1 .bag, rosbag2 MCAP or .db3) through the leg tracker and
         scores its people against labels: per-scan recall and precision at --match-m
         (0.5 m), false people per scan, CLEAR-MOT (MOTA, MOTP, identity switches), and the
         classifier's legs before tracking. Prints the figures; --out DIR also writes
         report.json, report.md and picture.png (where the false and missed people were).

  --labels LABELS    a labels bag in the leg_tracker package's layout (/leg_cluster_positions
                     PoseArray of leg positions paired in order with /training_scan, whose
                     stamps name the scans of BAG), or a CSV `stamp_s,id,x_m,y_m` (one row per
                     person per labelled scan, lidar frame; empty id: no identity; empty id
                     and position: a labelled scan with nobody)
  --people-free      BAG has nobody in it: every scan is labelled empty (false detections)
  --topic T          the scan topic (default: the bag's only LaserScan topic)
  --params FILE      leg_tracker params on top of the params folder's leg_tracker.yaml
  --model FILE       the leg classifier (default: the one in the params, else the shipped one)
  --mount X,Y,YAW    the lidar's pose in the base frame (default 0,0,0)
  --odom-topic T     nav_msgs/Odometry in the bag (default: the lidar stands still)
  --self-filter      keep the robot's self filter (default off: a lidar on a stand has no body)
  --warmup-s S       scans in the first S seconds are not scored (default 0)";

const ABOUT: &str = "the leg tracker on recorded, labelled scans: recall, precision, false \
people per scan, CLEAR-MOT (run `swan perception --help`)";

/// `swan perception ARGS...`.
pub fn main(args: Vec<String>) -> ExitCode {
    match args.first().map(String::as_str) {
        None | Some("-h" | "--help" | "help") => {
            println!("{ABOUT}\n\n{USAGE}");
            if args.is_empty() {
                return ExitCode::from(64);
            }
            ExitCode::SUCCESS
        }
        Some("eval") => match EvalArgs::parse(&args[1..]).and_then(|a| run_eval(&a)) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("swan perception eval: {e:#}");
                ExitCode::from(1)
            }
        },
        Some(other) => {
            eprintln!("swan perception: no command `{other}`\n\n{USAGE}");
            ExitCode::from(64)
        }
    }
}

/// The options of `swan perception eval`.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalArgs {
    pub bag: PathBuf,
    pub labels: Option<PathBuf>,
    pub people_free: bool,
    pub topic: Option<String>,
    pub params: Vec<PathBuf>,
    pub params_dir: Option<PathBuf>,
    pub model: Option<PathBuf>,
    pub mount: Pose2,
    pub odom_topic: Option<String>,
    pub self_filter: bool,
    pub match_m: f64,
    pub warmup_s: f64,
    pub out: Option<PathBuf>,
}

impl EvalArgs {
    pub fn parse(args: &[String]) -> anyhow::Result<Self> {
        let mut a = EvalArgs {
            bag: PathBuf::new(),
            labels: None,
            people_free: false,
            topic: None,
            params: Vec::new(),
            params_dir: None,
            model: None,
            mount: Pose2::IDENTITY,
            odom_topic: None,
            self_filter: false,
            match_m: 0.5,
            warmup_s: 0.0,
            out: None,
        };
        let mut it = args.iter();
        let mut bag = None;
        while let Some(arg) = it.next() {
            let mut value = |name: &str| {
                it.next()
                    .cloned()
                    .with_context(|| format!("{name} needs a value"))
            };
            match arg.as_str() {
                "--labels" => a.labels = Some(value("--labels")?.into()),
                "--people-free" => a.people_free = true,
                "--topic" => a.topic = Some(value("--topic")?),
                "--params" => a.params.push(value("--params")?.into()),
                "--params-dir" => a.params_dir = Some(value("--params-dir")?.into()),
                "--model" => a.model = Some(value("--model")?.into()),
                "--mount" => a.mount = parse_mount(&value("--mount")?)?,
                "--odom-topic" => a.odom_topic = Some(value("--odom-topic")?),
                "--self-filter" => a.self_filter = true,
                "--match-m" => a.match_m = parse_positive("--match-m", &value("--match-m")?)?,
                "--warmup-s" => {
                    let v = value("--warmup-s")?;
                    a.warmup_s = v
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite() && *x >= 0.0)
                        .with_context(|| format!("--warmup-s {v}: not a number of seconds >= 0"))?;
                }
                "--out" | "-o" => a.out = Some(value("--out")?.into()),
                s if s.starts_with('-') => bail!("unknown option {s}\n\n{USAGE}"),
                s if bag.is_none() => bag = Some(PathBuf::from(s)),
                s => bail!(
                    "one bag at a time (got {s} after {:?})",
                    bag.unwrap_or_default()
                ),
            }
        }
        a.bag = bag.with_context(|| format!("no bag given\n\n{USAGE}"))?;
        if a.labels.is_some() && a.people_free {
            bail!("--labels and --people-free exclude each other");
        }
        if a.labels.is_none() && !a.people_free {
            bail!("give --labels LABELS, or --people-free for a recording with nobody in it");
        }
        Ok(a)
    }
}

fn parse_positive(name: &str, v: &str) -> anyhow::Result<f64> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x > 0.0)
        .with_context(|| format!("{name} {v}: not a positive number"))
}

fn parse_mount(v: &str) -> anyhow::Result<Pose2> {
    let parts: Vec<f64> = v
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--mount {v}: expected X,Y,YAW (metres, metres, radians)"))?;
    match parts[..] {
        [x, y, yaw] if parts.iter().all(|p| p.is_finite()) => Ok(Pose2::new(x, y, yaw)),
        _ => bail!("--mount {v}: expected three finite numbers X,Y,YAW"),
    }
}

/// Labels by scan stamp (nanoseconds).
type LabelMap = HashMap<i64, ScanLabels>;

/// The labels of a leg_tracker-style labels bag: the k-th leg PoseArray belongs to the k-th
/// training scan.
pub fn labels_from_bag(path: &Path, max_leg_pair_m: f64) -> anyhow::Result<LabelMap> {
    const LEGS: &str = "/leg_cluster_positions";
    const SCANS: &str = "/training_scan";
    let mut bag = BagReader::open(path).with_context(|| format!("labels {}", path.display()))?;
    // Topics are absolute whatever the bag (ROS 1 relative names are made absolute on read).
    let topics: Vec<String> = bag.connections().iter().map(|c| c.topic.clone()).collect();
    for t in [LEGS, SCANS] {
        if !topics.iter().any(|x| x == t) {
            bail!(
                "labels {}: no topic {t} (it has {}); expected the leg_tracker labels layout",
                path.display(),
                topics.join(", ")
            );
        }
    }
    let mut legs: Vec<Vec<DVec2>> = Vec::new();
    let mut stamps: Vec<i64> = Vec::new();
    for m in bag.messages(&Filter::all().topics([LEGS, SCANS])) {
        if m.topic() == LEGS {
            let a: PoseArray = m.decode().with_context(|| format!("{}", path.display()))?;
            legs.push(
                a.poses
                    .iter()
                    .map(|p| DVec2::new(p.position.x, p.position.y))
                    .filter(|p| p.is_finite())
                    .collect(),
            );
        } else {
            let s: LaserScan = m.decode().with_context(|| format!("{}", path.display()))?;
            stamps.push(convert::time_from_msg(&s.header.stamp).nanos);
        }
    }
    if legs.len() != stamps.len() {
        eprintln!(
            "warning: labels {}: {} leg labels but {} training scans; pairing the first {}",
            path.display(),
            legs.len(),
            stamps.len(),
            legs.len().min(stamps.len())
        );
    }
    Ok(stamps
        .into_iter()
        .zip(legs)
        .map(|(s, l)| (s, ScanLabels::from_legs(l, max_leg_pair_m)))
        .collect())
}

/// Labels from a CSV `stamp_s,id,x_m,y_m` (header line optional).
pub fn labels_from_csv(path: &Path) -> anyhow::Result<LabelMap> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("labels {}", path.display()))?;
    let mut map = LabelMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || (n == 0 && line.starts_with("stamp")) {
            continue;
        }
        let bad = |what: &str| {
            anyhow::anyhow!(
                "labels {} line {}: {what} (expected stamp_s,id,x_m,y_m): {line}",
                path.display(),
                n + 1
            )
        };
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 4 {
            return Err(bad("not four fields"));
        }
        let stamp: f64 = f[0].parse().map_err(|_| bad("stamp is not a number"))?;
        if !stamp.is_finite() || stamp < 0.0 {
            return Err(bad("stamp is not a time"));
        }
        let key = Time::from_secs_f64(stamp).nanos;
        let entry = map.entry(key).or_default();
        if f[2].is_empty() && f[3].is_empty() {
            continue;
        }
        let id = if f[1].is_empty() {
            None
        } else {
            Some(
                f[1].parse::<u64>()
                    .map_err(|_| bad("id is not a whole number"))?,
            )
        };
        let x: f64 = f[2].parse().map_err(|_| bad("x_m is not a number"))?;
        let y: f64 = f[3].parse().map_err(|_| bad("y_m is not a number"))?;
        if !(x.is_finite() && y.is_finite()) {
            return Err(bad("position is not finite"));
        }
        entry.people.push(LabelledPerson {
            id,
            position_m: DVec2::new(x, y),
        });
    }
    Ok(map)
}

/// The tracker's params for an evaluation: the params folder's `leg_tracker.yaml` when one is
/// found, then `--params`, then `--model`; the self filter off unless asked for.
fn tracker_params(a: &EvalArgs) -> anyhow::Result<LegTrackerNodeParams> {
    let mut files = Vec::new();
    if let Ok(dir) = swan_stack::params::find_params_dir(a.params_dir.as_deref()) {
        let f = dir.join("leg_tracker.yaml");
        if f.is_file() {
            files.push(f);
        }
    } else if let Some(d) = &a.params_dir {
        bail!("--params-dir {}: not a params folder", d.display());
    }
    files.extend(a.params.iter().cloned());
    let mut p = swan_common::params::load::<LegTrackerNodeParams>("leg_tracker", "/", &files, &[])
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .params;
    if let Some(m) = &a.model {
        p.tracker.classifier.model_path = m.display().to_string();
    }
    if !a.self_filter {
        p.tracker.input.disable_self_filter();
    }
    Ok(p)
}

/// The scan topic: the one asked for, or the bag's only LaserScan topic.
fn scan_topic(bag: &BagReader, asked: Option<&str>) -> anyhow::Result<String> {
    let scans: Vec<String> = bag
        .connections()
        .iter()
        .filter(|c| c.type_name.ends_with("LaserScan"))
        .map(|c| c.topic.clone())
        .collect();
    match asked {
        Some(t) => scans
            .iter()
            .find(|s| *s == t || s.trim_start_matches('/') == t.trim_start_matches('/'))
            .cloned()
            .with_context(|| {
                format!(
                    "{}: no LaserScan topic {t} (it has: {})",
                    bag.path().display(),
                    scans.join(", ")
                )
            }),
        None => match scans.as_slice() {
            [one] => Ok(one.clone()),
            [] => bail!("{}: no sensor_msgs/LaserScan topic", bag.path().display()),
            many => bail!(
                "{}: scans on {}: choose one with --topic",
                bag.path().display(),
                many.join(", ")
            ),
        },
    }
}

/// What `run` found, with the scans for the picture.
#[derive(Debug)]
pub struct Evaluation {
    pub report: PerceptionReport,
    pub topic: String,
    pub labelled_scans: usize,
    /// A scan's returns (lidar frame), for the picture's background.
    pub background_m: Vec<DVec2>,
    pub bad_scans: u64,
}

/// Runs the evaluation of `a`.
pub fn evaluate(a: &EvalArgs) -> anyhow::Result<Evaluation> {
    let node = tracker_params(a)?;
    let ep = PerceptionEvalParams {
        match_threshold_m: a.match_m,
        mount: a.mount,
        warmup_s: a.warmup_s,
        ..PerceptionEvalParams::default()
    };
    let labels = match &a.labels {
        None => LabelMap::new(),
        Some(p) if p.extension().is_some_and(|e| e == "csv") => labels_from_csv(p)?,
        Some(p) => labels_from_bag(p, ep.max_leg_pair_m)?,
    };
    let mut bag = BagReader::open(&a.bag).with_context(|| format!("{}", a.bag.display()))?;
    let topic = scan_topic(&bag, a.topic.as_deref())?;
    let mut topics = vec![topic.clone()];
    topics.extend(a.odom_topic.iter().cloned());
    let mut ev = PerceptionEval::new(node, ep)?;
    let empty = ScanLabels::default();
    let (mut bad_scans, mut labelled) = (0u64, 0usize);
    let mut background_m = Vec::new();
    for m in bag.messages(&Filter::all().topics(topics)) {
        if m.topic() == topic {
            let scan: Scan = match m
                .decode::<LaserScan>()
                .map_err(anyhow::Error::from)
                .and_then(|s| convert::scan_from_msg(&s).map_err(anyhow::Error::from))
            {
                Ok(s) => s,
                Err(e) => {
                    bad_scans += 1;
                    eprintln!(
                        "warning: {topic} at {:.3} s skipped: {e}",
                        m.log_time.as_secs_f64()
                    );
                    continue;
                }
            };
            if background_m.is_empty() {
                background_m = (0..scan.ranges_m.len())
                    .filter(|&i| scan.is_valid(i))
                    .map(|i| {
                        let (r, b) = (f64::from(scan.ranges_m[i]), scan.beam_angle_rad(i));
                        DVec2::new(r * b.cos(), r * b.sin())
                    })
                    .collect();
            }
            let l = if a.people_free {
                Some(&empty)
            } else {
                labels.get(&scan.stamp.nanos)
            };
            labelled += usize::from(l.is_some());
            ev.on_scan(&scan, l);
        } else if let Ok(o) = m.decode::<Odometry>()
            && let Ok(r) = convert::odometry_from_msg(&o)
        {
            ev.on_odom(&r);
        }
    }
    if !a.people_free && labelled == 0 {
        bail!(
            "none of the {} labelled stamps is a scan of {topic} in {} (wrong bag or topic?)",
            labels.len(),
            a.bag.display()
        );
    }
    Ok(Evaluation {
        report: ev.report(),
        topic,
        labelled_scans: labelled,
        background_m,
        bad_scans,
    })
}

/// The figures as a markdown table row set.
pub fn markdown(name: &str, e: &Evaluation) -> String {
    let r = &e.report;
    format!(
        "| {name} | {} | {} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {} | {:.3} | {:.3} | {:.2} |\n",
        r.scans,
        r.scored_scans,
        r.recall,
        r.precision,
        r.false_people_per_scan,
        r.mot.mota,
        r.mot.motp_m,
        r.mot.id_switches,
        r.legs.recall,
        r.legs.precision,
        r.legs.false_per_scan,
    )
}

pub const MARKDOWN_HEADER: &str = "| recording | scans | scored | recall | precision | false people / scan | MOTA | MOTP (m) | ID switches | leg recall | leg precision | false legs / scan |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";

const GREY: Rgb = [170, 170, 170];
const GREEN: Rgb = [20, 160, 60];
const RED: Rgb = [220, 30, 30];
const BLUE: Rgb = [40, 90, 220];

/// Where the people were: the first scan (grey), labelled people (green), matches (blue),
/// false people (red), misses (green rings).
pub fn picture(e: &Evaluation) -> Picture {
    let p = &e.report.positions;
    let all: Vec<DVec2> = e
        .background_m
        .iter()
        .chain(&p.truth_m)
        .chain(&p.false_m)
        .copied()
        .filter(|q| q.length() < 15.0)
        .collect();
    let (mut lo, mut hi) = (DVec2::splat(-1.0), DVec2::splat(1.0));
    for q in &all {
        lo = lo.min(*q);
        hi = hi.max(*q);
    }
    let mut pic = Picture::new(lo - DVec2::splat(0.5), hi + DVec2::splat(0.5));
    for (points, radius_m, fill) in [
        (&e.background_m, 0.02, GREY),
        (&p.truth_m, 0.04, GREEN),
        (&p.matched_m, 0.03, BLUE),
        (&p.false_m, 0.05, RED),
    ] {
        pic.shapes.extend(points.iter().map(|&centre| Shape::Disc {
            centre,
            radius_m,
            fill,
        }));
    }
    for q in &p.missed_m {
        pic.shapes.push(Shape::Ring {
            centre: *q,
            radius_m: 0.12,
            width_m: 0.02,
            colour: GREEN,
        });
    }
    pic.shapes.push(Shape::Disc {
        centre: DVec2::ZERO,
        radius_m: 0.1,
        fill: [0, 0, 0],
    });
    pic
}

/// Appends a line to the text printed at the end.
macro_rules! say {
    ($out:expr, $($arg:tt)*) => {{
        $out.push_str(&format!($($arg)*));
        $out.push('\n');
    }};
}

/// Prints to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn print_lossless(text: &str) {
    use std::io::Write as _;
    let mut o = std::io::stdout().lock();
    let _ = o.write_all(text.as_bytes()).and_then(|()| o.flush());
}

fn run_eval(a: &EvalArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let e = evaluate(a)?;
    let r = &e.report;
    let mut out = String::new();
    let name = a.bag.file_name().map_or_else(
        || a.bag.display().to_string(),
        |n| n.to_string_lossy().into(),
    );
    say!(
        out,
        "{name} ({}): {} scans, {} used, {} scored ({} unreadable) in {:.1} s",
        e.topic,
        r.scans,
        r.scans_used,
        r.scored_scans,
        e.bad_scans,
        started.elapsed().as_secs_f64()
    );
    say!(
        out,
        "people at {:.2} m: recall {:.3}, precision {:.3}, {:.2} false people per scan \
         ({} labelled, {} matched, {} missed, {} false)",
        a.match_m,
        r.recall,
        r.precision,
        r.false_people_per_scan,
        r.truth_people,
        r.matched_people,
        r.missed_people,
        r.false_people
    );
    say!(
        out,
        "CLEAR-MOT: MOTA {:.3}, MOTP {:.3} m, {} identity switches{}",
        r.mot.mota,
        r.mot.motp_m,
        r.mot.id_switches,
        if r.labels_have_ids {
            ""
        } else {
            " (labels without ids: identities chained between labelled scans)"
        }
    );
    say!(
        out,
        "legs (classifier and static filter): recall {:.3}, precision {:.3}, {:.2} false legs per scan",
        r.legs.recall,
        r.legs.precision,
        r.legs.false_per_scan
    );
    say!(out, "tracker: {}", r.tracker_stats);
    print_lossless(&out);
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out).with_context(|| format!("{}", out.display()))?;
        let json = serde_json::to_string_pretty(r).context("report")?;
        std::fs::write(out.join("report.json"), json)
            .with_context(|| format!("{}", out.join("report.json").display()))?;
        let md = format!("{MARKDOWN_HEADER}{}", markdown(&name, &e));
        std::fs::write(out.join("report.md"), md)
            .with_context(|| format!("{}", out.join("report.md").display()))?;
        let png = picture(&e)
            .rasterise(60.0)
            .and_then(|i| i.to_png())
            .map_err(|err| anyhow::anyhow!("picture: {err}"))?;
        std::fs::write(out.join("picture.png"), png)
            .with_context(|| format!("{}", out.join("picture.png").display()))?;
        print_lossless(&format!("wrote {}\n", out.display()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn options_parse_and_bad_ones_are_named() {
        let a = EvalArgs::parse(&args(
            "b.bag --labels l.bag --mount 0.1,0,1.57 --match-m 0.3",
        ))
        .expect("parse");
        assert_eq!(a.bag, PathBuf::from("b.bag"));
        assert_eq!(a.mount, Pose2::new(0.1, 0.0, 1.57));
        assert_eq!(a.match_m, 0.3);
        for (bad, says) in [
            ("b.bag", "--people-free"),
            ("b.bag --labels l --people-free", "exclude"),
            ("b.bag --people-free --mount 1,2", "three"),
            ("b.bag --people-free --match-m -1", "positive"),
            ("--people-free", "no bag"),
            ("b.bag --people-free --frobnicate", "unknown option"),
        ] {
            let e = EvalArgs::parse(&args(bad)).expect_err(bad).to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn csv_labels_parse_and_errors_name_the_line() {
        let dir = std::env::temp_dir().join(format!("swan-perc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let ok = dir.join("ok.csv");
        std::fs::write(
            &ok,
            "stamp_s,id,x_m,y_m\n1.5,3,1.0,2.0\n1.5,,2.0,2.0\n2.0,,,\n",
        )
        .expect("write");
        let m = labels_from_csv(&ok).expect("parse");
        assert_eq!(m.len(), 2);
        let l = &m[&Time::from_secs_f64(1.5).nanos];
        assert_eq!(l.people.len(), 2);
        assert_eq!(l.people[0].id, Some(3));
        assert!(m[&Time::from_secs_f64(2.0).nanos].people.is_empty());
        let bad = dir.join("bad.csv");
        std::fs::write(&bad, "1.0,1,2.0,nan\n").expect("write");
        let e = labels_from_csv(&bad).expect_err("nan").to_string();
        assert!(e.contains("line 1") && e.contains("not finite"), "{e}");
        std::fs::write(&bad, "1.0,1,2.0\n").expect("write");
        let e = labels_from_csv(&bad).expect_err("short").to_string();
        assert!(e.contains("four fields"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A rosbag2 bag of a standing lidar watching one person walk across, labelled with a
    /// track CSV: the whole command path (bag, labels, params, tracker, scoring, files).
    #[test]
    fn a_recorded_walker_is_found_from_bag_and_csv() {
        use rand::SeedableRng as _;
        use swan_leg_tracker::synth;
        let dir = std::env::temp_dir().join(format!("swan-perc-e2e-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        std::fs::create_dir_all(&dir).expect("dir");
        let bag_dir = dir.join("walk");
        let mut w =
            swan_bag::BagWriter::create(&bag_dir, swan_bag::WriterOptions::default()).expect("bag");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut csv = String::from("stamp_s,id,x_m,y_m\n");
        for k in 0..80 {
            let t = 1.0 + k as f64 * 0.1;
            let centre = DVec2::new(3.0, -2.0 + 0.5 * k as f64 * 0.1);
            let legs = synth::legs(1, centre, DVec2::Y, 6.0 * t, 0.5, 0.06);
            let world = synth::World {
                walls: vec![(DVec2::new(6.0, -6.0), DVec2::new(6.0, 6.0))],
                circles: legs.to_vec(),
            };
            let stamp = Time::from_secs_f64(t);
            let (scan, _) = synth::cast(
                &world,
                Pose2::IDENTITY,
                Pose2::IDENTITY,
                "laser",
                stamp,
                &synth::Lidar::default(),
                &mut rng,
            );
            w.write("/scan", &[], stamp, &convert::scan_to_msg(&scan))
                .expect("write");
            if k >= 20 {
                csv.push_str(&format!(
                    "{},7,{},{}\n",
                    stamp.as_secs_f64(),
                    centre.x,
                    centre.y
                ));
            }
        }
        w.close().expect("close");
        let labels = dir.join("labels.csv");
        std::fs::write(&labels, csv).expect("csv");
        let out = dir.join("out");
        let a = EvalArgs::parse(&[
            bag_dir.display().to_string(),
            "--labels".into(),
            labels.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ])
        .expect("args");
        let e = evaluate(&a).expect("evaluate");
        let r = &e.report;
        assert_eq!((r.scans, r.scored_scans), (80, 60), "{}", r.tracker_stats);
        assert!(r.labels_have_ids);
        assert!(
            r.recall >= 0.9 && r.precision >= 0.9,
            "recall {} precision {}",
            r.recall,
            r.precision
        );
        assert_eq!(r.mot.id_switches, 0);
        run_eval(&a).expect("run");
        for f in ["report.json", "report.md", "picture.png"] {
            assert!(out.join(f).is_file(), "{f}");
        }
        // Labels of another recording: an error, not an empty table.
        std::fs::write(&labels, "99.0,1,1.0,1.0\n").expect("csv");
        let e = evaluate(&a).expect_err("no stamp matches").to_string();
        assert!(e.contains("none of the 1 labelled stamps"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The shared real recordings, where present (`../shared/data/real_lidar`): the shipped
    /// model's figures, as docs/nodes/leg_tracker.md reports them, with margin.
    #[test]
    fn the_real_recordings_are_scored() {
        let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/real_lidar");
        if !d.join("positive_1.bag").is_file() {
            eprintln!("skipped: no {} (the shared recordings)", d.display());
            return;
        }
        let args = |extra: &[&str]| {
            let mut v: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
            v.extend(["--params-dir".into(), params_dir()]);
            EvalArgs::parse(&v).expect("args")
        };
        let bag = d.join("positive_1.bag").display().to_string();
        let labels = d.join("positive_1_labels.bag").display().to_string();
        let e = evaluate(&args(&[&bag, "--labels", &labels])).expect("positive_1");
        assert_eq!(e.report.scored_scans, 197);
        let r = &e.report;
        let fig = format!(
            "recall {:.3} precision {:.3} false/scan {:.3}",
            r.recall, r.precision, r.false_people_per_scan
        );
        assert!(r.recall >= 0.8 && r.precision >= 0.9, "{fig}");
        assert!(r.false_people_per_scan <= 0.1, "{fig}");
        let neg = d.join("negative_2.bag").display().to_string();
        let e =
            evaluate(&args(&[&neg, "--people-free", "--topic", "/rear_scan"])).expect("negative_2");
        assert_eq!(e.report.truth_people, 0);
        assert_eq!(e.report.scored_scans, 435);
        let e = evaluate(&args(&[&neg, "--people-free"])).expect_err("three scan topics");
        assert!(e.to_string().contains("choose one with --topic"), "{e}");
    }

    fn params_dir() -> String {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../params")
            .display()
            .to_string()
    }
}
