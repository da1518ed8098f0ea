//! The README's commands run as written. Every `cargo run … -- ARGS` line of its `sh` blocks is
//! extracted; the offline ones run in order (later ones read what earlier ones wrote, e.g.
//! `replay out/…`) with the built binary, in a copy of the shipped bundle, and must exit as a
//! user would expect. The others are named with the reason they cannot run here (a key and the
//! network, a robot over DDS, a server that runs until stopped), and those reasons are checked
//! against the command so that a new offline command cannot hide among them. The paper-sized
//! ones run in the ignored test `readme_commands_paper_sized`.

mod common;

use common::{bumble, copy_dir, root};
use std::path::Path;

/// One command of the README: its line and its arguments after `cargo run … --`.
#[derive(Debug, Clone)]
struct Command {
    line: usize,
    args: Vec<String>,
}

impl Command {
    fn has(&self, a: &str) -> bool {
        self.args.iter().any(|x| x == a)
    }

    fn value(&self, flag: &str) -> Option<&str> {
        let i = self.args.iter().position(|x| x == flag)?;
        self.args.get(i + 1).map(String::as_str)
    }

    fn text(&self) -> String {
        format!("README.md:{}: bumble {}", self.line, self.args.join(" "))
    }
}

/// Why a command does not run in this test, or None when it does.
fn skip_reason(c: &Command) -> Option<&'static str> {
    let paid = c.value("--vlm").is_some_and(|v| {
        ["openai:", "anthropic:", "gemini:"]
            .iter()
            .any(|p| v.starts_with(p))
    });
    // a dry run names a real VLM only to price it: it sends nothing and runs here
    if paid && !c.has("--dry-run") {
        return Some("a real VLM: a key and the network");
    }
    if c.value("--robot") == Some("ros2")
        || (c.args.first().is_some_and(|a| a == "sim") && c.has("serve"))
    {
        return Some("ROS 2: DDS multicast (tests/ros2_e2e.rs runs it in a private namespace)");
    }
    if c.has("--ui") {
        return Some("the console serves until stopped (tests/console_*.rs drive it)");
    }
    if c.args.iter().any(|a| a.starts_with("~/")) {
        return Some(
            "the user's own files (tests/guide_bringup.rs runs building init on real maps)",
        );
    }
    None
}

/// Paper-sized: minutes of work, left to the ignored test.
fn paper_sized(c: &Command) -> bool {
    c.value("--suite") == Some("paper")
}

/// Splits a shell line into words: double and single quotes, backslash escapes; stops at an
/// unquoted `#` that starts a word (a comment).
fn shell_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word: Option<String> = None;
    let mut chars = line.chars();
    let mut quote: Option<char> = None;
    while let Some(ch) = chars.next() {
        match (quote, ch) {
            (Some(q), c) if c == q => quote = None,
            (Some('"'), '\\') => {
                if let Some(n) = chars.next() {
                    word.get_or_insert_with(String::new).push(n);
                }
            }
            (Some(_), c) => word.get_or_insert_with(String::new).push(c),
            (None, '"' | '\'') => {
                quote = Some(ch);
                word.get_or_insert_with(String::new);
            }
            (None, '#') if word.is_none() => break,
            (None, c) if c.is_whitespace() => words.extend(word.take()),
            (None, c) => word.get_or_insert_with(String::new).push(c),
        }
    }
    words.extend(word);
    words
}

/// Every `cargo run` command in the README's `sh` blocks, with `\` continuations joined.
fn readme_commands(readme: &str) -> Vec<Command> {
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut pending: Option<(usize, String)> = None;
    for (i, raw) in readme.lines().enumerate() {
        let line = raw.trim();
        if line.starts_with("```") {
            in_sh = line == "```sh" || line == "```bash";
            continue;
        }
        if !in_sh {
            continue;
        }
        let (start, mut text) = match pending.take() {
            Some((start, mut text)) => {
                text.push(' ');
                text.push_str(line);
                (start, text)
            }
            None if line.starts_with("cargo run") => (i + 1, line.to_string()),
            None => continue,
        };
        if text.ends_with('\\') {
            text.pop();
            pending = Some((start, text));
            continue;
        }
        let words = shell_words(&text);
        let Some(dashes) = words.iter().position(|w| w == "--") else {
            panic!("README.md:{start}: `cargo run` without `--`: {text}");
        };
        out.push(Command {
            line: start,
            args: words[dashes + 1..].to_vec(),
        });
    }
    out
}

/// Copies what a bundle is (and what the README's commands read) into `dir`.
fn bundle_copy(dir: &Path) {
    for entry in ["skills.d", "prompts.d", "buildings.d", "evals.d", "schemas"] {
        copy_dir(&root().join(entry), &dir.join(entry));
    }
    std::fs::copy(root().join("bumble.yaml"), dir.join("bumble.yaml")).expect("bumble.yaml");
}

