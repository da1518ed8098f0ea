//! A small two-floor test building written into a temporary bundle: corridor, kitchen behind a
//! push door, reception with chairs, an office upstairs with markers, one elevator.
#![allow(dead_code)]

pub mod driver;

use bumble_bundle::Bundle;
use bumble_geom::{OccupancyGrid, Pose2};
use std::path::{Path, PathBuf};

pub const RES_M: f64 = 0.05;

/// The floor plan: 20 m × 10 m, outer walls, a corridor between y = 4 and 6 with rooms north
/// and south, openings for the kitchen door, the reception, the office and the elevator.
fn floor_grid() -> OccupancyGrid {
    let (w, h) = (400u32, 200u32);
    let mut data = vec![0i8; (w * h) as usize];
    let mut wall = |x0: f64, y0: f64, x1: f64, y1: f64| {
        for y in (y0 / RES_M).round() as u32..(y1 / RES_M).round() as u32 {
            for x in (x0 / RES_M).round() as u32..(x1 / RES_M).round() as u32 {
                if x < w && y < h {
                    data[(y * w + x) as usize] = 100;
                }
            }
        }
    };
    wall(0.0, 0.0, 20.0, 0.1);
    wall(0.0, 9.9, 20.0, 10.0);
    wall(0.0, 0.0, 0.1, 10.0);
    wall(19.9, 0.0, 20.0, 10.0);
    // north wall of the corridor, gaps: elevator 1.5–2.5, kitchen/office door 15–16
    wall(0.0, 5.95, 1.5, 6.05);
    wall(2.5, 5.95, 15.0, 6.05);
    wall(16.0, 5.95, 20.0, 6.05);
    // elevator shaft walls
    wall(0.9, 6.0, 1.0, 8.2);
    wall(3.0, 6.0, 3.1, 8.2);
    wall(0.9, 8.1, 3.1, 8.2);
    // kitchen/office west wall
    wall(11.95, 6.0, 12.05, 10.0);
    // south wall of the corridor, reception opening 4–6
    wall(0.0, 3.95, 4.0, 4.05);
    wall(6.0, 3.95, 20.0, 4.05);
    // reception east wall
    wall(9.95, 0.0, 10.05, 4.0);
    OccupancyGrid::new(w, h, RES_M, Pose2::new(0.0, 0.0, 0.0), data).expect("grid")
}

const BUILDING: &str = r#"
name: t1
floors:
  - { id: 1, name: ground, map: maps/floor1.yaml }
  - { id: 2, name: first, map: maps/floor2.yaml }
  - { id: 3, name: second, map: maps/floor2.yaml }
landmarks:
  - { id: lobby_1, floor: 1, pose: [10.0, 5.0, 0.0], image: landmarks/lobby_1.png, room: corridor }
  - { id: kitchen_1, floor: 1, pose: [16.5, 7.3, 1.5708], image: landmarks/kitchen_1.png, room: kitchen }
  - { id: reception_1, floor: 1, pose: [7.6, 2.0, 3.1416], image: landmarks/reception_1.png, room: reception }
  - { id: elevator_1, floor: 1, pose: [2.2, 4.8, 1.5708], image: landmarks/elevator_1.png, room: elevator hall, elevator: main }
  - { id: elevator_2, floor: 2, pose: [2.2, 4.8, 1.5708], image: landmarks/elevator_2.png, room: elevator hall, elevator: main }
  - { id: lobby_2, floor: 2, pose: [10.0, 5.0, 0.0], image: landmarks/lobby_2.png, room: corridor }
  - { id: elevator_3, floor: 3, pose: [2.2, 4.8, 1.5708], image: landmarks/elevator_3.png, room: elevator hall, elevator: main }
  - { id: office_2, floor: 2, pose: [16.5, 7.3, 1.5708], image: landmarks/office_2.png, room: office }
edges:
  - { from: lobby_1, to: kitchen_1, door: door_kitchen }
  - { from: lobby_1, to: reception_1 }
  - { from: lobby_1, to: elevator_1 }
  - { from: elevator_1, to: elevator_2, via: main }
  - { from: elevator_2, to: elevator_3, via: main }
  - { from: elevator_2, to: lobby_2 }
  - { from: lobby_2, to: office_2 }
