//! The simulator's state: a building's floors, the scene instantiated from the seed (objects,
//! doors, furniture, elevators and their buttons), the robot, sensor faults and the frames
//! observed so far. Everything here is ground truth; the decider only ever sees it through
//! rendered frames, perception segments and outcomes (the privileged oracle excepted).

use crate::color;
use crate::render::{
    FIRST_DYNAMIC_INSTANCE, FloorRaster, Marking, Prim, PrimShape, RenderOutput, Renderer,
};
use crate::{Clutter, SimError, SimOptions};
use bumble_bundle::Bundle;
use bumble_bundle::model::{ObjectFilter, ObjectSpec, Scene};
use bumble_core::{Frame, Side};
use bumble_geom::{Camera, Footprint, HeadMount, Intrinsics, OccupancyGrid, Overlay, Pose2};
use bumble_world::{BuildingWorld, Floor, LandmarkNode};
use nalgebra::{Point2, Point3, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::Arc;

/// How many recent frames keep their instance and depth buffers (targets name their frame).
pub const KEPT_FRAMES: usize = 8;

/// The shape of an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeKind {
    /// A box.
    Box,
    /// An upright cylinder.
    Cylinder,
}

/// An object of the scene (graspable things, distractors, obstacles, chairs).
#[derive(Debug, Clone, PartialEq)]
pub struct SimObject {
    /// Unique id (pool ids get a numeric suffix).
    pub id: String,
    /// Category (`soda_can`, `chair`, …).
    pub category: String,
    /// Printed label.
    pub label: Option<String>,
    /// Shape.
    pub shape: ShapeKind,
    /// `[width, depth, height]`.
    pub size_m: [f64; 3],
    /// Colour.
    pub color: [u8; 3],
    /// Floor number.
    pub floor: i32,
    /// Pose of the centre on the floor (or on the furniture top).
    pub pose: Pose2,
    /// Height of its bottom (the furniture top it stands on, or 0).
    pub base_z_m: f64,
    /// Furniture it stands on.
    pub on: Option<String>,
    /// Attributes (`brand`, `diet`, `colour`).
    pub attributes: BTreeMap<String, String>,
    /// Tags (`graspable`, `pushable`, `fragile`, …).
    pub tags: Vec<String>,
    /// The placement role it came from (`fixed`, `target`, `distractors`, `obstacle`).
    pub role: String,
    /// Instance id in rendered frames.
    pub instance: u32,
    /// Whether the robot carries it (it is then not in the scene).
    pub held: bool,
}

impl SimObject {
    /// Whether the object is one `filter` describes (category, id or `id_N`, attributes, tags):
    /// what a task's predicate and the clutter's focus select.
    pub fn matches(&self, filter: &ObjectFilter) -> bool {
        if filter
            .category
            .as_ref()
            .is_some_and(|c| c != &self.category)
        {
            return false;
        }
        if let Some(id) = &filter.object {
            let prefix = self.id.strip_prefix(id.as_str()).is_some_and(|rest| {
                rest.is_empty()
                    || (rest.starts_with('_') && rest[1..].chars().all(|c| c.is_ascii_digit()))
            });
            if !prefix {
                return false;
            }
        }
        filter
            .attributes
            .iter()
            .all(|(k, v)| self.attributes.get(k) == Some(v))
            && filter.tags.iter().all(|t| self.has_tag(t))
    }

    /// Whether it has the tag.
    pub fn has_tag(&self, tag: &str) -> bool {
        self.tags.iter().any(|t| t == tag)
    }

    /// Its footprint in its own frame.
    pub fn footprint(&self) -> Footprint {
        match self.shape {
            ShapeKind::Cylinder => Footprint::Circle {
                radius_m: (self.size_m[0] / 2.0).max(0.005),
            },
            ShapeKind::Box => Footprint::Rectangle {
                half_x_m: (self.size_m[0] / 2.0).max(0.005),
                half_y_m: (self.size_m[1] / 2.0).max(0.005),
            },
        }
    }

    /// Its footprint at its pose, as an overlay.
    pub fn overlay(&self) -> Overlay {
        Overlay::from_footprint(self.id.clone(), &self.footprint(), self.pose)
    }

    /// Whether it stands on the floor (not on furniture, not carried).
    pub fn on_floor(&self) -> bool {
        self.on.is_none() && !self.held
    }

    /// Horizontal distance from a point to its footprint.
    pub fn distance_from(&self, p: Point2<f64>) -> f64 {
        self.overlay().distance_m(p)
    }
}

/// A push door.
#[derive(Debug, Clone, PartialEq)]
pub struct SimDoor {
    /// Id.
    pub id: String,
    /// Floor.
    pub floor: i32,
    /// One end of the leaf.
    pub a: Point2<f64>,
    /// The other end.
    pub b: Point2<f64>,
    /// Closed?
    pub closed: bool,
    /// The arm that opens it.
    pub opens_with: Side,
    /// Instance id.
    pub instance: u32,
    /// When open: the leaf swung about its hinge `(hinge, free end)`.
    pub open_leaf: Option<(Point2<f64>, Point2<f64>)>,
}

impl SimDoor {
    /// The closed leaf as an overlay (for planning and collisions).
    pub fn overlay(&self) -> Overlay {
        Overlay::segment(self.id.clone(), self.a, self.b)
    }

    /// The end of the leaf on the robot's `side` when the robot at `from` faces the door.
    pub fn end_on_side(&self, from: Point2<f64>, side: Side) -> (Point2<f64>, Point2<f64>) {
        let mid = nalgebra::center(&self.a, &self.b);
        let to_mid = mid - from;
        // cross > 0: a is to the left of the robot looking at the door
        let cross = to_mid.perp(&(self.a - mid));
        let (left, right) = if cross > 0.0 {
            (self.a, self.b)
        } else {
            (self.b, self.a)
        };
        match side {
            Side::Left => (left, right),
            Side::Right => (right, left),
        }
    }
}

/// Furniture: a static box objects stand on.
#[derive(Debug, Clone, PartialEq)]
pub struct SimFurniture {
    /// Id.
    pub id: String,
    /// Kind (`table`, `counter`, …).
    pub kind: String,
    /// Floor.
    pub floor: i32,
    /// Centre.
    pub center: [f64; 2],
    /// `[width, depth, height]`.
    pub size_m: [f64; 3],
    /// Rotation.
    pub yaw_rad: f64,
    /// Colour.
    pub color: [u8; 3],
    /// Instance id.
    pub instance: u32,
}

