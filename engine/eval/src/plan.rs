//! From a suite to the list of trials it means. The expansion is deterministic and documented:
//! for every row, every variant and every seed (in the suite's order), seed number `k` (its
//! position, from 0) runs task `tasks[k mod len]`; with `instructions: cycle` it runs
//! instruction variant `(k div len) mod n`, with `all` every instruction, with `first` the
//! first. The plan is written to `DIR/plan.json` before the first trial starts, so a resumed
//! evaluation runs exactly the trials the first run planned.

use bumble_bundle::Bundle;
use bumble_bundle::suite::{InstructionPolicy, Perturbations, Suite};
use serde::{Deserialize, Serialize};

/// One trial of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialPlan {
    /// Unique id, also the trace folder name under `DIR/trials/`.
    pub id: String,
    /// The row id.
    pub row: String,
    /// The row's label in tables.
    pub row_label: String,
    /// Task id.
    pub task: String,
    /// Building of the task.
    pub building: String,
    /// Index of the instruction variant.
    pub instruction_index: usize,
    /// The instruction text.
    pub instruction: String,
    /// Decision variant (`bumble`, `come`, …).
    pub variant: String,
    /// Seed.
    pub seed: u64,
    /// Step budget.
    pub max_steps: u32,
    /// Wall-clock limit, seconds.
    pub timeout_secs: Option<f64>,
    /// Scene perturbations.
    pub perturbations: Perturbations,
}

/// What the command line overrides in a suite.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--variants a,b`.
    pub variants: Option<Vec<String>>,
    /// `--seeds 1..N`.
    pub seeds: Option<Vec<u64>>,
}

/// Expands a checked suite into trials. Errors name what is missing.
pub fn expand(bundle: &Bundle, suite: &Suite, over: &Overrides) -> Result<Vec<TrialPlan>, String> {
    let variants: Vec<String> = match &over.variants {
        Some(v) => v.clone(),
        None => suite.variants.iter().map(|v| v.value.clone()).collect(),
    };
    for v in &variants {
        if bundle.variant(v).is_none() {
            let known: Vec<&str> = bundle
                .manifest
                .variants
                .keys()
                .map(String::as_str)
                .collect();
            return Err(format!(
                "unknown variant `{v}`; variants in bumble.yaml: {}",
                known.join(", ")
            ));
        }
    }
    if variants.is_empty() {
        return Err("no variants to run".into());
    }
    let seeds = match &over.seeds {
        Some(s) => s.clone(),
        None => suite.seeds()?,
    };
    if seeds.is_empty() {
        return Err("no seeds to run".into());
    }
    let default_steps = bundle.manifest.defaults.max_steps;
    let mut out = Vec::new();
    for row in &suite.rows {
        let perturbations = match &row.perturbations {
            Some(p) => suite.perturbations.overlaid(p),
            None => suite.perturbations.clone(),
        };
        for variant in &variants {
            for (k, seed) in seeds.iter().enumerate() {
                let task_id = &row.tasks[k % row.tasks.len()].value;
                let (bb, task) = bundle
                    .task(task_id)
                    .ok_or_else(|| format!("row `{}`: unknown task `{task_id}`", row.id.value))?;
                let n = task.instructions.len().max(1);
                let indices: Vec<usize> = match row.instructions {
                    InstructionPolicy::Cycle => vec![(k / row.tasks.len()) % n],
                    InstructionPolicy::All => (0..n).collect(),
                    InstructionPolicy::First => vec![0],
                };
                for i in indices {
                    let instruction = task.instructions.get(i).cloned().ok_or_else(|| {
                        format!("task `{task_id}` has no instruction variant {i}")
                    })?;
                    out.push(TrialPlan {
                        id: format!("{}-{task_id}-i{i}-{variant}-s{seed}", row.id.value),
                        row: row.id.value.clone(),
                        row_label: row.label(),
                        task: task_id.clone(),
                        building: bb.config.name.value.clone(),
                        instruction_index: i,
                        instruction,
                        variant: variant.clone(),
                        seed: *seed,
                        max_steps: row
                            .max_steps
                            .or(suite.max_steps)
                            .or(task.max_steps)
                            .unwrap_or(default_steps),
                        timeout_secs: suite.timeout_secs,
                        perturbations: perturbations.clone(),
                    });
                }
            }
        }
    }
    let mut ids = std::collections::BTreeSet::new();
    for t in &out {
        if !ids.insert(t.id.clone()) {
            return Err(format!(
                "trial `{}` is planned twice (a row lists the same task twice?)",
                t.id
            ));
        }
    }
    Ok(out)
}