elevators:
  - id: main
    stops:
      - { floor: 1, cab: [2.0, 7.1, -1.5708], door: [2.0, 6.0] }
      - { floor: 2, cab: [2.0, 7.1, -1.5708], door: [2.0, 6.0] }
      - { floor: 3, cab: [2.0, 7.1, -1.5708], door: [2.0, 6.0] }
"#;

pub const SCENE: &str = r#"
name: default
start:
  - { landmark: lobby_1 }
doors:
  - { id: door_kitchen, floor: 1, from: [15.0, 6.0], to: [16.0, 6.0], opens_with: left }
furniture:
  - { id: kitchen_table, kind: table, floor: 1, center: [16.5, 8.8], size_m: [1.4, 0.8, 0.75], color: wood }
  - { id: office_counter, kind: counter, floor: 2, center: [16.5, 9.3], size_m: [2.0, 0.6, 0.9], color: beige }
objects:
  - { id: chair_a, category: chair, size_m: [0.5, 0.5, 0.9], attributes: { area: reception }, floor: 1, at: [6.2, 1.8], color: blue, tags: [pushable] }
  - { id: chair_b, category: chair, size_m: [0.5, 0.5, 0.9], attributes: { area: reception }, floor: 1, at: [5.4, 2.7], color: blue, tags: [pushable] }
  - { id: chair_c, category: chair, size_m: [0.5, 0.5, 0.9], attributes: { area: reception }, floor: 1, at: [4.6, 1.3], color: blue, tags: [pushable] }
  - { id: marker_blue, category: marker, label: BLUE, shape: cylinder, size_m: [0.03, 0.03, 0.14], on: office_counter, at: [-0.3, -0.15], color: blue, attributes: { colour: blue }, tags: [graspable] }
  - { id: marker_green, category: marker, label: GREEN, shape: cylinder, size_m: [0.03, 0.03, 0.14], on: office_counter, at: [0.0, -0.15], color: green, attributes: { colour: green }, tags: [graspable] }
  - { id: marker_red, category: marker, label: RED, shape: cylinder, size_m: [0.03, 0.03, 0.14], on: office_counter, at: [0.3, -0.15], color: red, attributes: { colour: red }, tags: [graspable] }
random:
  - role: target
    count: [1, 1]
    pool:
      - { id: diet_cola, category: soda_can, label: DIET COLA, shape: cylinder, size_m: [0.066, 0.066, 0.122], color: silver, attributes: { brand: cola, diet: "true" }, tags: [graspable] }
      - { id: diet_pepper, category: soda_can, label: DIET DR PEPPER, shape: cylinder, size_m: [0.066, 0.066, 0.122], color: caramel, attributes: { brand: dr_pepper, diet: "true" }, tags: [graspable] }
    slots:
      - { on: kitchen_table }
  - role: distractors
    count: [2, 3]
    pool:
      - { id: cola, category: soda_can, label: COLA, shape: cylinder, size_m: [0.066, 0.066, 0.122], color: red, attributes: { brand: cola, diet: "false" }, tags: [graspable] }
      - { id: apple, category: apple, shape: cylinder, size_m: [0.08, 0.08, 0.08], color: green, tags: [graspable] }
    slots:
      - { on: kitchen_table }
  - role: obstacle
    count: [1, 1]
    pool:
      - { id: chair_x, category: chair, size_m: [0.5, 0.5, 0.9], color: grey, tags: [pushable] }
      - { id: wet_sign, category: wet_floor_sign, size_m: [0.3, 0.3, 0.6], color: yellow, tags: [pushable, wet_floor_sign] }
      - { id: carton, category: box, label: FRAGILE THIS SIDE UP, size_m: [0.5, 0.4, 0.4], color: cardboard, tags: [pushable] }
    slots:
      - { floor: 1, at: [13.0, 5.0] }
  - role: door
    count: [0, 1]
    doors: [door_kitchen]
elevator_panels:
  - { elevator: main, floor: 1, at: [2.75, 6.0] }
  - { elevator: main, floor: 2, at: [2.75, 6.0] }
  - { elevator: main, floor: 3, at: [2.75, 6.0] }
state:
  light.kitchen_1: "on"
"#;

