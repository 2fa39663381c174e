//! The results directory's tables (Markdown and CSV, the paper's layout, best per column
//! marked) and plots (PNG bars per metric, sample runs, weights over time).

use std::fmt::Write as _;

use swan_common::DVec2;
use swan_sim::render::{Picture, Rgb, Shape};
use swan_sim::sim::ContactWith;
use swan_sim::world::StaticId;

use crate::metrics::{RunRecord, Summary};

/// A column of the main table: header, value, and whether higher is better.
struct Column {
    header: &'static str,
    value: fn(&Summary) -> f64,
    higher_better: bool,
    decimals: usize,
}

const MAIN: [Column; 5] = [
    Column {
        header: "Complete",
        value: |s| s.complete.count as f64,
        higher_better: true,
        decimals: 0,
    },
    Column {
        header: "Avg. Time",
        value: |s| s.mean_time_s,
        higher_better: false,
        decimals: 1,
    },
    Column {
        header: "Avg. Dist",
        value: |s| s.mean_distance_m,
        higher_better: false,
        decimals: 1,
    },
    Column {
        header: "Colli. Runs",
        value: |s| s.collided.count as f64,
        higher_better: false,
        decimals: 0,
    },
    Column {
        header: "TCC",
        value: |s| s.tcc as f64,
        higher_better: false,
        decimals: 0,
    },
];

const EXTRA: [Column; 7] = [
    Column {
        header: "Min dist people (m)",
        value: |s| s.min_person_distance_m,
        higher_better: true,
        decimals: 2,
    },
    Column {
        header: "Mean min dist (m)",
        value: |s| s.mean_min_person_distance_m,
        higher_better: true,
        decimals: 2,
    },
    Column {
        header: "Personal intr.",
        value: |s| s.personal_intrusions as f64,
        higher_better: false,
        decimals: 0,
    },
    Column {
        header: "Intimate intr.",
        value: |s| s.intimate_intrusions as f64,
        higher_better: false,
        decimals: 0,
    },
    Column {
        header: "Planner failures",
        value: |s| s.planner_failures as f64,
        higher_better: false,
        decimals: 0,
    },
    Column {
        header: "Plan mean (ms)",
        value: |s| s.mean_planning_ms,
        higher_better: false,
        decimals: 2,
    },
    Column {
        header: "Plan p99 (ms)",
        value: |s| s.p99_planning_ms,
        higher_better: false,
        decimals: 2,
    },
];

fn find<'a>(sums: &'a [Summary], scene: &str, method: &str) -> Option<&'a Summary> {
    sums.iter().find(|s| s.scene == scene && s.method == method)
}

/// Rank marks for one column over the methods: 1 best, 2 second (ties share), 0 otherwise.
fn ranks(values: &[f64], higher_better: bool) -> Vec<u8> {
    let mut distinct: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    distinct.sort_by(|a, b| {
        if higher_better {
            b.total_cmp(a)
        } else {
            a.total_cmp(b)
        }
    });
    distinct.dedup();
    values
        .iter()
        .map(|v| {
            if !v.is_finite() {
                0
            } else if distinct.first() == Some(v) {
                1
            } else if distinct.get(1) == Some(v) {
                2
            } else {
                0
            }
        })
        .collect()
}

fn cell(v: f64, decimals: usize) -> String {
    if v.is_nan() {
        "-".into()
    } else if v.is_infinite() {
        "inf".into()
    } else {
        format!("{v:.decimals$}")
    }
}

fn markdown_table(
    sums: &[Summary],
    scenes: &[String],
    methods: &[String],
    cols: &[Column],
) -> String {
    let mut out = String::new();
    out.push_str("| Method |");
    for s in scenes {
        for c in cols {
            out.push_str(&format!(" {s}: {} |", c.header));
        }
    }
    out.push_str("\n|---|");
    for _ in scenes {
        for _ in cols {
            out.push_str("---:|");
        }
    }
    out.push('\n');
    let mut marks: Vec<Vec<u8>> = Vec::new();
    for s in scenes {
        for c in cols {
            let vals: Vec<f64> = methods
                .iter()
                .map(|m| find(sums, s, m).map_or(f64::NAN, |x| (c.value)(x)))
                .collect();
            marks.push(ranks(&vals, c.higher_better));
        }
    }
    for (mi, m) in methods.iter().enumerate() {
        out.push_str(&format!("| {m} |"));
        let mut k = 0;
        for s in scenes {
            for c in cols {
                let v = find(sums, s, m).map_or(f64::NAN, |x| (c.value)(x));
                let text = cell(v, c.decimals);
                let text = match marks[k][mi] {
                    1 => format!("**{text}**"),
                    2 => format!("<u>{text}</u>"),
                    _ => text,
                };
                out.push_str(&format!(" {text} |"));
                k += 1;
            }
        }
        out.push('\n');
    }
    out
}