impl SimFurniture {
    /// Its footprint as an overlay.
    pub fn overlay(&self) -> Overlay {
        let f = Footprint::Rectangle {
            half_x_m: self.size_m[0] / 2.0,
            half_y_m: self.size_m[1] / 2.0,
        };
        Overlay::from_footprint(
            self.id.clone(),
            &f,
            Pose2::new(self.center[0], self.center[1], self.yaw_rad),
        )
    }
}

/// One stop of an elevator.
#[derive(Debug, Clone, PartialEq)]
pub struct SimStop {
    /// The floor.
    pub floor: i32,
    /// Pose inside the cab, facing the doors.
    pub cab: Pose2,
    /// Centre of the doors.
    pub door: Point2<f64>,
    /// Unit vector from the cab through the doors into the corridor.
    pub normal: Vector2<f64>,
    /// Half the width of the door opening.
    pub half_width_m: f64,
    /// Instance of the doors on this floor.
    pub door_instance: u32,
    /// Instance of the "ELEVATOR" sign on the doors (its own id, so its print stays on it).
    pub sign_instance: u32,
}

/// An elevator.
#[derive(Debug, Clone, PartialEq)]
pub struct SimElevator {
    /// Id.
    pub id: String,
    /// Stops by floor.
    pub stops: BTreeMap<i32, SimStop>,
    /// Where the cab is now.
    pub current_floor: i32,
}

/// What a button does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ButtonKind {
    /// A call button on a floor (`up` or down).
    Call {
        /// Up (true) or down.
        up: bool,
    },
    /// A floor button on the cab panel.
    Cab {
        /// The floor it sends the cab to.
        floor: i32,
    },
}

/// A button, where it is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct SimButton {
    /// Instance id.
    pub instance: u32,
    /// Its elevator.
    pub elevator: String,
    /// The floor whose map it is on.
    pub floor: i32,
    /// What it does.
    pub kind: ButtonKind,
    /// Centre, map frame.
    pub center: Point3<f64>,
    /// Unit vector it faces.
    pub normal: Vector2<f64>,
}

/// A plate buttons sit on.
#[derive(Debug, Clone, PartialEq)]
pub struct SimPlate {
    /// Instance id.
    pub instance: u32,
    /// Floor.
    pub floor: i32,
    /// Centre of the plate's back, on the wall face.
    pub center: Point3<f64>,
    /// Width and height.
    pub size_m: [f64; 2],
    /// Unit vector it faces.
    pub normal: Vector2<f64>,
}

/// The robot.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRobot {
    /// Floor.
    pub floor: i32,
    /// Base pose.
    pub pose: Pose2,
    /// The head camera.
    pub camera: Camera,
    /// Footprint radius.
    pub footprint_radius_m: f64,
    /// Arm reach from the base centre.
    pub arm_reach_m: f64,
    /// Push range.
    pub push_range_m: f64,
    /// The object it holds.
    pub holding: Option<String>,
    /// The elevator it is inside.
    pub in_elevator: Option<String>,
}

/// What an instance id shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Thing {
    /// A push door (index into `doors`).
    Door(usize),
    /// Furniture (index).
    Furniture(usize),
    /// An object (index).
    Object(usize),
    /// A button (index).
    Button(usize),
    /// Elevator doors, a sign or a plate.
    Fixture,
}

/// A frame kept for looking up what a target's pixels showed.
#[derive(Debug, Clone)]
pub struct StoredFrame {
    /// Sequence number.
    pub seq: u64,
    /// Floor at capture time.
    pub floor: i32,
    /// Base pose at capture time.
    pub base_pose: Pose2,
    /// Instance ids.
    pub instance: Arc<Vec<u32>>,
    /// Depth with faults applied.
    pub depth_m: Arc<Vec<f32>>,
    /// Width.
    pub width: u32,
    /// The printed texts drawn, with the thing each is on.
    pub texts: Arc<Vec<crate::render::DrawnText>>,
    /// The frame as the robot returned it (shares its buffers), for post-processing what
    /// perception returns for it as the loop does.
    pub frame: Frame,
}

/// The whole simulator state.
#[derive(Debug)]
pub struct Sim {
    /// Building name.
    pub building: String,
    /// Scene name.
    pub scene: String,
    /// The seed.
    pub seed: u64,
    /// The building at run time (floors, maps, landmarks, elevators, routing and planning):
    /// the same [`BuildingWorld`] the linter checks and `bumble route` prints.
    pub world: Arc<BuildingWorld>,
    /// Each floor's walls as the renderer's raster, by floor number.
    pub walls: BTreeMap<i32, FloorRaster>,
    /// Doors.
    pub doors: Vec<SimDoor>,
    /// Furniture.
    pub furniture: Vec<SimFurniture>,
    /// Objects.
    pub objects: Vec<SimObject>,
    /// Elevators.
    pub elevators: Vec<SimElevator>,
    /// Buttons.
    pub buttons: Vec<SimButton>,
    /// Button plates.
    pub plates: Vec<SimPlate>,
    /// The robot.
    pub robot: SimRobot,
    /// The clutter level the run asked for (None: the scene's own distractor counts).
    pub clutter: Option<crate::Clutter>,
    /// Probability of a NaN depth region per observation.
    pub nan_depth_prob: f64,
    /// Probability of a lidar dropout per navigation.
    pub lidar_dropout_prob: f64,
    /// Scene state (`set_state`).
    pub state: BTreeMap<String, String>,
    /// What each instance id shows.
    pub things: BTreeMap<u32, Thing>,
    /// Set when `done` ran, with its answer.
    pub finished: Option<Option<String>>,
    /// The last primitive run and its outcome.
    pub last: Option<(String, bumble_core::Outcome)>,
    /// Recent frames.
    pub frames: VecDeque<StoredFrame>,
    pub(crate) next_seq: u64,
    pub(crate) fault_rng: ChaCha8Rng,
    pub(crate) renderer: Renderer,
    /// The last costmap drawn and its obstacles, for the overlays it was drawn from: the oracle
    /// asks every step, the primitive and `sim serve` after every goal, and between two changes
    /// of the scene it is the same.
    pub(crate) costmap_memo: std::sync::Mutex<Option<CostmapMemo>>,
}

/// A costmap drawn for one floor's overlays.
#[derive(Debug)]
pub(crate) struct CostmapMemo {
    floor: i32,
    overlays: Vec<Overlay>,
    grid: Arc<OccupancyGrid>,
    seen: Arc<bumble_geom::SeenObstacles>,
}

fn pt(a: [f64; 2]) -> Point2<f64> {
    Point2::new(a[0], a[1])
}

fn parse_shape(spec: &ObjectSpec) -> Result<ShapeKind, SimError> {
    match spec.shape.as_str() {
        "box" => Ok(ShapeKind::Box),
        "cylinder" => Ok(ShapeKind::Cylinder),
        other => Err(SimError::Scene(format!(
            "object `{}` has shape `{other}`; use `box` or `cylinder`",
            spec.id.value
        ))),
    }
}

