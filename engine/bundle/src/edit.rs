//! Edits of a config file's text that keep what a person wrote: comments, blank lines, the
//! order and style of entries. A command that changes a file the user also edits by hand
//! (`bumble landmarks capture --here` adds a landmark to building.yaml) inserts lines rather
//! than re-serialising the file, then parses the result as the loader does to prove it still
//! means what it meant, plus the one change.

use crate::model::Building;

/// A landmark to add to a building.yaml.
#[derive(Debug, Clone, PartialEq)]
pub struct NewLandmark {
    /// Its id (letters, digits, `_`, `-`; a letter first).
    pub id: String,
    /// Its floor.
    pub floor: i32,
    /// `[x_m, y_m, yaw_rad]` in the floor's map frame.
    pub pose: [f64; 3],
    /// Its goal image, relative to the building folder.
    pub image: String,
    /// The room it is in.
    pub room: Option<String>,
}

/// Whether `id` may name a new landmark: letters, digits, `_` and `-`, a letter first (it
/// becomes the image's file name and is typed on command lines).
pub fn check_landmark_id(id: &str) -> Result<(), String> {
    let mut chars = id.chars();
    match chars.next() {
        None => return Err("is empty".into()),
        Some(c) if !c.is_ascii_alphabetic() => {
            return Err(format!("starts with `{c}`, not a letter"));
        }
        Some(_) => {}
    }
    match chars.find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-')) {
        Some(c) => Err(format!(
            "has the character `{c}` (use letters, digits, `_`, `-`)"
        )),
        None => Ok(()),
    }
}

/// `text` (a building.yaml) with `l` appended to its `landmarks:` list, in the style of the
/// entries already there (one `{ … }` line each, or block mappings), after the last one and
/// before whatever follows (comments and blank lines before the next key stay where they
/// are). The result is parsed as the loader parses building.yaml: it must hold every landmark
/// it held, in order, and then `l`. Errors say what stops the edit.
pub fn add_landmark(text: &str, l: &NewLandmark) -> Result<String, String> {
    check_landmark_id(&l.id).map_err(|e| format!("landmark id `{}` {e}", l.id))?;
    let before: Building =
        serde_saphyr::from_str(text).map_err(|e| format!("building.yaml does not parse: {e}"))?;
    if before.landmarks.iter().any(|x| x.id.value == l.id) {
        return Err(format!("building.yaml already has a landmark `{}`", l.id));
    }
    let lines: Vec<&str> = text.lines().collect();
    let key = lines
        .iter()
        .position(|s| top_level_key(s) == Some("landmarks"))
        .ok_or("building.yaml has no top-level `landmarks:` key")?;
    let rest = lines[key]["landmarks:".len()..].trim();
    let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    if let Some(after) = rest.strip_prefix("[]") {
        // an empty flow list: the first entry, in the one-line style
        let comment = after.trim();
        out[key] = if comment.is_empty() {
            "landmarks:".into()
        } else {
            format!("landmarks: {comment}")
        };
        out.insert(key + 1, flow_entry("  ", l));
    } else if !(rest.is_empty() || rest.starts_with('#')) {
        return Err(
            "`landmarks:` is written as a flow list on one line; write it as a block list (`- { id: … }` per line) to add to it"
                .into(),
        );
    } else {
        // the list runs until the next line at column 0 that is not an item, a comment or blank
        let end = (key + 1..lines.len())
            .find(|&i| {
                let s = lines[i];
                !(s.trim().is_empty()
                    || s.trim_start().starts_with('#')
                    || s.starts_with(' ')
                    || s.starts_with('\t')
                    || s.starts_with('-'))
            })
            .unwrap_or(lines.len());
        let last = (key + 1..end)
            .rev()
            .find(|&i| {
                let t = lines[i].trim();
                !(t.is_empty() || t.starts_with('#'))
            })
            .ok_or(
                "`landmarks:` has no entries to follow: add one by hand, or write `landmarks: []`",
            )?;
        let first = (key + 1..end)
            .find(|&i| lines[i].trim_start().starts_with('-'))
            .ok_or("the entries of `landmarks:` do not start with `-`")?;
        let item = lines[first];
        let indent = &item[..item.len() - item.trim_start().len()];
        let entry = if item.trim_start()[1..].trim_start().starts_with('{') {
            flow_entry(indent, l)
        } else {
            block_entry(indent, l)
        };
        out.insert(last + 1, entry);
    }
    let mut new = out.join("\n");
    if text.ends_with('\n') {
        new.push('\n');
    }
    let after: Building = serde_saphyr::from_str(&new).map_err(|e| {
        format!("building.yaml would not parse after the edit ({e}); add the landmark by hand")
    })?;
    let kept = after.landmarks.len() == before.landmarks.len() + 1
        && before
            .landmarks
            .iter()
            .zip(&after.landmarks)
            .all(|(a, b)| a.id.value == b.id.value && a.pose.value == b.pose.value);
    let added = after.landmarks.last().is_some_and(|x| {
        x.id.value == l.id
            && x.floor.value == l.floor
            && x.image.value == l.image
            && x.room == l.room
            && x.pose
                .value
                .iter()
                .zip(&l.pose)
                .all(|(a, b)| (a - b).abs() < 1e-3)
    });
    if !(kept && added) {
        return Err(
            "the edited building.yaml would not hold the landmarks it held plus the new one (an unusual layout of `landmarks:`); add it by hand"
                .into(),
        );
    }
    Ok(new)
}