fn ci(x: &crate::metrics::MeanCi, decimals: usize) -> String {
    if x.n == 0 {
        "-".into()
    } else {
        format!("{:.d$} [{:.d$}, {:.d$}]", x.mean, x.lo, x.hi, d = decimals)
    }
}

/// The standard social metrics, each a mean over the runs that define it with its 95 % interval
/// (docs/eval.md defines them).
fn social_markdown(sums: &[Summary], scenes: &[String], methods: &[String]) -> String {
    let mut out = String::from(
        "\n## Social metrics (mean [95 % interval] over the runs that define each)\n\n\
         | Scene | Method | Path efficiency | Irregularity (rad/m) | Min dist people (m) | Intimate time (%) | Personal time (%) | Min TTC (s) | RMS jerk (m/s^3) | Stopped (s) | Froze | Contacts robot / person |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in scenes {
        for m in methods {
            let Some(x) = find(sums, s, m) else {
                continue;
            };
            let o = &x.social;
            let pct = |c: &crate::metrics::MeanCi| crate::metrics::MeanCi {
                mean: 100.0 * c.mean,
                lo: 100.0 * c.lo,
                hi: 100.0 * c.hi,
                n: c.n,
            };
            let _ = writeln!(
                out,
                "| {s} | {m} | {} | {} | {} | {} | {} | {} | {} | {} | {}/{} [{:.2}, {:.2}] | {} / {} |",
                ci(&o.path_efficiency, 3),
                ci(&o.path_irregularity_radpm, 3),
                ci(&o.min_person_distance_m, 2),
                ci(&pct(&o.intimate_time_fraction), 1),
                ci(&pct(&o.personal_time_fraction), 1),
                ci(&o.min_ttc_s, 2),
                ci(&o.rms_jerk_mps3, 2),
                ci(&o.stopped_time_s, 1),
                o.froze.count,
                o.froze.of,
                o.froze.lo,
                o.froze.hi,
                o.robot_initiated_contacts,
                o.person_initiated_contacts,
            );
        }
    }
    out
}

/// The Markdown report: the paper's table, the extra metrics, and the rates' intervals.
pub fn markdown(sums: &[Summary], scenes: &[String], methods: &[String]) -> String {
    let mut out = String::new();
    out.push_str("## Paper's table (best per column bold, second underlined)\n\n");
    out.push_str(&markdown_table(sums, scenes, methods, &MAIN));
    out.push_str("\n## Beyond the paper\n\n");
    out.push_str(&markdown_table(sums, scenes, methods, &EXTRA));
    out.push_str(&social_markdown(sums, scenes, methods));
    out.push_str("\n## Rates with 95 % Wilson intervals\n\n| Scene | Method | Complete | Collided runs |\n|---|---|---|---|\n");
    for s in scenes {
        for m in methods {
            if let Some(x) = find(sums, s, m) {
                out.push_str(&format!(
                    "| {s} | {m} | {}/{} [{:.2}, {:.2}] | {}/{} [{:.2}, {:.2}] |\n",
                    x.complete.count,
                    x.complete.of,
                    x.complete.lo,
                    x.complete.hi,
                    x.collided.count,
                    x.collided.of,
                    x.collided.lo,
                    x.collided.hi
                ));
            }
        }
    }
    out
}