fn default_color(category: &str) -> [u8; 3] {
    match category {
        "chair" => [70, 90, 140],
        "wet_floor_sign" => [245, 205, 20],
        "box" | "cardboard_box" => [190, 150, 100],
        _ => [150, 150, 150],
    }
}

/// Default label when the scene gives none: a marker's colour, else the brand.
fn default_label(spec: &ObjectSpec) -> Option<String> {
    if let Some(l) = &spec.label {
        return Some(l.clone());
    }
    if spec.category == "wet_floor_sign" {
        return Some("CAUTION WET FLOOR".into());
    }
    spec.attributes
        .get("colour")
        .or_else(|| spec.attributes.get("color"))
        .filter(|_| spec.category == "marker")
        .or_else(|| spec.attributes.get("brand"))
        .map(|s| s.to_uppercase())
}

/// Walks from `p` along `dir` until the cell is free (at most `max_m`): the face of a wall.
fn wall_face(
    grid: &OccupancyGrid,
    p: Point2<f64>,
    dir: Vector2<f64>,
    max_m: f64,
) -> Option<Point2<f64>> {
    let step = grid.resolution_m() / 4.0;
    let mut d = 0.0;
    let mut seen_wall = false;
    while d <= max_m {
        let q = p + dir * d;
        let free = grid
            .world_to_cell(q.x, q.y)
            .is_some_and(|c| grid.is_free(c));
        if !free {
            seen_wall = true;
        } else if seen_wall || d > 0.0 {
            return Some(q);
        }
        d += step;
    }
    None
}

/// Half the width of the free opening through `door` across `normal` (capped at 1.2 m).
fn opening_half_width(grid: &OccupancyGrid, door: Point2<f64>, normal: Vector2<f64>) -> f64 {
    let across = Vector2::new(-normal.y, normal.x);
    let step = grid.resolution_m() / 2.0;
    let free_at = |q: Point2<f64>| {
        grid.world_to_cell(q.x, q.y)
            .is_some_and(|c| grid.is_free(c))
    };
    let mut half = [0.0f64; 2];
    for (k, sign) in [1.0, -1.0].into_iter().enumerate() {
        let mut d = 0.0;
        while d < 1.2 && free_at(door + across * sign * d) {
            d += step;
        }
        half[k] = d;
    }
    let h = (half[0] + half[1]) / 2.0;
    if h < 0.2 { 0.5 } else { h }
}

struct Ids(u32);
impl Ids {
    fn next(&mut self) -> u32 {
        let id = self.0;
        self.0 += 1;
        id
    }
}

impl Sim {
    /// Loads the building's floors and instantiates `scene` from `seed`.
    pub fn new(
        bundle: &Bundle,
        building: &str,
        scene_name: &str,
        seed: u64,
        options: &SimOptions,
    ) -> Result<Sim, SimError> {
        let bb = bundle.building(building)?;
        let world = BuildingWorld::from_bundle(bb, bundle.manifest.robot.footprint_radius_m)
            .map_err(|e| SimError::World(e.to_string()))?;
        Sim::in_world(bundle, Arc::new(world), scene_name, seed, options)
    }

    /// [`Sim::new`] on an already built world of the building (shared with the loop and with
    /// other trials: the simulator never changes it), so its maps are not loaded and inflated
    /// again. `world` must be the bundle's building of that name with the bundle's robot
    /// footprint, as [`BuildingWorld::from_bundle`] builds it.
    pub fn in_world(
        bundle: &Bundle,
        world: Arc<BuildingWorld>,
        scene_name: &str,
        seed: u64,
        options: &SimOptions,
    ) -> Result<Sim, SimError> {
        let building = world.name().to_string();
        let building = building.as_str();
        let bb = bundle.building(building)?;
        let scene: &Scene = bb
            .scenes
            .get(scene_name)
            .ok_or_else(|| SimError::UnknownScene {
                building: building.to_string(),
                scene: scene_name.to_string(),
                known: bb.scenes.keys().cloned().collect::<Vec<_>>().join(", "),
            })?;
        let robot_cfg = &bundle.manifest.robot;
        let walls: BTreeMap<i32, FloorRaster> = world
            .floors()
            .map(|f| (f.id, FloorRaster::new(&f.grid)))
            .collect();
        let mut ids = Ids(FIRST_DYNAMIC_INSTANCE);
        let mut things = BTreeMap::new();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);

