//! JSON Schemas of every config kind, generated from the types (schemars), so editors check
//! configs while typing (`# yaml-language-server: $schema=…`). Committed copies live in
//! `schemas/`; a test fails when they are stale.

use crate::model;

/// Every config kind with a schema: (kind name, file it describes).
pub const KINDS: &[(&str, &str)] = &[
    ("manifest", "bumble.yaml"),
    ("skill", "skills.d/*.yaml"),
    ("building", "buildings.d/<id>/building.yaml"),
    ("layout", "buildings.d/<id>/layout.yaml"),
    ("scene", "buildings.d/<id>/scenes/*.yaml"),
    ("tasks", "buildings.d/<id>/tasks/*.yaml"),
    ("memory", "memory.d/*.yaml"),
    ("eval", "evals.d/*.yaml"),
];

/// The JSON Schema of a kind, pretty-printed, or `None` for an unknown kind.
pub fn schema_json(kind: &str) -> Option<String> {
    let schema = match kind {
        "manifest" => schemars::schema_for!(model::Manifest),
        "skill" => schemars::schema_for!(model::Skill),
        "building" => schemars::schema_for!(model::Building),
        "layout" => schemars::schema_for!(crate::layout::BuildingLayout),
        "scene" => schemars::schema_for!(model::Scene),
        "tasks" => schemars::schema_for!(model::TaskFile),
        "memory" => schemars::schema_for!(model::MemoryEntry),
        "eval" => schemars::schema_for!(crate::suite::Suite),
        _ => return None,
    };
    serde_json::to_string_pretty(&schema).ok().map(|s| s + "\n")
}