/// The key of a top-level `key:` line (column 0, not a comment).
fn top_level_key(line: &str) -> Option<&str> {
    if line.starts_with([' ', '\t', '#', '-']) {
        return None;
    }
    let (k, _) = line.split_once(':')?;
    Some(k.trim_end())
}

/// A number as written in building.yaml: millimetres / milliradians, no trailing zeros.
fn num(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// A scalar that stays one plain word in a flow mapping, else double-quoted.
fn scalar(s: &str) -> String {
    let plain = !s.is_empty()
        && s.trim() == s
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, ' ' | '_' | '-' | '.' | '/'))
        && !matches!(
            s.to_ascii_lowercase().as_str(),
            "true" | "false" | "null" | "yes" | "no" | "on" | "off" | "~"
        )
        && s.parse::<f64>().is_err();
    if plain {
        s.to_string()
    } else {
        serde_json::Value::String(s.to_string()).to_string()
    }
}

/// The landmark's keys and their YAML values, in the order they are written.
fn entry_fields(l: &NewLandmark) -> Vec<(&'static str, String)> {
    let pose = format!(
        "[{}, {}, {}]",
        num(l.pose[0]),
        num(l.pose[1]),
        num(l.pose[2])
    );
    let mut fields = vec![
        ("id", l.id.clone()),
        ("floor", l.floor.to_string()),
        ("pose", pose),
        ("image", scalar(&l.image)),
    ];
    if let Some(r) = &l.room {
        fields.push(("room", scalar(r)));
    }
    fields
}

/// The fields joined by `separator`, each `key: value`.
fn joined_fields(l: &NewLandmark, separator: &str) -> String {
    let fields: Vec<String> = entry_fields(l)
        .into_iter()
        .map(|(k, v)| format!("{k}: {v}"))
        .collect();
    fields.join(separator)
}

fn flow_entry(indent: &str, l: &NewLandmark) -> String {
    format!("{indent}- {{ {} }}", joined_fields(l, ", "))
}