        let mut doors = Vec::new();
        for d in &scene.doors {
            let opens_with = match d.opens_with.as_str() {
                "left" => Side::Left,
                "right" => Side::Right,
                other => {
                    return Err(SimError::Scene(format!(
                        "door `{}` opens_with `{other}`; use `left` or `right`",
                        d.id.value
                    )));
                }
            };
            let instance = ids.next();
            things.insert(instance, Thing::Door(doors.len()));
            doors.push(SimDoor {
                id: d.id.value.clone(),
                floor: d.floor.value,
                a: pt(d.from),
                b: pt(d.to),
                closed: d.closed,
                opens_with,
                instance,
                open_leaf: None,
            });
        }
        let mut furniture = Vec::new();
        for f in &scene.furniture {
            let instance = ids.next();
            things.insert(instance, Thing::Furniture(furniture.len()));
            furniture.push(SimFurniture {
                id: f.id.value.clone(),
                kind: f.kind.clone(),
                floor: f.floor.value,
                center: f.center.value,
                size_m: f.size_m,
                yaw_rad: f.yaw_rad,
                color: color::or(f.color.as_deref(), [160, 115, 70]),
                instance,
            });
        }
        let mut objects: Vec<SimObject> = Vec::new();
        for spec in &scene.objects {
            let obj = place_fixed(spec, &furniture, "fixed")?;
            objects.push(obj);
        }
        // Randomised placements, in file order, from the seed.
        let mut suffix: BTreeMap<String, u32> = BTreeMap::new();
        for placement in &scene.random {
            let role = placement.role.as_str();
            let is_obstacle = matches!(role, "obstacle" | "obstacles" | "door" | "doors");
            if is_obstacle && !options.random_obstacles {
                continue;
            }
            // the scene's own count, whatever the clutter level: the rest of the scene comes out
            // the same at every level (a level re-places the distractors afterwards)
            let [lo, hi] = placement.count;
            let (lo, hi) = (lo.min(hi), hi.max(lo));
            let count = rng.random_range(lo..=hi) as usize;
            if matches!(role, "door" | "doors") {
                let mut pool: Vec<&String> = placement.doors.iter().collect();
                for _ in 0..count.min(pool.len()) {
                    let i = rng.random_range(0..pool.len());
                    let id = pool.remove(i);
                    match doors.iter_mut().find(|d| &d.id == id) {
                        Some(d) => d.closed = true,
                        None => {
                            return Err(SimError::Scene(format!(
                                "random door placement names unknown door `{id}`"
                            )));
                        }
                    }
                }
                continue;
            }
            if placement.pool.is_empty() || placement.slots.is_empty() {
                continue;
            }
            let mut floor_slots: Vec<usize> = (0..placement.slots.len())
                .filter(|&i| placement.slots[i].on.is_none())
                .collect();
            let furniture_slots: Vec<usize> = (0..placement.slots.len())
                .filter(|&i| placement.slots[i].on.is_some())
                .collect();
            for _ in 0..count {
                let spec = &placement.pool[rng.random_range(0..placement.pool.len())];
                let base = spec.id.value.clone();
                let n = suffix.entry(base.clone()).or_insert(0);
                *n += 1;
                let id = format!("{base}_{n}");
                // floor slots are used once each; furniture tops take many
                let use_floor = !floor_slots.is_empty()
                    && (furniture_slots.is_empty()
                        || rng.random_bool(
                            floor_slots.len() as f64
                                / (floor_slots.len() + furniture_slots.len()) as f64,
                        ));
                let mut obj =
                    place_fixed(spec, &furniture, role).or_else(|_| blank_object(spec, role))?;
                obj.id = id;
                if use_floor {
                    let k = rng.random_range(0..floor_slots.len());
                    let slot = &placement.slots[floor_slots.remove(k)];
                    let (Some(floor), Some(at)) = (slot.floor, slot.at) else {
                        return Err(SimError::Scene(format!(
                            "a `{role}` slot needs `on`, or `floor` and `at`"
                        )));
                    };
                    obj.floor = floor;
                    obj.pose = Pose2::new(at[0], at[1], spec.yaw_rad);
                    obj.base_z_m = 0.0;
                    obj.on = None;
                } else if !furniture_slots.is_empty() {
                    let slot = &placement.slots
                        [furniture_slots[rng.random_range(0..furniture_slots.len())]];
                    let fid = slot.on.as_deref().unwrap_or_default();
                    let f = furniture.iter().find(|f| f.id == fid).ok_or_else(|| {
                        SimError::Scene(format!("slot names unknown furniture `{fid}`"))
                    })?;
                    let reachable = |p: Point2<f64>| {
                        world.floor(f.floor).is_some_and(|fl| {
                            arm_can_reach(fl, &furniture, p, robot_cfg.arm_reach_m)
                        })
                    };
                    let Some(pose) = spot_on_top(f, &obj, &objects, &reachable, &mut rng, 40)
                    else {
                        continue;
                    };
                    obj.floor = f.floor;
                    obj.pose = pose;
                    obj.base_z_m = f.size_m[2];
                    obj.on = Some(f.id.clone());
                } else {
                    break;
                }
                objects.push(obj);
            }
        }
        if let Some(level) = options.clutter {
            place_clutter(
                level,
                scene,
                &options.focus,
                &furniture,
                &mut objects,
                &|f: &SimFurniture, p: Point2<f64>| {
                    world
                        .floor(f.floor)
                        .is_some_and(|fl| arm_can_reach(fl, &furniture, p, robot_cfg.arm_reach_m))
                },
                seed,
            )?;
        }
        for o in objects.iter_mut() {
            o.instance = ids.next();
        }
        for (i, o) in objects.iter().enumerate() {
            things.insert(o.instance, Thing::Object(i));
        }

        // Elevators, their doors, call panels and cab panels.
        let mut elevators = Vec::new();
        let mut buttons = Vec::new();
        let mut plates = Vec::new();
        for e in world.elevators() {
            let mut stops = BTreeMap::new();
            for (&floor, s) in &e.stops {
                let cab = s.cab;
                let door = pt(s.door);
                let v = door - cab.position();
                let normal = if v.norm() > 1e-6 {
                    v.normalize()
                } else {
                    Vector2::new(cab.yaw_rad.cos(), cab.yaw_rad.sin())
                };
                let half = world
                    .floor(floor)
                    .map_or(0.5, |f| opening_half_width(&f.grid, door, normal));
                let door_instance = ids.next();
                things.insert(door_instance, Thing::Fixture);
                let sign_instance = ids.next();
                things.insert(sign_instance, Thing::Fixture);
                stops.insert(
                    floor,
                    SimStop {
                        floor,
                        cab,
                        door,
                        normal,
                        half_width_m: half,
                        door_instance,
                        sign_instance,
                    },
                );
            }
            let floor_ids: Vec<i32> = stops.keys().copied().collect();
            for stop in stops.values() {
                let Some(fl) = world.floor(stop.floor) else {
                    continue;
                };
                // cab panel: inside, on the door wall, to the right of the doors seen from the cab
                let right = Vector2::new(stop.normal.y, -stop.normal.x);
                // within ~25° of the cab's view axis, so the robot standing at the cab pose sees it
                let depth = (stop.door - stop.cab.position()).norm().max(0.3);
                let lateral = (stop.half_width_m + 0.06).min(depth * 0.45);
                let on_wall = stop.door + right * lateral;
                let face = wall_face(&fl.grid, on_wall, -stop.normal, 0.6)
                    .unwrap_or(on_wall - stop.normal * 0.06);
                let n = floor_ids.len();
                let cols = if n > 3 { 2 } else { 1 };
                let rows = if cols == 2 { n.div_ceil(2) } else { n };
                let plate_h = rows as f64 * 0.1 + 0.06;
                let plate_w = cols as f64 * 0.09 + 0.04;
                let pinst = ids.next();
                things.insert(pinst, Thing::Fixture);
                plates.push(SimPlate {
                    instance: pinst,
                    floor: stop.floor,
                    center: Point3::new(face.x, face.y, 1.0 + plate_h / 2.0),
                    size_m: [plate_w, plate_h],
                    normal: -stop.normal,
                });
                for (i, &target) in floor_ids.iter().enumerate() {
                    let (row, col) = if cols == 2 { (i / 2, i % 2) } else { (i, 0) };
                    let lateral = if cols == 2 {
                        (col as f64 - 0.5) * 0.09
                    } else {
                        0.0
                    };
                    let c = face + (-stop.normal) * 0.02 + right * lateral;
                    let instance = ids.next();
                    things.insert(instance, Thing::Button(buttons.len()));
                    buttons.push(SimButton {
                        instance,
                        elevator: e.id.clone(),
                        floor: stop.floor,
                        kind: ButtonKind::Cab { floor: target },
                        center: Point3::new(c.x, c.y, 1.03 + 0.05 + row as f64 * 0.1),
                        normal: -stop.normal,
                    });
                }
            }
            let current_floor = floor_ids.first().copied().unwrap_or(1);
            elevators.push(SimElevator {
                id: e.id.clone(),
                stops,
                current_floor,
            });
        }
        for panel in &scene.elevator_panels {
            let Some(elev) = elevators.iter().find(|e| e.id == panel.elevator.value) else {
                return Err(SimError::Scene(format!(
                    "elevator panel names unknown elevator `{}`",
                    panel.elevator.value
                )));
            };
            let Some(stop) = elev.stops.get(&panel.floor) else {
                continue;
            };
            let Some(fl) = world.floor(panel.floor) else {
                continue;
            };
            let at = pt(panel.at);
            let face = wall_face(&fl.grid, at, stop.normal, 0.6).unwrap_or(at + stop.normal * 0.06);
            let pinst = ids.next();
            things.insert(pinst, Thing::Fixture);
            plates.push(SimPlate {
                instance: pinst,
                floor: panel.floor,
                center: Point3::new(face.x, face.y, 1.1),
                size_m: [0.12, 0.26],
                normal: stop.normal,
            });
            let above = elev.stops.keys().any(|&f| f > panel.floor);
            let below = elev.stops.keys().any(|&f| f < panel.floor);
            let c = face + stop.normal * 0.02;
            for (up, present, z) in [(true, above, 1.16), (false, below, 1.04)] {
                if !present {
                    continue;
                }
                let instance = ids.next();
                things.insert(instance, Thing::Button(buttons.len()));
                buttons.push(SimButton {
                    instance,
                    elevator: elev.id.clone(),
                    floor: panel.floor,
                    kind: ButtonKind::Call { up },
                    center: Point3::new(c.x, c.y, z),
                    normal: stop.normal,
                });
            }
        }

