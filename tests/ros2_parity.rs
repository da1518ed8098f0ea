//! Behaviour parity over ROS 2: a trial recorded in process with the oracle, replayed with
//! `--vlm replay:` against `bumble sim serve --ros2 --gsam` (the simulator standing in for the
//! robot: Nav2 with a costmap of the true obstacles, a Grounded-SAM endpoint) with the shipped
//! bundle's default `ros2:` settings, ends with the same executions (skill, parameters,
//! success) and shows the model the same words: every prompt the two runs wrote is the same text,
//! numbers aside, and every number within 5 cm (distances, map poses; headings within 0.05 rad around
//! the circle).
//!
//! `one_task_per_building` runs in CI (`.ci/run`, inside `unshare -n`); `full_sweep` is every
//! shipped task × seeds 1–3 (`TASKS=a,b` and `SEEDS=N` narrow or widen it). Either prints a
//! report — one row per trial, and for a divergence its first differing step — and fails on any
//! divergence. Both open DDS sockets: `#[ignore]`d, and elsewhere than a private network
//! namespace they say why and return.

mod common;

use common::bumble;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Instant;

/// How far two numbers of the same prompt may differ (metres, or radians).
const NUMBER_TOLERANCE: f64 = 0.05;

/// One trial's verdict.
struct Row {
    task: String,
    seed: u64,
    steps: usize,
    /// Prompts compared.
    prompts: usize,
    secs: f64,
    /// None: no divergence; else what differs first.
    divergence: Option<String>,
}

/// The text's tokens: runs of digits (with sign and point) as numbers, everything else as is.
fn tokens(text: &str) -> Vec<Result<f64, String>> {
    let mut out = Vec::new();
    let mut word = String::new();
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        let starts_number =
            c.is_ascii_digit() || (c == '-' && chars.peek().is_some_and(|n| n.is_ascii_digit()));
        if starts_number {
            if !word.is_empty() {
                out.push(Err(std::mem::take(&mut word)));
            }
            let mut n = String::from(c);
            while let Some(&d) = chars.peek() {
                if d.is_ascii_digit() || (d == '.' && !n.contains('.')) {
                    n.push(d);
                    chars.next();
                } else {
                    break;
                }
            }
            match n.trim_end_matches('.').parse::<f64>() {
                Ok(v) => out.push(Ok(v)),
                Err(_) => out.push(Err(n)),
            }
        } else {
            word.push(c);
        }
    }
    if !word.is_empty() {
        out.push(Err(word));
    }
    out
}

/// The first difference between two prompts, numbers within the tolerance; None when they agree.
fn prompt_difference(a: &str, b: &str) -> Option<String> {
    let (ta, tb) = (tokens(a), tokens(b));
    for (i, (x, y)) in ta.iter().zip(&tb).enumerate() {
        // an angle (a number followed by " rad") is compared around the circle: a heading of
        // 3.142 and one of -3.141 rad are 0.001 rad apart
        let angle = matches!(ta.get(i + 1), Some(Err(w)) if w.starts_with(" rad"));
        let same = match (x, y) {
            (Ok(p), Ok(q)) if angle => {
                let d = (p - q).rem_euclid(std::f64::consts::TAU);
                d.min(std::f64::consts::TAU - d) <= NUMBER_TOLERANCE + 1e-9
            }
            (Ok(p), Ok(q)) => (p - q).abs() <= NUMBER_TOLERANCE + 1e-9,
            (Err(p), Err(q)) => p == q,
            _ => false,
        };
        if !same {
            let context = |t: &[Result<f64, String>]| {
                t[i.saturating_sub(6)..(i + 4).min(t.len())]
                    .iter()
                    .map(|t| match t {
                        Ok(v) => v.to_string(),
                        Err(s) => s.clone(),
                    })
                    .collect::<String>()
                    .replace('\n', " ")
            };
            return Some(format!(
                "in process «{}» / over ROS 2 «{}»",
                context(&ta),
                context(&tb)
            ));
        }
    }
    (ta.len() != tb.len()).then(|| format!("{} vs {} tokens", ta.len(), tb.len()))
}