/// `overview.md`: one row per scene, a column per method (complete of runs, collided runs,
/// runs that froze), then each method's totals over the scenes; the per-scene detail is in
/// `scenes/<scene>.md`.
pub fn overview_markdown(sums: &[Summary], scenes: &[String], methods: &[String]) -> String {
    let mut out = String::from(
        "## Every scene: complete / runs (collided runs, runs that froze)\n\n| Scene |",
    );
    for m in methods {
        let _ = write!(out, " {m} |");
    }
    out.push_str("\n|---|");
    for _ in methods {
        out.push_str("---|");
    }
    out.push('\n');
    for s in scenes {
        let _ = write!(out, "| {s} |");
        for m in methods {
            match find(sums, s, m) {
                Some(x) => {
                    let _ = write!(
                        out,
                        " {}/{} ({}, {}) |",
                        x.complete.count, x.runs, x.collided.count, x.social.froze.count
                    );
                }
                None => out.push_str(" - |"),
            }
        }
        out.push('\n');
    }
    out.push_str(
        "\n## Totals over the scenes\n\n| Method | Runs | Complete | Collided runs | TCC | Froze | Mean stopped (s) |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for m in methods {
        let rows: Vec<&Summary> = scenes.iter().filter_map(|s| find(sums, s, m)).collect();
        let runs: u64 = rows.iter().map(|x| x.runs).sum();
        let stopped: f64 = rows
            .iter()
            .filter(|x| x.social.stopped_time_s.n > 0)
            .map(|x| x.social.stopped_time_s.mean * x.social.stopped_time_s.n as f64)
            .sum();
        let stopped_n: u64 = rows.iter().map(|x| x.social.stopped_time_s.n).sum();
        let _ = writeln!(
            out,
            "| {m} | {runs} | {} | {} | {} | {} | {} |",
            rows.iter().map(|x| x.complete.count).sum::<u64>(),
            rows.iter().map(|x| x.collided.count).sum::<u64>(),
            rows.iter().map(|x| x.tcc).sum::<u64>(),
            rows.iter().map(|x| x.social.froze.count).sum::<u64>(),
            cell(
                if stopped_n > 0 {
                    stopped / stopped_n as f64
                } else {
                    f64::NAN
                },
                1
            ),
        );
    }
    out
}

/// `contacts.csv`: one row per contact of every run, in run order. `with` is `person` (`id` the
/// person's) or `wall` / `obstacle` (`id` its index in the scene). Person columns are empty for
/// static contacts; `people_limited` says whether the tracker was limiting the speed for a
/// person when the contact began.
pub fn contacts_csv(records: &[RunRecord]) -> String {
    let mut out = String::from(
        "scene,method,seed,start_s,end_s,with,id,speed_at_start_mps,samples,active_samples,person_speed_mps,bearing_deg,robot_closing_mps,person_closing_mps,people_limited\n",
    );
    for r in records {
        for c in &r.contacts {
            let (with, id) = match c.with {
                ContactWith::Person(id) => ("person", id),
                ContactWith::Static(StaticId::Wall(i)) => ("wall", i as u64),
                ContactWith::Static(StaticId::Obstacle(i)) => ("obstacle", i as u64),
            };
            let person = c.person.map_or_else(
                || ",,,".to_string(),
                |p| {
                    format!(
                        "{:.3},{:.1},{:.3},{:.3}",
                        p.person_speed_mps,
                        p.bearing_deg,
                        p.robot_closing_mps,
                        p.person_closing_mps
                    )
                },
            );
            let _ = writeln!(
                out,
                "{},\"{}\",{},{:.2},{:.2},{with},{id},{:.3},{},{},{person},{}",
                r.scene,
                r.method,
                r.seed,
                c.start_s,
                c.end_s,
                c.speed_at_start_mps,
                c.samples,
                c.active_samples,
                c.people_limited
            );
        }
    }
    out
}

/// One CSV row per scene and method, every metric, with a `best` column listing the metrics
/// in which that row is best for its scene.
pub fn csv(sums: &[Summary], scenes: &[String], methods: &[String]) -> String {
    let cols: Vec<&Column> = MAIN.iter().chain(EXTRA.iter()).collect();
    let mut out = String::from(
        "scene,method,runs,complete,complete_lo,complete_hi,mean_time_s,mean_distance_m,collided,collided_lo,collided_hi,tcc,min_person_distance_m,mean_min_person_distance_m,personal_intrusions,intimate_intrusions,planner_failures,control_cycles,mean_planning_ms,p99_planning_ms,path_efficiency,path_efficiency_lo,path_efficiency_hi,path_irregularity_radpm,min_ttc_s,rms_jerk_mps3,intimate_time_fraction,personal_time_fraction,stopped_time_s,stopped_time_s_lo,stopped_time_s_hi,froze,froze_lo,froze_hi,robot_initiated_contacts,person_initiated_contacts,best\n",
    );
    for s in scenes {
        let rows: Vec<&Summary> = methods.iter().filter_map(|m| find(sums, s, m)).collect();
        let marks: Vec<Vec<u8>> = cols
            .iter()
            .map(|c| {
                ranks(
                    &rows.iter().map(|x| (c.value)(x)).collect::<Vec<_>>(),
                    c.higher_better,
                )
            })
            .collect();
        for (ri, x) in rows.iter().enumerate() {
            let best: Vec<&str> = cols
                .iter()
                .zip(&marks)
                .filter(|(_, m)| m[ri] == 1)
                .map(|(c, _)| c.header)
                .collect();
            out.push_str(&format!(
                "{},\"{}\",{},{},{:.4},{:.4},{:.3},{:.3},{},{:.4},{:.4},{},{:.3},{:.3},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{:.3},{:.4},{:.4},{:.2},{:.2},{:.2},{},{:.4},{:.4},{},{},\"{}\"\n",
                x.scene,
                x.method,
                x.runs,
                x.complete.count,
                x.complete.lo,
                x.complete.hi,
                x.mean_time_s,
                x.mean_distance_m,
                x.collided.count,
                x.collided.lo,
                x.collided.hi,
                x.tcc,
                x.min_person_distance_m,
                x.mean_min_person_distance_m,
                x.personal_intrusions,
                x.intimate_intrusions,
                x.planner_failures,
                x.control_cycles,
                x.mean_planning_ms,
                x.p99_planning_ms,
                x.social.path_efficiency.mean,
                x.social.path_efficiency.lo,
                x.social.path_efficiency.hi,
                x.social.path_irregularity_radpm.mean,
                x.social.min_ttc_s.mean,
                x.social.rms_jerk_mps3.mean,
                x.social.intimate_time_fraction.mean,
                x.social.personal_time_fraction.mean,
                x.social.stopped_time_s.mean,
                x.social.stopped_time_s.lo,
                x.social.stopped_time_s.hi,
                x.social.froze.count,
                x.social.froze.lo,
                x.social.froze.hi,
                x.social.robot_initiated_contacts,
                x.social.person_initiated_contacts,
                best.join(";")
            ));
        }
    }
    out
}

