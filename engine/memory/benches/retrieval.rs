//! Retrieval over 100,000 synthetic memory entries (aim: < 2 ms per query).
#![allow(missing_docs)] // criterion's generated functions

use bumble_bundle::model::MemoryEntry;
use bumble_memory::{LongTermMemory, Lookup};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use std::hint::black_box;

const WORDS: &[&str] = &[
    "bring", "me", "diet", "soda", "can", "apple", "kitchen", "door", "open", "elevator", "button",
    "floor", "go", "to", "pick", "up", "push", "box", "chair", "hallway", "office", "lab",
    "printer", "paper", "cup", "mug", "coffee", "water", "bottle", "red", "blue", "green",
    "silver", "black", "small", "large", "left", "right", "table", "shelf", "desk", "counter",
    "fridge", "lounge", "meeting", "room", "restroom", "sign", "wet", "fragile", "glass", "banana",
    "orange", "snack",
];
const SKILLS: &[&str] = &[
    "pick_up_object",
    "goto_landmark",
    "push_object_on_ground",
    "move_base",
    "open_door",
    "call_elevator",
    "use_elevator",
];

fn sentence(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> String {
    (0..n)
        .map(|_| WORDS[rng.random_range(0..WORDS.len())])
        .collect::<Vec<_>>()
        .join(" ")
}

fn bench(c: &mut Criterion) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let entries: Vec<MemoryEntry> = (0..100_000)
        .map(|i| {
            let param = i % 3 != 0;
            MemoryEntry {
                stage: if param {
                    "parameter"
                } else {
                    "skill_selection"
                }
                .into(),
                skill: Some(SKILLS[i % SKILLS.len()].into()),
                parameter: param.then(|| "object".into()),
                instruction: sentence(&mut rng, 8),
                subtask: Some(sentence(&mut rng, 5)),
                image: None,
                wrong: "3".into(),
                correct: "5".into(),
                lesson: sentence(&mut rng, 14),
            }
        })
        .collect();
    let start = std::time::Instant::now();
    let m = LongTermMemory::from_entries(entries);
    eprintln!(
        "index of {} entries built in {:.0} ms",
        m.len(),
        start.elapsed().as_secs_f64() * 1e3
    );
    c.bench_function("retrieve_100k_skill_param_k5", |b| {
        b.iter(|| {
            black_box(m.retrieve(
                &Lookup {
                    stage: "parameter",
                    skill: Some("pick_up_object"),
                    parameter: Some("object"),
                    instruction: "bring me a diet soda from the kitchen",
                    subtask: "pick up the silver can",
                },
                5,
            ))
        })
    });
    c.bench_function("retrieve_100k_stage_only_k5", |b| {
        b.iter(|| {
            black_box(m.retrieve(
                &Lookup {
                    stage: "skill_selection",
                    skill: None,
                    parameter: None,
                    instruction: "bring me a diet soda from the kitchen",
                    subtask: "go to the kitchen",
                },
                5,
            ))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