/// Every prompt file of a trace, by its path under `steps/`.
fn prompts(trace: &Path) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let Ok(steps) = std::fs::read_dir(trace.join("steps")) else {
        return out;
    };
    let mut dirs: Vec<PathBuf> = steps.flatten().map(|e| e.path()).collect();
    dirs.sort();
    for d in dirs {
        let Ok(files) = std::fs::read_dir(&d) else {
            continue;
        };
        let mut files: Vec<PathBuf> = files
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "txt"))
            .collect();
        files.sort();
        for f in files {
            let name = f
                .strip_prefix(trace)
                .map(|p| p.display().to_string())
                .unwrap_or_default();
            out.push((name, std::fs::read_to_string(&f).unwrap_or_default()));
        }
    }
    out
}

/// The first divergence between the in-process and the ROS 2 trace: decisions first, then the
/// prompts in step order.
fn divergence(in_process: &Path, over_ros: &Path) -> Option<String> {
    if let Err(e) = bumble_agent::compare_decisions(in_process, over_ros) {
        return Some(e);
    }
    let (a, b) = (prompts(in_process), prompts(over_ros));
    for ((na, ta), (nb, tb)) in a.iter().zip(&b) {
        if na != nb {
            return Some(format!("prompt {na} in process, {nb} over ROS 2"));
        }
        if let Some(d) = prompt_difference(ta, tb) {
            return Some(format!("{na}: {d}"));
        }
    }
    (a.len() != b.len()).then(|| format!("{} prompts in process, {} over ROS 2", a.len(), b.len()))
}