/// Distinct colours for methods (and weights).
pub const PALETTE: [Rgb; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
];

fn rect(x0: f64, y0: f64, x1: f64, y1: f64, fill: Rgb) -> Shape {
    Shape::Polygon {
        points: vec![
            DVec2::new(x0, y0),
            DVec2::new(x1, y0),
            DVec2::new(x1, y1),
            DVec2::new(x0, y1),
        ],
        fill,
    }
}

/// A grouped bar chart (no text: the renderer has no fonts; the legend is in the Markdown):
/// one group per scene, one bar per method in `PALETTE` order, heights scaled to the largest
/// finite value; a thin grey baseline.
pub fn bar_chart(values: &[Vec<f64>]) -> Picture {
    let max = values
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let scale = if max > 0.0 { 10.0 / max } else { 0.0 };
    let methods = values.iter().map(Vec::len).max().unwrap_or(0);
    let group_w = methods as f64 + 1.0;
    let width = group_w * values.len() as f64 + 1.0;
    let mut p = Picture {
        min: DVec2::new(0.0, -0.5),
        max: DVec2::new(width, 10.5),
        shapes: vec![rect(0.0, -0.5, width, 10.5, [255, 255, 255])],
    };
    for (g, group) in values.iter().enumerate() {
        for (m, v) in group.iter().enumerate() {
            let x = 1.0 + g as f64 * group_w + m as f64;
            let h = if v.is_finite() {
                (v * scale).max(0.0)
            } else {
                0.0
            };
            p.shapes.push(rect(
                x,
                0.0,
                x + 0.85,
                h.max(0.02),
                PALETTE[m % PALETTE.len()],
            ));
        }
    }
    p.shapes.push(rect(0.0, -0.05, width, 0.0, [90, 90, 90]));
    p
}

