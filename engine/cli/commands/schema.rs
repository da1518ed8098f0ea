//! `bumble schema`: the JSON Schemas generated from the config types.

use bumble_bundle::schema::{KINDS, schema_json};
use std::path::Path;
use std::process::ExitCode;

/// Prints one kind's schema, all of them, or writes them to a folder.
pub fn run(kind: Option<&str>, write: Option<&Path>) -> anyhow::Result<ExitCode> {
    if let Some(dir) = write {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot create `{}`: {e}", dir.display()))?;
        for (k, _) in KINDS {
            let path = dir.join(format!("{k}.schema.json"));
            let text = schema_json(k).ok_or_else(|| anyhow::anyhow!("no schema for {k}"))?;
            std::fs::write(&path, text)
                .map_err(|e| anyhow::anyhow!("cannot write `{}`: {e}", path.display()))?;
            crate::term::out(&format!("wrote {}", path.display()));
        }
        return Ok(ExitCode::SUCCESS);
    }
    match kind {
        Some(k) => match schema_json(k) {
            Some(s) => {
                crate::term::raw(&s);
                Ok(ExitCode::SUCCESS)
            }
            None => {
                let kinds: Vec<&str> = KINDS.iter().map(|(k, _)| *k).collect();
                crate::term::err(&format!(
                    "error: unknown config kind `{k}`; kinds: {}{}",
                    kinds.join(", "),
                    crate::term::did_you_mean(k, kinds.iter().copied())
                ));
                Ok(ExitCode::from(2))
            }
        },
        None => {
            let mut all = serde_json::Map::new();
            for (k, _) in KINDS {
                if let Some(s) = schema_json(k) {
                    all.insert((*k).to_string(), serde_json::from_str(&s)?);
                }
            }
            crate::term::raw(&serde_json::to_string_pretty(&all)?);
            Ok(ExitCode::SUCCESS)
        }
    }
}
