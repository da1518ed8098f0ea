//! The committed JSON Schemas in `schemas/` must equal what the types generate: a stale schema
//! would make editors accept configs the loader rejects. Regenerate with
//! `BUMBLE_UPDATE_SCHEMAS=1 cargo test -p bumble-bundle --test schemas` (or `bumble schema`).

use bumble_bundle::schema::{KINDS, schema_json};
use std::path::Path;

#[test]
fn committed_schemas_are_fresh() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../schemas");
    let update = std::env::var_os("BUMBLE_UPDATE_SCHEMAS").is_some();
    let mut stale = Vec::new();
    for (kind, _) in KINDS {
        let fresh = schema_json(kind).expect("known kind");
        let path = dir.join(format!("{kind}.schema.json"));
        if update {
            std::fs::create_dir_all(&dir).expect("mkdir schemas");
            std::fs::write(&path, &fresh).expect("write schema");
        } else if std::fs::read_to_string(&path).ok().as_deref() != Some(fresh.as_str()) {
            stale.push(path.display().to_string());
        }
    }
    assert!(
        stale.is_empty(),
        "stale schemas (run `BUMBLE_UPDATE_SCHEMAS=1 cargo test -p bumble-bundle --test schemas`): {stale:?}"
    );
}

#[test]
fn schemas_describe_the_keys() {
    let skill: serde_json::Value =
        serde_json::from_str(&schema_json("skill").expect("skill")).expect("json");
    let props = skill["properties"].as_object().expect("properties");
    for key in ["name", "description", "parameters", "guards", "executor"] {
        assert!(props.contains_key(key), "skill schema lacks {key}");
    }
    assert_eq!(
        skill["additionalProperties"],
        serde_json::Value::Bool(false),
        "unknown keys must be rejected by editors too"
    );
    assert!(schema_json("nope").is_none());
}
