//! Finding the answer object in a model's text: fences, prose around it and braces inside
//! the reasoning string are all tolerated.

use serde_json::Value;

/// Finds the answer JSON object in model text.
///
/// Tries the whole text first; otherwise scans for balanced top-level `{…}` blocks (string
/// literals and escapes respected, so braces inside the reasoning do not count) and returns
/// the last one that parses as an object. The error says what was found instead.
pub fn extract_json(text: &str) -> Result<Value, String> {
    let trimmed = text.trim();
    if trimmed.is_empty() {
        return Err("the answer is empty: expected a JSON object".into());
    }
    if let Ok(v @ Value::Object(_)) = serde_json::from_str::<Value>(trimmed) {
        return Ok(v);
    }

    let (blocks, unclosed) = balanced_blocks(text);
    let mut last_err = None;
    for block in blocks.iter().rev() {
        match serde_json::from_str::<Value>(block) {
            Ok(v @ Value::Object(_)) => return Ok(v),
            Ok(_) => {}
            Err(e) => last_err = last_err.or(Some(e.to_string())),
        }
    }

    // A stray `{` in the prose can swallow the real object into an unbalanced block; try
    // every `{` as a start and keep the last object that parses (skipping nested starts).
    let mut found = None;
    let mut resume = 0;
    for (i, _) in text.char_indices().filter(|&(_, c)| c == '{') {
        if i < resume {
            continue;
        }
        let mut stream = serde_json::Deserializer::from_str(&text[i..]).into_iter::<Value>();
        if let Some(Ok(v @ Value::Object(_))) = stream.next() {
            resume = i + stream.byte_offset();
            found = Some(v);
        }
    }
    if let Some(v) = found {
        return Ok(v);
    }

    let excerpt = excerpt(trimmed);
    Err(match (blocks.len(), unclosed, last_err) {
        (_, Some(at), _) if blocks.is_empty() => format!(
            "the JSON object starting at byte {at} is never closed (truncated answer?): {excerpt}"
        ),
        (0, _, _) => format!("no JSON object found in the answer: {excerpt}"),
        (n, _, Some(e)) => {
            format!("found {n} {{…}} block(s) but none is a valid JSON object ({e}): {excerpt}")
        }
        (n, _, None) => format!("found {n} {{…}} block(s) but none is a JSON object: {excerpt}"),
    })
}

/// Top-level balanced `{…}` blocks, and the start of an unclosed one at the end, if any.
fn balanced_blocks(text: &str) -> (Vec<&str>, Option<usize>) {
    let bytes = text.as_bytes();
    let mut blocks = Vec::new();
    let (mut depth, mut start, mut in_string, mut escaped) = (0usize, 0usize, false, false);
    for (i, &b) in bytes.iter().enumerate() {
        if depth == 0 {
            if b == b'{' {
                depth = 1;
                start = i;
                in_string = false;
                escaped = false;
            }
            continue;
        }
        if in_string {
            if escaped {
                escaped = false;
            } else if b == b'\\' {
                escaped = true;
            } else if b == b'"' {
                in_string = false;
            }
            continue;
        }
        match b {
            b'"' => in_string = true,
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    blocks.push(&text[start..=i]);
                }
            }
            _ => {}
        }
    }
    (blocks, (depth > 0).then_some(start))
}

/// The first 200 characters of a text, for error messages.
/// Secrets are redacted before the cut, so a key straddling it never leaves a prefix behind.
pub(crate) fn excerpt(text: &str) -> String {
    const MAX: usize = 200;
    let out = bumble_core::secrets::redacted_excerpt(text, MAX);
    format!("`{}`", out.replace('\n', "\\n"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn plain_object() {
        assert_eq!(extract_json(r#" {"a": 1} "#), Ok(json!({"a": 1})));
    }

    #[test]
    fn fenced_with_prose_around() {
        let text = "Sure! Here is my answer:\n```json\n{\"subtask\": \"go\", \"skill_name\": \"goto\"}\n```\nHope that helps.";
        assert_eq!(
            extract_json(text),
            Ok(json!({"subtask": "go", "skill_name": "goto"}))
        );
    }

    #[test]
    fn braces_and_escaped_quotes_inside_strings() {
        let text =
            r#"{"reasoning": "the set {a, b} and a \"quoted }\" brace", "skill_name": "pick"}"#;
        let v = extract_json(&format!("Answer: {text} done")).expect("parse");
        assert_eq!(v["skill_name"], "pick");
        assert_eq!(v["reasoning"], "the set {a, b} and a \"quoted }\" brace");
    }

    #[test]
    fn prefers_the_last_complete_object() {
        let text = r#"Example: {"skill_name": "example"}. My answer: {"skill_name": "goto"}"#;
        assert_eq!(extract_json(text).expect("parse")["skill_name"], "goto");
    }

    #[test]
    fn stray_brace_in_prose_does_not_hide_the_answer() {
        let text = r#"I use { to open. {"skill_name": "done"}"#;
        assert_eq!(extract_json(text).expect("parse")["skill_name"], "done");
    }

    #[test]
    fn clear_errors() {
        assert!(extract_json("").expect_err("empty").contains("empty"));
        assert!(
            extract_json("no json here")
                .expect_err("none")
                .contains("no JSON object")
        );
        let e = extract_json(r#"{"reasoning": "I will"#).expect_err("truncated");
        assert!(e.contains("never closed"), "{e}");
        let e = extract_json("{not json}").expect_err("invalid");
        assert!(e.contains("none is a valid JSON object"), "{e}");
    }
}