const TASKS: &str = r#"
tasks:
  - id: t1_soda
    scene: default
    instructions:
      - Could you grab me a drink that is low in calories?
      - Any chance you can find me a sugar-free soda?
      - I want something fizzy to drink, but I am on diet. Can you help me with that?
    success: { holding: { category: soda_can, attributes: { diet: "true" } } }
  - id: t1_marker_sky
    scene: default
    instructions:
      - I want to color the sky in my drawing. Can you get me a marker?
    success: { holding: { category: marker, attributes: { colour: blue } } }
  - id: t1_chairs
    scene: default
    instructions:
      - Can you help me arrange the chairs in the reception area?
    success: { aligned: { filter: { category: chair, attributes: { area: reception } }, tolerance_m: 0.3, min_gap_m: 0.5 } }
"#;

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
    std::fs::write(path, text).expect("write");
}

/// Writes the fixture bundle into `root` (with `scene` as the default scene) and loads it.
pub fn bundle_with_scene(root: &Path, scene: &str) -> Bundle {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    for e in std::fs::read_dir(repo.join("skills.d")).expect("skills.d") {
        let e = e.expect("entry");
        std::fs::create_dir_all(root.join("skills.d")).expect("mkdir");
        std::fs::copy(e.path(), root.join("skills.d").join(e.file_name())).expect("copy skill");
    }
    write(&root.join("prompts.d/stage1.j2"), "{{ instruction }}\n");
    write(&root.join("prompts.d/system.j2"), "You control a robot.\n");
    write(&root.join("prompts.d/lesson.j2"), "{{ instruction }}\n");
    for g in [
        "landmarks",
        "segments",
        "base_offsets",
        "push_directions",
        "fixed_marks",
        "floors",
    ] {
        write(
            &root.join(format!("prompts.d/params/{g}.j2")),
            "{{ subtask }}\n",
        );
    }
    let b = root.join("buildings.d/t1");
    write(&b.join("building.yaml"), BUILDING);
    write(&b.join("scenes/default.yaml"), scene);
    write(&b.join("tasks/tasks.yaml"), TASKS);
    let g = floor_grid();
    std::fs::create_dir_all(b.join("maps")).expect("mkdir");
    g.save(&b.join("maps/floor1.yaml")).expect("save map");
    g.save(&b.join("maps/floor2.yaml")).expect("save map");
    std::fs::create_dir_all(b.join("landmarks")).expect("mkdir");
    for l in [
        "lobby_1",
        "kitchen_1",
        "reception_1",
        "elevator_1",
        "elevator_2",
        "lobby_2",
        "office_2",
        "elevator_3",
    ] {
        image::RgbImage::new(4, 4)
            .save(b.join(format!("landmarks/{l}.png")))
            .expect("png");
    }
    match Bundle::load(root) {
        Ok(b) => b,
        Err(report) => panic!("fixture bundle does not load:\n{}", report.human()),
    }
}

/// The fixture bundle with its default scene.
pub fn bundle(root: &Path) -> Bundle {
    bundle_with_scene(root, SCENE)
}

use bumble_core::{Observation, Perception, Target};
use bumble_sim::SimSet;
use bumble_sim::world::{SimObject, Thing};

/// A target for the first segment of `query` in `obs` whose thing satisfies `pick`, as the
/// agent would build it (mask + back-projection).
pub fn target_for(
    set: &mut SimSet,
    obs: &Observation,
    query: &str,
    pick: impl Fn(Thing, &bumble_sim::Sim) -> bool,
) -> Option<Target> {
    let segs = set
        .perception
        .segments(&obs.frame, query)
        .expect("segments");
    let sim = set.handle.lock();
    let f = sim.stored_frame(obs.frame.seq)?.clone();
    for s in segs {
        let (x, y) = s.mask.iter().next()?;
        let id = f.instance[y as usize * f.width as usize + x as usize];
        let Some(thing) = sim.thing(id) else { continue };
        if pick(thing, &sim) {
            let bp = obs
                .frame
                .camera
                .back_project(obs.frame.base_pose, &obs.frame.depth_m, &s.mask)
                .expect("bp");
            return Some(Target {
                frame_seq: obs.frame.seq,
                bbox: s.bbox,
                mask: s.mask.clone(),
                centroid_map: bp.centroid_map().map(|c| [c.x, c.y, c.z]),
                distance_m: bp.nearest_distance_m(),
                valid_points: bp.total - bp.invalid,
                invalid_points: bp.invalid,
            });
        }
    }
    None
}

/// Whether a thing is an object satisfying `f`.
pub fn object(f: impl Fn(&SimObject) -> bool) -> impl Fn(Thing, &bumble_sim::Sim) -> bool {
    move |t, sim| matches!(t, Thing::Object(i) if f(&sim.objects[i]))
}
