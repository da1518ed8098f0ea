//! A trace folder with every journal line type, written the way the decision loop writes one.
#![allow(dead_code)]

use serde_json::json;
use std::io::Write;
use std::path::Path;

/// A small PNG: a coloured frame with a rectangle, so screenshots show something.
pub fn png(w: u32, h: u32, seed: u8) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        if (100..180).contains(&x) && (80..160).contains(&y) {
            image::Rgb([200, 40, 40])
        } else {
            image::Rgb([(x / 3) as u8 ^ seed, (y / 2) as u8, 150])
        }
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .expect("png");
    out.into_inner()
}

/// Writes `journal.jsonl`, its images and prompts into `dir`; `crash` cuts the last line.
pub fn write_trace(dir: &Path, crash: bool) {
    std::fs::create_dir_all(dir.join("images")).expect("dir");
    std::fs::create_dir_all(dir.join("prompts")).expect("dir");
    for (name, seed) in [
        ("images/step1.png", 1),
        ("images/step1_som.png", 2),
        ("images/step2.png", 3),
        ("images/step2_object.png", 4),
    ] {
        std::fs::write(dir.join(name), png(320, 240, seed)).expect("write");
    }
    std::fs::write(dir.join("prompts/s1_stage1.txt"), "You are a robot. <b>Instruction</b>: bring me a diet soda\nSkills: goto_landmark, pick_up_object").expect("write");
    std::fs::write(
        dir.join("prompts/s2_object.txt"),
        "Which object? marks 1..3",
    )
    .expect("write");
    let resp = |text: &str, valid_json: serde_json::Value, tin: u64, tout: u64, ms: u64| json!({"text": text, "json": valid_json, "model": "oracle", "usage": {"input_tokens": tin, "output_tokens": tout}, "latency_ms": ms, "retries": 0, "meta": {}});
    let lines = vec![
        json!({"type": "start", "t_ms": 0, "task": "diet soda", "task_id": "b1-diet-soda", "instruction": "Bring me a diet soda from the kitchen", "building": "b1", "scene": "default", "seed": 42, "variant": "bumble", "settings": {"chain_of_thought": true, "images": true}, "vlm": "oracle (privileged)", "privileged": true, "robot": "sim", "robot_settings": {"clutter": "many (20–25 distractors): 23 distractor(s) placed", "nan_depth_prob": 0.2, "lidar_dropout_prob": 0.0}, "perception": "sim ground truth", "max_steps": 20, "bumble_version": "0.1.0"}),
        json!({"type": "observe", "t_ms": 5, "step": 1, "frame_seq": 1, "image": "images/step1.png", "robot": {"building": "b1", "floor": 1, "pose": {"x_m": 0.0, "y_m": 0.0, "yaw_rad": 0.0}}}),
        json!({"type": "perceive", "t_ms": 8, "step": 1, "query": "objects", "segments": [{"mark": "1", "bbox": [1, 2, 30, 40], "score": 0.9, "distance_m": 1.5, "invalid_fraction": 0.0}, {"mark": "2", "bbox": [50, 2, 80, 40], "score": 0.8, "distance_m": null, "invalid_fraction": 1.0}], "ms": 0.4}),
        json!({"type": "prompt", "t_ms": 9, "step": 1, "stage": "skill_selection", "parameter": null, "file": "prompts/s1_stage1.txt", "images": ["images/step1_som.png"]}),
        json!({"type": "vlm", "t_ms": 10, "step": 1, "stage": "skill_selection", "parameter": null, "attempt": 1, "query": {"kind": "skill_selection"}, "response": resp("{\"skill_name\": \"fly\"}", json!({"skill_name": "fly"}), 1200, 20, 800), "valid": false, "error": "skill_name must be one of goto_landmark, pick_up_object"}),
        json!({"type": "vlm", "t_ms": 12, "step": 1, "stage": "skill_selection", "parameter": null, "attempt": 2, "query": {"kind": "skill_selection"}, "response": resp("{\"reasoning\": \"the soda is in the kitchen\", \"subtask\": \"go to the kitchen\", \"skill_name\": \"goto_landmark\"}", json!(null), 1300, 40, 900), "valid": true, "error": null}),
        json!({"type": "decision", "t_ms": 13, "step": 1, "subtask": "go to the kitchen", "skill": "goto_landmark", "reasoning": "the soda is in the kitchen"}),
        json!({"type": "parameter", "t_ms": 14, "step": 1, "name": "landmark", "candidate": "B", "explanation": "kitchen_1", "image": null}),
        json!({"type": "execute", "t_ms": 30, "step": 1, "skill": "goto_landmark", "primitive": "navigate_to_pose", "params": {"landmark": "B"}, "success": true, "reason": null, "failure": null, "details": {"path_m": 7.5}, "ms": 16.0}),
        json!({"type": "observe", "t_ms": 31, "step": 2, "frame_seq": 2, "image": "images/step2.png", "robot": {"building": "b1", "floor": 1}}),
        json!({"type": "prompt", "t_ms": 32, "step": 2, "stage": "skill_selection", "parameter": null, "file": "prompts/s1_stage1.txt", "images": ["images/step2.png"]}),
        json!({"type": "decision", "t_ms": 33, "step": 2, "subtask": "pick up the diet soda", "skill": "pick_up_object", "reasoning": null}),
        json!({"type": "prompt", "t_ms": 34, "step": 2, "stage": "parameter", "parameter": "object", "file": "prompts/s2_object.txt", "images": ["images/step2_object.png"]}),
        json!({"type": "vlm", "t_ms": 35, "step": 2, "stage": "parameter", "parameter": "object", "attempt": 1, "query": {"kind": "parameter"}, "response": resp("{\"object\": \"3\"}", json!({"object": "3"}), 900, 10, 700), "valid": true, "error": null}),
        json!({"type": "parameter", "t_ms": 36, "step": 2, "name": "object", "candidate": "3", "explanation": "a red can, 0.6 m away", "image": "images/step2_object.png"}),
        json!({"type": "guard", "t_ms": 37, "step": 2, "skill": "pick_up_object", "reason": "object 3 is tagged fragile"}),
        json!({"type": "execute", "t_ms": 38, "step": 2, "skill": "pick_up_object", "primitive": "pick", "params": {"object": "3"}, "success": false, "reason": "vetoed: object 3 is tagged fragile <script>", "failure": "vetoed", "details": {}, "ms": 0.0}),
        json!({"type": "error", "t_ms": 39, "step": 2, "message": "provider timed out"}),
        json!({"type": "mystery", "t_ms": 40, "note": "a line type from a newer engine"}),
        json!({"type": "end", "t_ms": 41, "success": false, "reason": "step budget exhausted", "judgement": {"holding": null, "expected": "diet soda"}, "steps": 2, "usage": {"calls": 3, "input_tokens": 3400, "output_tokens": 70, "cost_usd": 0.0}, "ms": 41.0}),
    ];
    let mut f = std::fs::File::create(dir.join("journal.jsonl")).expect("journal");
    for l in &lines {
        writeln!(f, "{l}").expect("line");
    }
    writeln!(f, "this is not json").expect("line");
    if crash {
        write!(f, "{{\"type\": \"observe\", \"t_ms\": 50, \"st").expect("line");
    }
}