/// The exit codes a command may end with: a trial of a variant that is meant to fail sometimes
/// (`come` under clutter and NaN depth, a decider that errs on purpose) may exit 1; nothing may
/// be a usage (2) or infrastructure (3) error.
fn allowed_exit(c: &Command) -> &'static [i32] {
    let may_fail = c.args.first().is_some_and(|a| a == "run")
        && (c.value("--variant") == Some("come")
            || c.value("--vlm").is_some_and(|v| v.starts_with("noisy:")));
    if may_fail { &[0, 1] } else { &[0] }
}

fn run_all(commands: &[Command], dir: &Path) {
    for c in commands {
        let out = bumble()
            .args(&c.args)
            .current_dir(dir)
            .env_remove("OPENAI_API_KEY")
            .env_remove("ANTHROPIC_API_KEY")
            .env_remove("GEMINI_API_KEY")
            .output()
            .expect("run bumble");
        let code = out.status.code().unwrap_or(-1);
        assert!(
            allowed_exit(c).contains(&code),
            "{} exited {code}\nstdout:\n{}\nstderr:\n{}",
            c.text(),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        eprintln!("ok ({code}): {}", c.text());
    }
}

fn commands() -> Vec<Command> {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    readme_commands(&readme)
}

#[test]
fn readme_offline_commands_run_as_written() {
    let all = commands();
    assert!(
        all.len() >= 20,
        "found only {} commands: {all:?}",
        all.len()
    );
    // the main job of the first lines is one of them
    assert!(
        all[0].line <= 6 && all[0].args.first().is_some_and(|a| a == "run"),
        "{:?}",
        all[0]
    );
    // what a skipped command writes (its --out) cannot be read by a later one either
    let mut unwritten: Vec<String> = Vec::new();
    let mut offline: Vec<Command> = Vec::new();
    for c in &all {
        let reason = skip_reason(c).or_else(|| {
            c.args
                .iter()
                .any(|a| unwritten.contains(a))
                .then_some("reads what a command that does not run here writes")
        });
        match reason {
            Some(why) => {
                eprintln!("not here ({why}): {}", c.text());
                unwritten.extend(c.value("--out").map(String::from));
            }
            None if paper_sized(c) => unwritten.extend(c.value("--out").map(String::from)),
            None => offline.push(c.clone()),
        }
    }
    // what must be among the offline ones: lint, a trial, replay, the memory flag, the smoke eval
    for needed in [
        "lint", "run", "replay", "report", "memory", "eval", "route", "map", "tasks",
    ] {
        assert!(
            offline
                .iter()
                .any(|c| c.args.first().is_some_and(|a| a == needed)),
            "no offline `{needed}` command found in the README"
        );
    }
    let dir = tempfile::tempdir().expect("tmp");
    bundle_copy(dir.path());
    // `run --resume` of a trial that ended says there is nothing to resume (exit 2): the README
    // means a killed one, so the resume commands run on a trial killed in its first steps
    let (resume, rest): (Vec<Command>, Vec<Command>) = offline
        .into_iter()
        .partition(|c| c.args.first().is_some_and(|a| a == "run") && c.value("--resume").is_some());
    run_all(&rest, dir.path());
    for c in &resume {
        let trace = dir.path().join(c.value("--resume").unwrap_or_default());
        let journal = trace.join("journal.jsonl");
        let text = std::fs::read_to_string(&journal).unwrap_or_else(|e| {
            let have: Vec<_> = std::fs::read_dir(dir.path().join("out"))
                .map(|d| d.flatten().map(|e| e.file_name()).collect())
                .unwrap_or_default();
            panic!("{}: {e} (out/ holds {have:?})", journal.display())
        });
        // the trial as a kill after its third step leaves it: the journal up to that step
        let mut kept = String::new();
        for line in text.lines() {
            let v: serde_json::Value = serde_json::from_str(line).expect("journal line");
            if v["step"].as_u64().is_some_and(|s| s > 3) || v["type"] == "end" {
                break;
            }
            kept.push_str(line);
            kept.push('\n');
        }
        std::fs::write(&journal, kept).expect("cut the journal");
    }
    run_all(&resume, dir.path());
}

#[test]
#[ignore = "paper-sized: minutes per command (eval --suite paper, dataset build --suite paper)"]
fn readme_commands_paper_sized() {
    let all = commands();
    let paper: Vec<Command> = all
        .into_iter()
        .filter(|c| skip_reason(c).is_none() && paper_sized(c))
        .collect();
    assert!(!paper.is_empty());
    let dir = tempfile::tempdir().expect("tmp");
    bundle_copy(dir.path());
    run_all(&paper, dir.path());
}

#[test]
fn shell_words_split_like_sh() {
    assert_eq!(
        shell_words(r#"cargo run -- run --task "Bring me \"it\"" --seed 3   # a comment"#),
        [
            "cargo",
            "run",
            "--",
            "run",
            "--task",
            "Bring me \"it\"",
            "--seed",
            "3"
        ]
    );
    assert_eq!(shell_words("a 'b c' d#e"), ["a", "b c", "d#e"]);
}