        // The robot.
        let cam = &robot_cfg.camera;
        let camera = Camera {
            intrinsics: Intrinsics::from_hfov(
                cam.width_px,
                cam.height_px,
                cam.hfov_deg.to_radians(),
            ),
            mount: HeadMount {
                height_m: cam.height_m,
                pan_rad: cam.pan_deg.to_radians(),
                tilt_rad: cam.tilt_deg.to_radians(),
            }
            .into(),
        };
        camera
            .intrinsics
            .validate()
            .map_err(|e| SimError::Scene(format!("robot camera: {e}")))?;
        let start = match &options.start_landmark {
            Some(id) => world.landmark(id).ok_or_else(|| {
                SimError::Scene(format!(
                    "start landmark `{id}` is not a landmark of `{building}`"
                ))
            })?,
            None if !scene.start.is_empty() => {
                let s = &scene.start[rng.random_range(0..scene.start.len())];
                world.landmark(&s.landmark.value).ok_or_else(|| {
                    SimError::Scene(format!("start landmark `{}` is unknown", s.landmark.value))
                })?
            }
            None => world.landmarks().first().ok_or_else(|| {
                SimError::Scene(format!(
                    "building `{building}` has no landmarks to start at"
                ))
            })?,
        };
        let robot = SimRobot {
            floor: start.floor,
            pose: start.pose,
            camera,
            footprint_radius_m: robot_cfg.footprint_radius_m,
            arm_reach_m: robot_cfg.arm_reach_m,
            push_range_m: robot_cfg.push_range_m,
            holding: None,
            in_elevator: None,
        };
        let prob = |p: f64, what: &str| -> Result<f64, SimError> {
            if (0.0..=1.0).contains(&p) {
                Ok(p)
            } else {
                Err(SimError::Scene(format!(
                    "{what} must be a probability in [0, 1], got {p}"
                )))
            }
        };
        let nan_depth_prob = prob(
            options
                .nan_depth_prob
                .unwrap_or(scene.faults.nan_depth_prob),
            "nan_depth_prob",
        )?;
        let lidar_dropout_prob = prob(
            options
                .lidar_dropout_prob
                .unwrap_or(scene.faults.lidar_dropout_prob),
            "lidar_dropout_prob",
        )?;
        Ok(Sim {
            building: building.to_string(),
            scene: scene_name.to_string(),
            seed,
            world,
            walls,
            doors,
            furniture,
            objects,
            elevators,
            buttons,
            plates,
            robot,
            clutter: options.clutter,
            nan_depth_prob,
            lidar_dropout_prob,
            state: scene.state.clone(),
            things,
            finished: None,
            last: None,
            frames: VecDeque::new(),
            next_seq: 1,
            fault_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_fa17_0bad_cafe),
            renderer: Renderer::new(),
            costmap_memo: std::sync::Mutex::new(None),
        })
    }

    /// The landmark with that id.
    pub fn landmark(&self, id: &str) -> Option<&LandmarkNode> {
        self.world.landmark(id)
    }

    /// The landmark a `set_state` key names (`light.kitchen_1` → `kitchen_1`): the longest
    /// landmark id among the key's `.`-, `/`- or `:`-separated parts. The robot changes that
    /// state there.
    pub fn state_landmark(&self, key: &str) -> Option<&LandmarkNode> {
        key.split(['.', '/', ':'])
            .filter_map(|part| self.landmark(part))
            .max_by_key(|l| l.id.len())
    }

    /// Every landmark, in building order.
    pub fn landmarks(&self) -> &[LandmarkNode] {
        self.world.landmarks()
    }

    /// A floor's map (and its inflation) by number.
    pub fn floor(&self, floor: i32) -> Option<&Floor> {
        self.world.floor(floor)
    }

    /// The object with that id.
    pub fn object(&self, id: &str) -> Option<&SimObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// What an instance id shows.
    pub fn thing(&self, instance: u32) -> Option<Thing> {
        self.things.get(&instance).copied()
    }

    /// The nearest landmark on a floor to a point.
    pub fn nearest_landmark(&self, floor: i32, p: Point2<f64>) -> Option<&LandmarkNode> {
        self.world.nearest_landmark(floor, p.x, p.y)
    }

    /// What a robot's costmap holds on `floor` (Nav2's global costmap with a static and an
    /// obstacle layer): the floor map's walls and every overlay of [`Self::overlays`] —
    /// furniture, objects on the floor, closed doors, the elevator doors — as lethal cells on
    /// the floor map's grid split [`COSTMAP_SPLIT`] times finer. `navigate_near` chooses its
    /// approach on it in process, and `sim serve --ros2` publishes it as `/global_costmap/costmap`, so the robot backend chooses
    /// the same pose from it. None for a floor without a map.
    pub fn costmap(&self, floor: i32) -> Option<Arc<OccupancyGrid>> {
        self.costmap_entry(floor).map(|(g, _)| g)
    }

    /// [`Self::costmap`]'s obstacles as `navigate_near` keeps clear of them (inflated for the
    /// floor's map).
    pub fn seen_obstacles(&self, floor: i32) -> Option<Arc<bumble_geom::SeenObstacles>> {
        self.costmap_entry(floor).map(|(_, s)| s)
    }

    fn costmap_entry(
        &self,
        floor: i32,
    ) -> Option<(Arc<OccupancyGrid>, Arc<bumble_geom::SeenObstacles>)> {
        let fl = self.floor(floor)?;
        let overlays = self.overlays(floor, None);
        let mut memo = self
            .costmap_memo
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(m) = memo
            .as_ref()
            .filter(|m| m.floor == floor && m.overlays == overlays)
        {
            return Some((Arc::clone(&m.grid), Arc::clone(&m.seen)));
        }
        let grid = bumble_geom::SeenObstacles::grid_of_overlays(&fl.grid, COSTMAP_SPLIT, &overlays)
            .ok()?;
        let seen = bumble_geom::SeenObstacles::new(&grid, &fl.inflated).ok()?;
        let (grid, seen) = (Arc::new(grid), Arc::new(seen));
        *memo = Some(CostmapMemo {
            floor,
            overlays,
            grid: Arc::clone(&grid),
            seen: Arc::clone(&seen),
        });
        Some((grid, seen))
    }

    /// Overlays on a floor for planning: furniture, objects on the floor, closed doors and the
    /// elevator doors (the cab is boarded with the buttons, never driven into). `except` is left out.
    pub fn overlays(&self, floor: i32, except: Option<&str>) -> Vec<Overlay> {
        let mut out = Vec::new();
        for f in self.furniture.iter().filter(|f| f.floor == floor) {
            out.push(f.overlay());
        }
        for o in self
            .objects
            .iter()
            .filter(|o| o.floor == floor && o.on_floor() && Some(o.id.as_str()) != except)
        {
            out.push(o.overlay());
        }
        for d in self
            .doors
            .iter()
            .filter(|d| d.floor == floor && d.closed && Some(d.id.as_str()) != except)
        {
            out.push(d.overlay());
        }
        for e in &self.elevators {
            if let Some(s) = e.stops.get(&floor) {
                let across = Vector2::new(-s.normal.y, s.normal.x) * s.half_width_m;
                out.push(Overlay::segment(
                    format!("elevator {} doors", e.id),
                    s.door - across,
                    s.door + across,
                ));
            }
        }
        out
    }

    /// The renderable parts of a floor.
    pub fn prims(&self, floor: i32, viewer: Point2<f64>) -> Vec<Prim> {
        let mut out = Vec::new();
        for f in self.furniture.iter().filter(|f| f.floor == floor) {
            f.prims(&mut out);
        }
        for o in self.objects.iter().filter(|o| o.floor == floor && !o.held) {
            o.prims(&mut out);
        }
        for d in self.doors.iter().filter(|d| d.floor == floor) {
            d.prims(viewer, &mut out);
        }
        for e in &self.elevators {
            if let Some(s) = e.stops.get(&floor) {
                s.prims(&mut out);
            }
        }
        for p in self.plates.iter().filter(|p| p.floor == floor) {
            let yaw = p.normal.y.atan2(p.normal.x);
            let c = Point2::new(p.center.x, p.center.y) + p.normal * 0.01;
            out.push(Prim {
                instance: p.instance,
                shape: PrimShape::Box {
                    center: [c.x, c.y],
                    yaw_rad: yaw,
                    size_m: [0.02, p.size_m[0], p.size_m[1]],
                    z0_m: p.center.z - p.size_m[1] / 2.0,
                },
                color: [70, 72, 78],
                marking: None,
            });
        }
        for b in self.buttons.iter().filter(|b| b.floor == floor) {
            let yaw = b.normal.y.atan2(b.normal.x);
            let (marking, color) = match b.kind {
                ButtonKind::Call { up: true } => (Marking::ArrowUp, [235, 235, 225]),
                ButtonKind::Call { up: false } => (Marking::ArrowDown, [235, 235, 225]),
                ButtonKind::Cab { floor } => (Marking::Text(floor.to_string()), [235, 235, 225]),
            };
            let c = Point2::new(b.center.x, b.center.y);
            out.push(Prim {
                instance: b.instance,
                shape: PrimShape::Box {
                    center: [c.x, c.y],
                    yaw_rad: yaw,
                    size_m: [0.02, 0.07, 0.07],
                    z0_m: b.center.z - 0.035,
                },
                color,
                marking: Some(marking),
            });
        }
        out
    }

    /// Renders the view from a base pose on a floor (no faults applied).
    pub fn render_at(&mut self, floor: i32, pose: Pose2) -> Result<RenderOutput, SimError> {
        self.with_view(floor, pose, |r, camera, walls, prims| {
            r.render(camera, pose, walls, prims)
        })
    }

    /// The instance buffer of [`Sim::render_at`] (the same ids), without shading: what a view
    /// from there would show, for predictions.
    pub fn instances_at(&mut self, floor: i32, pose: Pose2) -> Result<Vec<u32>, SimError> {
        self.with_view(floor, pose, |r, camera, walls, prims| {
            r.render_instances(camera, pose, walls, prims)
        })
    }

    /// The frame a robot at `pose` on `floor` would take (instances and depth as
    /// [`Sim::observe`] has them before the depth fault, colour left black) and its instance
    /// buffer: what the robot would see and act on from there, for predictions.
    pub fn unshaded_frame_at(
        &mut self,
        floor: i32,
        pose: Pose2,
    ) -> Result<(Frame, Vec<u32>), SimError> {
        let camera = self.robot.camera;
        let out = self.with_view(floor, pose, |r, camera, walls, prims| {
            r.render_unshaded(camera, pose, walls, prims)
        })?;
        let frame = Frame {
            seq: 0,
            width: out.width,
            height: out.height,
            rgb: Arc::new(out.rgb),
            depth_m: Arc::new(out.depth_m),
            camera,
            base_pose: pose,
        };
        Ok((frame, out.instance))
    }

    /// How many pixels of `instance` a frame from `pose` on `floor` would show (the count of
    /// [`Sim::instances_at`]), rendering only the part of the view the thing can cover.
    pub fn instance_pixels_at(
        &mut self,
        floor: i32,
        pose: Pose2,
        instance: u32,
    ) -> Result<usize, SimError> {
        self.with_view(floor, pose, |r, camera, walls, prims| {
            r.count_instance(camera, pose, walls, prims, instance)
        })
    }

    /// Runs `f` with the renderer and what a view from `pose` on `floor` draws: the robot's
    /// camera, the floor's walls and the things seen from there.
    fn with_view<T>(
        &mut self,
        floor: i32,
        pose: Pose2,
        f: impl FnOnce(&mut Renderer, &Camera, &FloorRaster, &[Prim]) -> T,
    ) -> Result<T, SimError> {
        let prims = self.prims(floor, pose.position());
        let camera = self.robot.camera;
        let walls = self
            .walls
            .get(&floor)
            .ok_or(SimError::UnknownFloor(floor))?;
        Ok(f(&mut self.renderer, &camera, walls, &prims))
    }

    /// The frame kept under `seq`.
    pub fn stored_frame(&self, seq: u64) -> Option<&StoredFrame> {
        self.frames.iter().find(|f| f.seq == seq)
    }

    /// The most recent frame.
    pub fn latest_frame(&self) -> Option<&StoredFrame> {
        self.frames.back()
    }
}

