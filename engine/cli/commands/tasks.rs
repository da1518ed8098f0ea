//! `bumble tasks`: the bundle's tasks, buildings and instruction variants.

use crate::cli::Format;
use serde::Serialize;
use std::path::Path;
use std::process::ExitCode;

/// One row of the listing.
#[derive(Debug, Serialize)]
pub struct TaskRow {
    /// Task id.
    pub id: String,
    /// Building.
    pub building: String,
    /// Scene.
    pub scene: String,
    /// Instruction variants, by index.
    pub instructions: Vec<String>,
}

/// Lists tasks.
pub fn run(bundle: &Path, building: Option<&str>, format: Format) -> anyhow::Result<ExitCode> {
    let b = super::load_bundle(bundle)?;
    if let Some(name) = building {
        b.building(name)?;
    }
    let rows: Vec<TaskRow> = b
        .buildings
        .iter()
        .filter(|(n, _)| building.is_none_or(|want| want == n.as_str()))
        .flat_map(|(n, bb)| {
            bb.tasks.iter().map(move |t| TaskRow {
                id: t.id.value.clone(),
                building: n.clone(),
                scene: t.scene.value.clone(),
                instructions: t.instructions.clone(),
            })
        })
        .collect();
    match format {
        Format::Json => crate::term::json(&serde_json::to_value(&rows)?),
        Format::Human => {
            for r in &rows {
                crate::term::out(&format!(
                    "{}  (building {}, scene {})",
                    r.id, r.building, r.scene
                ));
                for (i, ins) in r.instructions.iter().enumerate() {
                    crate::term::out(&format!("  [{i}] {ins}"));
                }
            }
            if rows.is_empty() {
                crate::term::out("no tasks");
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