/// Weights over time along a run: one step line per weight (`PALETTE` order), time on x
/// (1 unit per second), weight on y (scaled to the largest, at most 10 units tall).
pub fn weights_plot(actions: &[(f64, Vec<f64>)], end_s: f64) -> Picture {
    let n = actions.first().map_or(0, |(_, v)| v.len());
    let max = actions
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .fold(0.0f64, f64::max);
    let scale = if max > 0.0 { 10.0 / max } else { 0.0 };
    let end = end_s.max(actions.last().map_or(0.0, |(t, _)| *t)).max(1.0);
    let mut p = Picture {
        min: DVec2::new(-0.5, -0.5),
        max: DVec2::new(end + 0.5, 10.5),
        shapes: vec![rect(-0.5, -0.5, end + 0.5, 10.5, [255, 255, 255])],
    };
    for k in 0..n {
        let mut pts = Vec::new();
        for (i, (t, v)) in actions.iter().enumerate() {
            let y = v.get(k).copied().unwrap_or(0.0) * scale + 0.04 * k as f64;
            pts.push(DVec2::new(*t, y));
            let t_next = actions.get(i + 1).map_or(end, |(t, _)| *t);
            pts.push(DVec2::new(t_next, y));
        }
        p.shapes.push(Shape::Polyline {
            points: pts,
            width_m: 0.08,
            colour: PALETTE[k % PALETTE.len()],
        });
    }
    p.shapes
        .push(rect(-0.5, -0.05, end + 0.5, 0.0, [90, 90, 90]));
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{RunRecord, summarise};
    use swan_sim::sim::EpisodeMetrics;

    fn sum(method: &str, complete: bool, active: u64) -> Summary {
        let r = RunRecord {
            scene: "a".into(),
            method: method.into(),
            seed: 0,
            metrics: EpisodeMetrics {
                complete,
                time_s: 20.0,
                distance_m: 18.0,
                collided: active > 0,
                active_collisions: active,
                ..EpisodeMetrics::default()
            },
            planner_failures: 0,
            control_cycles: 1,
            planning_times_s: vec![0.001],
            wall_s: 0.0,
            contacts: Vec::new(),
            policy_silences: 0,
        };
        summarise("a", method, &[&r])
    }

    #[test]
    fn best_and_second_are_marked() {
        assert_eq!(ranks(&[3.0, 1.0, 2.0, 1.0], false), vec![0, 1, 2, 1]);
        assert_eq!(ranks(&[3.0, f64::NAN, 2.0], true), vec![1, 0, 2]);
        let sums = vec![sum("x", true, 5), sum("y", false, 0)];
        let md = markdown(&sums, &["a".into()], &["x".into(), "y".into()]);
        assert!(md.contains("| x | **1** |"), "{md}");
        assert!(
            md.contains("| y | <u>0</u> | - | - | **0** | **0** |"),
            "{md}"
        );
        let c = csv(&sums, &["a".into()], &["x".into(), "y".into()]);
        assert_eq!(c.lines().count(), 3);
        assert!(c.lines().nth(2).is_some_and(|l| l.ends_with("\"Colli. Runs;TCC;Personal intr.;Intimate intr.;Planner failures;Plan mean (ms);Plan p99 (ms)\"")), "{c}");
    }

    #[test]
    fn plots_rasterise() {
        let b = bar_chart(&[vec![1.0, 2.0], vec![f64::NAN, 0.5]]);
        assert!(b.rasterise(20.0).is_ok());
        let w = weights_plot(
            &[(0.0, vec![1.0; 5]), (3.0, vec![5.0, 1.0, 1.0, 1.0, 1.0])],
            10.0,
        );
        assert!(w.rasterise(20.0).is_ok());
    }

    #[test]
    fn contacts_csv_has_one_row_per_contact_and_empty_person_columns_for_walls() {
        use swan_sim::sim::ContactWith;
        use swan_sim::world::StaticId;
        use swan_stack::{ContactRecord, PersonContact};
        let mut r = RunRecord {
            scene: "a".into(),
            method: "ST(all=1)".into(),
            seed: 7,
            metrics: EpisodeMetrics::default(),
            planner_failures: 0,
            control_cycles: 1,
            planning_times_s: vec![],
            wall_s: 0.0,
            contacts: Vec::new(),
            policy_silences: 0,
        };
        r.contacts.push(ContactRecord {
            with: ContactWith::Person(3),
            start_s: 1.5,
            end_s: 1.74,
            speed_at_start_mps: 0.62,
            samples: 13,
            active_samples: 5,
            person: Some(PersonContact {
                person_speed_mps: 1.2,
                bearing_deg: -80.0,
                robot_closing_mps: 0.1,
                person_closing_mps: 1.15,
            }),
            people_limited: true,
        });
        r.contacts.push(ContactRecord {
            with: ContactWith::Static(StaticId::Obstacle(2)),
            start_s: 9.0,
            end_s: 9.0,
            speed_at_start_mps: 0.3,
            samples: 1,
            active_samples: 0,
            person: None,
            people_limited: false,
        });
        let c = contacts_csv(&[r]);
        let lines: Vec<&str> = c.lines().collect();
        assert_eq!(lines.len(), 3, "{c}");
        let n = lines[0].split(',').count();
        assert!(lines.iter().all(|l| l.split(',').count() == n), "{c}");
        assert_eq!(
            lines[1],
            "a,\"ST(all=1)\",7,1.50,1.74,person,3,0.620,13,5,1.200,-80.0,0.100,1.150,true"
        );
        assert_eq!(
            lines[2],
            "a,\"ST(all=1)\",7,9.00,9.00,obstacle,2,0.300,1,0,,,,,false"
        );
    }
}