fn block_entry(indent: &str, l: &NewLandmark) -> String {
    format!("{indent}- {}", joined_fields(l, &format!("\n{indent}  ")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn new(id: &str, room: Option<&str>) -> NewLandmark {
        NewLandmark {
            id: id.into(),
            floor: 1,
            pose: [3.25, -1.5, 1.5712],
            image: format!("landmarks/{id}.png"),
            room: room.map(str::to_string),
        }
    }

    const FLOW: &str = "\
# my building
name: t
floors:
  - { id: 1, map: maps/floor1.yaml }
landmarks:
  - { id: a_1, floor: 1, pose: [1.0, 1.0, 0.0], image: landmarks/a_1.png }   # a room centre
  # the corridor
  - { id: b_1, floor: 1, pose: [2.0, 1.0, 0.0], image: landmarks/b_1.png }

# walking edges
edges:
  - { from: a_1, to: b_1 }
";

    #[test]
    fn a_flow_list_gets_one_line_after_its_last_entry_and_keeps_its_comments() {
        let got = add_landmark(FLOW, &new("lobby_1", Some("elevator lobby"))).expect("edit");
        let want = FLOW.replace(
            "image: landmarks/b_1.png }\n",
            "image: landmarks/b_1.png }\n  - { id: lobby_1, floor: 1, pose: [3.25, -1.5, 1.571], image: landmarks/lobby_1.png, room: elevator lobby }\n",
        );
        assert_eq!(got, want);
    }

    #[test]
    fn a_block_list_gets_a_block_entry() {
        let text = "name: t\nfloors:\n  - { id: 1, map: m.yaml }\nlandmarks:\n- id: a_1\n  floor: 1\n  pose: [1, 1, 0]\n  image: landmarks/a_1.png\n  # kept\nedges: []\n";
        let got = add_landmark(text, &new("x", Some("kitchen: east"))).expect("edit");
        assert_eq!(
            got,
            "name: t\nfloors:\n  - { id: 1, map: m.yaml }\nlandmarks:\n- id: a_1\n  floor: 1\n  pose: [1, 1, 0]\n  image: landmarks/a_1.png\n- id: x\n  floor: 1\n  pose: [3.25, -1.5, 1.571]\n  image: landmarks/x.png\n  room: \"kitchen: east\"\n  # kept\nedges: []\n"
        );
    }

    #[test]
    fn an_empty_list_gets_its_first_entry() {
        let text =
            "name: t\nfloors:\n  - { id: 1, map: m.yaml }\nlandmarks: []  # none yet\nedges: []\n";
        let got = add_landmark(text, &new("x", None)).expect("edit");
        assert_eq!(
            got,
            "name: t\nfloors:\n  - { id: 1, map: m.yaml }\nlandmarks: # none yet\n  - { id: x, floor: 1, pose: [3.25, -1.5, 1.571], image: landmarks/x.png }\nedges: []\n"
        );
    }

    #[test]
    fn a_taken_or_bad_id_and_a_one_line_list_are_refused() {
        assert!(
            add_landmark(FLOW, &new("b_1", None))
                .expect_err("refused")
                .contains("already has a landmark `b_1`")
        );
        assert!(
            add_landmark(FLOW, &new("1st", None))
                .expect_err("refused")
                .contains("starts with `1`")
        );
        assert!(
            add_landmark(FLOW, &new("a/b", None))
                .expect_err("refused")
                .contains("character `/`")
        );
        let one_line = "name: t\nfloors: [{ id: 1, map: m.yaml }]\nlandmarks: [{ id: a, floor: 1, pose: [0, 0, 0], image: a.png }]\nedges: []\n";
        assert!(
            add_landmark(one_line, &new("x", None))
                .expect_err("refused")
                .contains("flow list on one line")
        );
    }

    #[test]
    fn rooms_that_yaml_would_misread_are_quoted() {
        assert_eq!(scalar("copy room"), "copy room");
        assert_eq!(scalar("yes"), "\"yes\"");
        assert_eq!(scalar("101"), "\"101\"");
        assert_eq!(scalar("a, b"), "\"a, b\"");
        assert_eq!(num(-0.0001), "0");
        assert_eq!(num(2.0), "2");
    }
}