/// One task and seed both ways.
fn trial(tmp: &Path, task: &str, seed: u64, domain: u16) -> Row {
    let started = Instant::now();
    let dir = tmp.join(format!("{task}-s{seed}"));
    let (oracle, ros) = (dir.join("in-process"), dir.join("ros2"));
    let seed_s = seed.to_string();
    let args = ["--task-id", task, "--seed", &seed_s];
    let st = bumble()
        .args(["run", "--out"])
        .arg(&oracle)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .expect("run in process");
    let row = |divergence: Option<String>| Row {
        task: task.into(),
        seed,
        steps: common::journal(&oracle)
            .iter()
            .filter(|l| l["type"] == "execute")
            .count(),
        prompts: prompts(&ros).len().min(prompts(&oracle).len()),
        secs: started.elapsed().as_secs_f64(),
        divergence,
    };
    if st.code().is_none_or(|c| c > 1) {
        return row(Some(format!("the in-process trial did not run: {st}")));
    }
    // the robot over ROS 2 is told where it stands: the landmark the scene's seeded start chose
    let Some(start) = common::journal(&oracle)
        .iter()
        .find(|l| l["type"] == "observe")
        .and_then(|l| l["robot"]["nearest_landmark"].as_str().map(str::to_string))
    else {
        return row(Some("the in-process trial has no first observation".into()));
    };
    let (server, port) = match common::serve_ros2(&args, domain, &dir.join("serve.log")) {
        Ok(x) => x,
        Err(e) => return row(Some(e)),
    };
    let out = bumble()
        .args(["run", "--robot", "ros2", "--out"])
        .arg(&ros)
        .arg("--vlm")
        .arg(format!("replay:{}", oracle.display()))
        .args(["--perception", &format!("gsam@http://127.0.0.1:{port}")])
        .args(args)
        .args(["--start", &start])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .expect("run over ros2");
    drop(server);
    if out.status.code().is_none_or(|c| c > 1) {
        return row(Some(format!(
            "the ROS 2 trial did not finish ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )));
    }
    row(divergence(&oracle, &ros))
}

/// `domains` is the first of the 100 DDS domains the trials use in turn: the two tests of this
/// file may run at once (20… and 200…) and must not hear each other's robots.
fn sweep(tasks: &[String], seeds: &[u64], domains: u16) {
    if let Err(why) = bumble_ros::net::private_namespace() {
        eprintln!("{why}");
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let mut rows = Vec::new();
    let pairs = tasks
        .iter()
        .flat_map(|t| seeds.iter().map(move |&s| (t, s)));
    for (k, (task, seed)) in pairs.enumerate() {
        // trials run one after another (each server is gone before the next starts), so
        // the domains may come round again
        let domain = domains + (k % 100) as u16;
        let r = trial(tmp.path(), task, seed, domain);
        eprintln!(
            "{:<26} seed {}  {:>3} steps  {:>3} prompts  {:>6.1} s  {}",
            r.task,
            r.seed,
            r.steps,
            r.prompts,
            r.secs,
            r.divergence.as_deref().unwrap_or("same")
        );
        rows.push(r);
    }
    let diverged: Vec<&Row> = rows.iter().filter(|r| r.divergence.is_some()).collect();
    let report = format!(
        "in process vs over ROS 2 (sim serve --ros2, default ros2: settings): {} trial(s), {} prompts compared, {} diverged, {:.0} s\n{}",
        rows.len(),
        rows.iter().map(|r| r.prompts).sum::<usize>(),
        diverged.len(),
        rows.iter().map(|r| r.secs).sum::<f64>(),
        diverged
            .iter()
            .map(|r| format!(
                "  {} seed {}: {}",
                r.task,
                r.seed,
                r.divergence.as_deref().unwrap_or("")
            ))
            .collect::<Vec<_>>()
            .join("\n")
    );
    eprintln!("{report}");
    assert!(diverged.is_empty(), "{report}");
}

fn shipped_tasks() -> Vec<String> {
    let out = bumble().arg("tasks").output().expect("bumble tasks");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.contains("(building "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

/// CI: the diet-soda task of every building (elevator rides, table-top approaches, the cluttered
/// scenes' neighbours), seed 1.
#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn one_task_per_building() {
    sweep(
        &[
            "b1_diet_soda".to_string(),
            "b2_diet_soda".to_string(),
            "b3_diet_soda".to_string(),
        ],
        &[1],
        200,
    );
}

/// Every shipped task × seeds 1–3 (`TASKS=…`, `SEEDS=N`).
#[test]
#[ignore = "opens DDS sockets and takes long: run under unshare -n with --ignored full_sweep"]
fn full_sweep() {
    let tasks = match std::env::var("TASKS") {
        Ok(t) => t.split(',').map(|s| s.trim().to_string()).collect(),
        Err(_) => shipped_tasks(),
    };
    let n: u64 = std::env::var("SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    sweep(&tasks, &(1..=n).collect::<Vec<_>>(), 20);
}

#[test]
fn prompts_agree_within_five_centimetres_and_differ_beyond() {
    let a = "- 3: object 3, upper right of the view, 2.73 m away\nheading 1.372 rad";
    assert_eq!(
        prompt_difference(a, &a.replace("2.73", "2.76")),
        None,
        "3 cm apart"
    );
    let d = prompt_difference(a, &a.replace("2.73", "2.80")).expect("7 cm apart");
    assert!(d.contains("2.73") && d.contains("2.8"), "{d}");
    assert!(prompt_difference(a, &a.replace("right", "left")).is_some());
    assert!(prompt_difference(a, &a.replace("object 3", "object 4")).is_some());
    assert!(prompt_difference(a, &format!("{a} more")).is_some());
    assert_eq!(prompt_difference("x=-0.02 m", "x=0.01 m"), None);
    assert_eq!(
        prompt_difference("heading 3.142 rad", "heading -3.141 rad"),
        None
    );
    assert!(prompt_difference("heading 3.142 rad", "heading 0.3 rad").is_some());
    assert!(
        prompt_difference("x=3.142 m", "x=-3.141 m").is_some(),
        "metres do not wrap"
    );
}
