//! Secrets (API keys) that must never be written anywhere: a process-wide set that every
//! writer — the VLM providers' errors and answers, the journal, prompts, the report, the
//! terminal and the log — passes its text through before it truncates or writes it.
//!
//! Redaction comes before any truncation, so a key that straddles an excerpt's cut is still
//! replaced whole (a cut first would leave a prefix of the key behind).

use std::borrow::Cow;
use std::sync::{LazyLock, RwLock};

/// What a redacted secret is replaced with.
pub const REDACTED: &str = "[redacted]";

/// Secrets shorter than this are not registered: replacing two-letter strings everywhere would
/// garble text and protect nothing.
pub const MIN_SECRET_LEN: usize = 8;

static SECRETS: LazyLock<RwLock<Vec<String>>> = LazyLock::new(|| RwLock::new(Vec::new()));

/// Registers a secret for redaction for the rest of the process (idempotent; surrounding
/// whitespace is ignored; values shorter than [`MIN_SECRET_LEN`] are ignored).
pub fn register(secret: &str) {
    let secret = secret.trim();
    if secret.len() < MIN_SECRET_LEN {
        return;
    }
    if let Ok(mut set) = SECRETS.write()
        && !set.iter().any(|s| s == secret)
    {
        set.push(secret.to_string());
        // Longest first, so a key that contains another is replaced whole.
        set.sort_by_key(|s| std::cmp::Reverse(s.len()));
    }
}

/// True when at least one secret is registered.
pub fn any() -> bool {
    SECRETS.read().map(|s| !s.is_empty()).unwrap_or(false)
}

/// `text` with every registered secret replaced by [`REDACTED`] (borrowed when there is none).
pub fn redact(text: &str) -> Cow<'_, str> {
    let Ok(set) = SECRETS.read() else {
        return Cow::Borrowed(text);
    };
    let mut out: Cow<'_, str> = Cow::Borrowed(text);
    for secret in set.iter() {
        if out.contains(secret.as_str()) {
            out = Cow::Owned(out.replace(secret.as_str(), REDACTED));
        }
    }
    out
}

/// Redacts every string (keys included) of a JSON value in place.
pub fn redact_json(value: &mut serde_json::Value) {
    if !any() {
        return;
    }
    match value {
        serde_json::Value::String(s) => {
            if let Cow::Owned(r) = redact(s) {
                *s = r;
            }
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(redact_json),
        serde_json::Value::Object(map) => {
            let keys: Vec<String> = map.keys().cloned().collect();
            for key in keys {
                let Some(mut v) = map.remove(&key) else {
                    continue;
                };
                redact_json(&mut v);
                map.insert(redact(&key).into_owned(), v);
            }
        }
        _ => {}
    }
}

/// Redacts, then keeps at most `max_chars` characters (adding `…` when cut): the one way to
/// make an excerpt of text that may hold a secret.
pub fn redacted_excerpt(text: &str, max_chars: usize) -> String {
    let clean = redact(text);
    let mut out: String = clean.chars().take(max_chars).collect();
    if clean.chars().nth(max_chars).is_some() {
        out.push('…');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn redacts_before_cutting_and_in_json() {
        register("sk-test-secrets-module-0123456789");
        register("short");
        let key = "sk-test-secrets-module-0123456789";
        for at in 0..40 {
            let text = format!("{}{key} tail", "x".repeat(at));
            let e = redacted_excerpt(&text, 30);
            assert!(!e.contains("sk-test-secrets"), "{e}");
            assert!(!e.contains("0123"), "{e}");
        }
        assert_eq!(redact("short stays"), "short stays");
        let mut v = serde_json::json!({"a": [format!("Bearer {key}")], key: 1});
        redact_json(&mut v);
        let text = v.to_string();
        assert!(!text.contains(key), "{text}");
        assert!(text.contains(REDACTED), "{text}");
    }
}