/// The costmap's cells per floor-map cell along each axis (2: a 5 cm map gives a 2.5 cm
/// costmap, as Nav2 setups for manipulation use; each halving of the cell brings the approach
/// pose about a centimetre closer to furniture, within the arm's reach of a table's edge).
pub const COSTMAP_SPLIT: u32 = 2;

/// How far (metres, furniture centre to object) furniture counts as near one of the task's
/// objects: the room it is in, about.
pub const CLUTTER_FOCUS_RADIUS_M: f64 = 4.0;
/// How much likelier a distractor goes on the furniture a task's object stands on than on
/// other furniture near it (the pick decision looks at that furniture).
pub const CLUTTER_ON_TARGETS_WEIGHT: f64 = 8.0;
/// Beside a task's object: within this many metres of it along its furniture, about what the
/// head camera shows around it from where the robot picks it.
pub const CLUTTER_BESIDE_M: f64 = 0.6;
/// Distractors in a row that fit nowhere before a clutter level stops placing (the surfaces
/// near the task's objects are full).
const CLUTTER_MISSES: u32 = 12;

/// Whether a placement role is the distractors'.
fn is_distractors(role: &str) -> bool {
    matches!(role, "distractors" | "distractor")
}

/// A clutter level's distractors (see [`Clutter`]): the scene's distractors are replaced by
/// `level`'s count of objects drawn from its distractor pools (and their `clutter_pool`s: the
/// paper's clutter categories a scene keeps apart from its everyday pool), placed on the
/// furniture the task's objects (`focus`) stand on — three times as likely as any other — and
/// on the surfaces within [`CLUTTER_FOCUS_RADIUS_M`] of them; without such furniture, on the
/// scene's distractor slots. From its own random stream, so the rest of the scene is the same
/// at every level. Fewer are placed only when the surfaces are full.
fn place_clutter(
    level: Clutter,
    scene: &Scene,
    focus: &[bumble_bundle::model::ObjectFilter],
    furniture: &[SimFurniture],
    objects: &mut Vec<SimObject>,
    reachable: &dyn Fn(&SimFurniture, Point2<f64>) -> bool,
    seed: u64,
) -> Result<(), SimError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xc1a5_5e1f_0cc0_5eed);
    objects.retain(|o| !is_distractors(&o.role));
    let placements: Vec<_> = scene
        .random
        .iter()
        .filter(|p| is_distractors(&p.role))
        .collect();
    let pool: Vec<&ObjectSpec> = placements
        .iter()
        .flat_map(|p| p.pool.iter().chain(p.clutter_pool.iter()))
        .collect();
    if pool.is_empty() {
        return Ok(());
    }
    let slot_names: BTreeSet<&str> = scene
        .random
        .iter()
        .flat_map(|p| p.slots.iter().filter_map(|s| s.on.as_deref()))
        .collect();
    let surface = |f: &SimFurniture| {
        slot_names.contains(f.id.as_str())
            || matches!(f.kind.as_str(), "table" | "counter" | "desk" | "shelf")
    };
    let targets: Vec<&SimObject> = objects
        .iter()
        .filter(|o| focus.iter().any(|f| o.matches(f)))
        .collect();
    // (furniture, weight, where along it a task's object stands: spots are drawn near it)
    let mut weights: Vec<(usize, f64, Option<f64>)> = Vec::new();
    for (i, f) in furniture.iter().enumerate().filter(|(_, f)| surface(f)) {
        let mut w: f64 = 0.0;
        let mut along = None;
        for t in targets.iter().filter(|t| t.floor == f.floor) {
            if t.on.as_deref() == Some(f.id.as_str()) {
                w = w.max(CLUTTER_ON_TARGETS_WEIGHT);
                let local = Pose2::new(f.center[0], f.center[1], f.yaw_rad)
                    .inverse_transform_point(t.pose.position());
                along.get_or_insert(local.x);
            } else if (Point2::new(f.center[0], f.center[1]) - t.pose.position()).norm()
                <= CLUTTER_FOCUS_RADIUS_M
            {
                w = w.max(1.0);
            }
        }
        if w > 0.0 {
            weights.push((i, w, along));
        }
    }
    if weights.is_empty() {
        // no task objects (or none near a surface): the scene's own distractor slots
        weights = furniture
            .iter()
            .enumerate()
            .filter(|(_, f)| {
                placements.iter().any(|p| {
                    p.slots
                        .iter()
                        .any(|s| s.on.as_deref() == Some(f.id.as_str()))
                })
            })
            .map(|(i, _)| (i, 1.0, None))
            .collect();
    }
    if weights.is_empty() {
        return Ok(());
    }
    let (lo, hi) = level.range();
    let count = rng.random_range(lo..=hi);
    let mut suffix: BTreeMap<String, u32> = BTreeMap::new();
    let mut misses = 0;
    let mut placed_n = 0;
    while placed_n < count {
        let spec = pool[rng.random_range(0..pool.len())];
        let base = spec.id.value.clone();
        let n = suffix.entry(base.clone()).or_insert(0);
        *n += 1;
        let mut obj = blank_object(spec, "distractors")?;
        obj.id = format!("{base}_{n}");
        // one surface by weight first, then the others heaviest first
        let total: f64 = weights.iter().map(|(_, w, _)| w).sum();
        let mut pick = rng.random_range(0.0..total);
        let first = weights
            .iter()
            .position(|(_, w, _)| {
                pick -= w;
                pick < 0.0
            })
            .unwrap_or(0);
        let mut order: Vec<usize> = (0..weights.len()).filter(|&k| k != first).collect();
        order.sort_by(|&a, &b| weights[b].1.total_cmp(&weights[a].1).then(a.cmp(&b)));
        order.insert(0, first);
        let mut placed = false;
        for k in order {
            let f = &furniture[weights[k].0];
            let reach = |p: Point2<f64>| reachable(f, p);
            // beside the task's object first (what the camera sees when the robot picks it),
            // then anywhere on the surface
            let near = weights[k].2.and_then(|x| {
                spot_on_top_near(f, &obj, objects, &reach, &mut rng, 200, Some(x), None)
            });
            if let Some(pose) = near
                .or_else(|| spot_on_top_near(f, &obj, objects, &reach, &mut rng, 200, None, None))
            {
                obj.floor = f.floor;
                obj.pose = pose;
                obj.base_z_m = f.size_m[2];
                obj.on = Some(f.id.clone());
                placed = true;
                break;
            }
        }
        if placed {
            objects.push(obj);
            placed_n += 1;
            misses = 0;
        } else {
            // no room for this one: a smaller one may still fit, until the surfaces are full
            misses += 1;
            if misses >= CLUTTER_MISSES {
                break;
            }
        }
    }
    Ok(())
}

