//! `docs/reference.md` must equal what the registry generates: a stale page would document
//! arguments, fields or codes lint no longer checks. Regenerate with
//! `BUMBLE_UPDATE_REFERENCE=1 cargo test -p bumble-bundle --test reference`.

use std::path::Path;

#[test]
fn committed_reference_is_fresh() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/reference.md");
    let fresh = bumble_bundle::reference::markdown();
    if std::env::var_os("BUMBLE_UPDATE_REFERENCE").is_some() {
        std::fs::write(&path, &fresh).expect("write docs/reference.md");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "docs/reference.md is stale: run `BUMBLE_UPDATE_REFERENCE=1 cargo test -p bumble-bundle --test reference`"
    );
}

#[test]
fn reference_names_every_generator_primitive_argument_and_code() {
    let page = bumble_bundle::reference::markdown();
    for g in bumble_bundle::registry::GENERATORS {
        assert!(page.contains(&format!("| `{}` |", g.name)), "{}", g.name);
        for f in g.fields {
            assert!(
                page.contains(&format!("`{}` — ", f.name)),
                "{}.{}",
                g.name,
                f.name
            );
        }
    }
    for p in bumble_bundle::registry::PRIMITIVES {
        assert!(page.contains(&format!("### `{}`", p.name)), "{}", p.name);
        for a in p.args {
            assert!(
                page.contains(&format!("| `{}` |", a.name)),
                "{}.{}",
                p.name,
                a.name
            );
        }
    }
    for (code, _) in bumble_bundle::diag::codes::ALL {
        assert!(page.contains(&format!("| `{code}` |")), "{code}");
    }
}