fn place_fixed(
    spec: &ObjectSpec,
    furniture: &[SimFurniture],
    role: &str,
) -> Result<SimObject, SimError> {
    let mut o = blank_object(spec, role)?;
    if let Some(on) = &spec.on {
        let f = furniture.iter().find(|f| f.id == on.value).ok_or_else(|| {
            SimError::Scene(format!(
                "object `{}` stands on unknown furniture `{}`",
                spec.id.value, on.value
            ))
        })?;
        let off = spec.at.unwrap_or([0.0, 0.0]);
        let p = Pose2::new(f.center[0], f.center[1], f.yaw_rad)
            .transform_point(Point2::new(off[0], off[1]));
        o.floor = f.floor;
        o.pose = Pose2::new(p.x, p.y, f.yaw_rad + spec.yaw_rad);
        o.base_z_m = f.size_m[2];
        o.on = Some(f.id.clone());
        return Ok(o);
    }
    match (spec.floor, spec.at) {
        (Some(floor), Some(at)) => {
            o.floor = floor;
            o.pose = Pose2::new(at[0], at[1], spec.yaw_rad);
            Ok(o)
        }
        _ => Err(SimError::Scene(format!(
            "object `{}` needs `on`, or `floor` and `at`",
            spec.id.value
        ))),
    }
}

fn blank_object(spec: &ObjectSpec, role: &str) -> Result<SimObject, SimError> {
    if !spec.size_m.iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(SimError::Scene(format!(
            "object `{}` needs a positive size, got {:?}",
            spec.id.value, spec.size_m
        )));
    }
    Ok(SimObject {
        id: spec.id.value.clone(),
        category: spec.category.clone(),
        label: default_label(spec),
        shape: parse_shape(spec)?,
        size_m: spec.size_m,
        color: color::or(spec.color.as_deref(), default_color(&spec.category)),
        floor: spec.floor.unwrap_or(1),
        pose: Pose2::new(0.0, 0.0, spec.yaw_rad),
        base_z_m: 0.0,
        on: None,
        attributes: spec.attributes.clone(),
        tags: spec.tags.clone(),
        role: role.to_string(),
        instance: 0,
        held: false,
    })
}

/// Whether a base can stand on free ground (walls and furniture) with `p` within the arm's reach
/// (less a margin), so an object placed there can be picked up.
pub(crate) fn arm_can_reach(
    fl: &Floor,
    furniture: &[SimFurniture],
    p: Point2<f64>,
    reach_m: f64,
) -> bool {
    let radius = fl.inflated.radius_m();
    let overlays: Vec<Overlay> = furniture
        .iter()
        .filter(|f| f.floor == fl.id)
        .map(SimFurniture::overlay)
        .collect();
    let max_r = reach_m - 0.08;
    let mut r = radius;
    while r <= max_r {
        for k in 0..48 {
            let a = f64::from(k) * std::f64::consts::TAU / 48.0;
            let q = p + Vector2::new(a.cos(), a.sin()) * r;
            let free = fl
                .grid
                .world_to_cell(q.x, q.y)
                .is_some_and(|c| !fl.inflated.is_blocked(c))
                && overlays.iter().all(|o| o.distance_m(q) >= radius + 0.02);
            if free {
                return true;
            }
        }
        r += 0.04;
    }
    false
}

/// A free spot on a furniture top near its edge (so the arm can reach it from the side: a spot
/// the arm cannot reach from free ground is drawn again), not overlapping objects already there.
fn spot_on_top(
    f: &SimFurniture,
    obj: &SimObject,
    placed: &[SimObject],
    reachable: &dyn Fn(Point2<f64>) -> bool,
    rng: &mut ChaCha8Rng,
    tries: usize,
) -> Option<Pose2> {
    spot_on_top_near(f, obj, placed, reachable, rng, tries, None, Some(0.22))
}

/// [`spot_on_top`], within [`CLUTTER_BESIDE_M`] of `along` (metres along the furniture's
/// long side from its centre) when given, and within `band` of a long edge when given (else
/// anywhere on the top the arm reaches).
#[allow(clippy::too_many_arguments)]
fn spot_on_top_near(
    f: &SimFurniture,
    obj: &SimObject,
    placed: &[SimObject],
    reachable: &dyn Fn(Point2<f64>) -> bool,
    rng: &mut ChaCha8Rng,
    tries: usize,
    along: Option<f64>,
    band: Option<f64>,
) -> Option<Pose2> {
    let r = obj.size_m[0].max(obj.size_m[1]) / 2.0;
    let (hx, hy) = (f.size_m[0] / 2.0 - r - 0.03, f.size_m[1] / 2.0 - r - 0.03);
    if hx < 0.0 || hy < 0.0 {
        return None;
    }
    let (x_lo, x_hi) = match along {
        Some(x) => (
            (x - CLUTTER_BESIDE_M).max(-hx),
            (x + CLUTTER_BESIDE_M).min(hx),
        ),
        None => (-hx, hx),
    };
    if x_lo > x_hi {
        return None;
    }
    let frame = Pose2::new(f.center[0], f.center[1], f.yaw_rad);
    for _ in 0..tries {
        let lx = rng.random_range(x_lo..=x_hi);
        let ly = rng.random_range(-hy..=hy);
        // keep within `band` of the nearest long edge
        let ly = match band {
            Some(band) if hy > band => ly.signum() * (hy - (hy - ly.abs()).min(band)),
            _ => ly,
        };
        let p = frame.transform_point(Point2::new(lx, ly));
        let clear = placed
            .iter()
            .filter(|o| o.on.as_deref() == Some(f.id.as_str()))
            .all(|o| {
                let ro = o.size_m[0].max(o.size_m[1]) / 2.0;
                (o.pose.position() - p).norm() > r + ro + 0.03
            });
        if clear && reachable(p) {
            return Some(Pose2::new(p.x, p.y, f.yaw_rad));
        }
    }
    None
}
