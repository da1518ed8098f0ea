//! A minimal decision loop for tests: it asks the oracle the same two-stage questions the
//! agent does, with candidates built from the simulator's own observation and perception (the
//! generators' payloads as docs/contracts.md gives them), and runs the chosen primitive through
//! the backend. No shortcut around the primitives: the oracle only ever sees candidates.
#![allow(dead_code)]

use bumble_bundle::Bundle;
use bumble_bundle::spec::{GeneratorSpec, PrimitiveSpec};
use bumble_core::vlm::{CandidateInfo, Query, VlmRequest};
use bumble_core::{
    Observation, Perception, PrimitiveCall, RobotBackend, Segment, Side, SuccessJudge, Target,
    VlmProvider,
};
use bumble_sim::SimSet;
use serde_json::{Value, json};
use std::collections::BTreeMap;

/// One executed step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepLog {
    pub skill: String,
    pub params: BTreeMap<String, String>,
    pub success: bool,
    pub reason: Option<String>,
    /// The oracle's stage-1 reasoning.
    pub reasoning: String,
}

fn block_on<F: std::future::Future>(f: F) -> F::Output {
    tokio::runtime::Builder::new_current_thread()
        .build()
        .expect("runtime")
        .block_on(f)
}

fn ask(oracle: &dyn VlmProvider, query: Query) -> Value {
    ask_full(oracle, query).json.expect("json")
}

/// The oracle's whole response to `query` (its meta included).
pub fn ask_full(oracle: &dyn VlmProvider, query: Query) -> bumble_core::VlmResponse {
    let req = VlmRequest {
        messages: vec![],
        schema: json!({}),
        schema_name: "t".into(),
        temperature: 0.0,
        max_tokens: 100,
        seed: None,
        query,
    };
    block_on(oracle.complete(&req)).expect("oracle answers")
}

fn target_of(obs: &Observation, seg: &Segment) -> Target {
    let bp = obs
        .frame
        .camera
        .back_project(obs.frame.base_pose, &obs.frame.depth_m, &seg.mask)
        .expect("back-project");
    Target {
        frame_seq: obs.frame.seq,
        bbox: seg.bbox,
        mask: seg.mask.clone(),
        centroid_map: bp.centroid_map().map(|c| [c.x, c.y, c.z]),
        distance_m: bp.nearest_distance_m(),
        valid_points: bp.total - bp.invalid,
        invalid_points: bp.invalid,
    }
}

fn center_pixel(seg: &Segment) -> [u32; 2] {
    let n = seg.mask.count().max(1) as f64;
    let (sx, sy) = seg.mask.iter().fold((0.0, 0.0), |a, (x, y)| {
        (a.0 + f64::from(x), a.1 + f64::from(y))
    });
    let (cx, cy) = (sx / n, sy / n);
    let best = seg.mask.iter().min_by(|a, b| {
        let da = (f64::from(a.0) - cx).powi(2) + (f64::from(a.1) - cy).powi(2);
        let db = (f64::from(b.0) - cx).powi(2) + (f64::from(b.1) - cy).powi(2);
        da.total_cmp(&db)
    });
    best.map_or([0, 0], |(x, y)| [x, y])
}

fn dir_offset(name: &str) -> f64 {
    match name {
        "left" => std::f64::consts::FRAC_PI_2,
        "backward" => std::f64::consts::PI,
        "right" => -std::f64::consts::FRAC_PI_2,
        _ => 0.0,
    }
}

enum Chosen {
    Landmark(String, i32, bumble_geom::Pose2),
    Segment(Target),
    Offset(String, f64, f64),
    Push(String, [f64; 2], f64),
    Side(Side),
    Floor(i32),
}

/// Runs one trial; returns the steps and whether the judge succeeded.
pub fn run(
    bundle: &Bundle,
    set: &mut SimSet,
    instruction: &str,
    max_steps: u32,
) -> (Vec<StepLog>, bool) {
    let skills: Vec<String> = bundle.skills.iter().map(|s| s.name.clone()).collect();
    let mut log = Vec::new();
    for step in 1..=max_steps {
        let obs = set.backend.observe().expect("observe");
        let ans = ask(
            &set.oracle,
            Query::SkillSelection {
                instruction: instruction.into(),
                skills: skills.clone(),
                step,
            },
        );
        let name = ans["skill_name"].as_str().expect("skill_name").to_string();
        let subtask = ans["subtask"].as_str().unwrap_or_default().to_string();
        let reasoning = ans["reasoning"].as_str().unwrap_or_default().to_string();
        let skill = bundle.skill(&name).expect("a skill of the bundle");
        let mut chosen: BTreeMap<String, Chosen> = BTreeMap::new();
        let mut params = BTreeMap::new();
        let mut segs_by_param: BTreeMap<String, (Vec<Segment>, Vec<CandidateInfo>)> =
            BTreeMap::new();
        for (pname, p) in &skill.parameters {
            let generator = p.kind().name();
            let mut cands: Vec<CandidateInfo> = Vec::new();
            let mut segs = Vec::new();
            match &p.generator {
                GeneratorSpec::Landmarks => {
                    let sim = set.handle.lock();
                    for (i, l) in sim
                        .landmarks()
                        .iter()
                        .filter(|l| l.floor == obs.state.floor)
                        .enumerate()
                    {
                        let id = ((b'A' + i as u8) as char).to_string();
                        cands.push(CandidateInfo { id, explanation: String::new(), payload: json!({"landmark": l.id, "floor": l.floor, "pose": [l.pose.x_m, l.pose.y_m, l.pose.yaw_rad]}) });
                    }
                }
                GeneratorSpec::Segments { query } => {
                    segs = set
                        .perception
                        .segments(&obs.frame, query)
                        .expect("segments");
                    for (i, s) in segs.iter().enumerate() {
                        let t = target_of(&obs, s);
                        cands.push(CandidateInfo { id: (i + 1).to_string(), explanation: String::new(), payload: json!({"frame_seq": obs.frame.seq, "segment": i + 1, "bbox": [s.bbox.x_min, s.bbox.y_min, s.bbox.x_max, s.bbox.y_max], "pixel": center_pixel(s), "centroid_map": t.centroid_map, "distance_m": t.distance_m, "label": s.label}) });
                    }
                }
                GeneratorSpec::BaseOffsets { step_m, directions } => {
                    let step_m = *step_m;
                    for dir in directions {
                        let d = dir.name().to_string();
                        let a = dir_offset(&d);
                        let (dx, dy) = (step_m * a.cos(), step_m * a.sin());
                        let end = obs.state.pose.moved(a, step_m);
                        cands.push(CandidateInfo { id: d.clone(), explanation: String::new(), payload: json!({"direction": d, "dx_m": dx, "dy_m": dy, "end_pose": [end.x_m, end.y_m, end.yaw_rad], "feasible": true}) });
                    }
                }
                GeneratorSpec::PushDirections {
                    of,
                    step_m,
                    directions,
                } => {
                    let step_m = *step_m;
                    let Some(Chosen::Segment(t)) = chosen.get(of) else {
                        panic!("push_directions before its object")
                    };
                    let c = t.centroid_map.unwrap_or([0.0, 0.0, 0.0]);
                    // as the generator does: `forward` along the line from the base to the
                    // object's centroid, the others turned from it
                    let base = obs.frame.base_pose;
                    let (dx, dy) = (c[0] - base.x_m, c[1] - base.y_m);
                    let axis = if dx.hypot(dy) > 1e-6 {
                        dy.atan2(dx)
                    } else {
                        base.yaw_rad
                    };
                    for dir in directions {
                        let d = dir.name().to_string();
                        let a = axis + dir_offset(&d);
                        let v = [a.cos(), a.sin()];
                        cands.push(CandidateInfo { id: d.clone(), explanation: String::new(), payload: json!({"direction": d, "direction_map": v, "distance_m": step_m, "end_xy": [c[0] + v[0] * step_m, c[1] + v[1] * step_m], "of": params.get(of)}) });
                    }
                }
                GeneratorSpec::FixedMarks { marks } => {
                    for m in marks {
                        cands.push(CandidateInfo {
                            id: m.id.clone(),
                            explanation: m.explanation.clone(),
                            payload: json!({"id": m.id}),
                        });
                    }
                }
                GeneratorSpec::Floors => {
                    let sim = set.handle.lock();
                    let mut floors: Vec<i32> = sim.world.floors().map(|f| f.id).collect();
                    floors.sort_unstable();
                    for f in floors {
                        cands.push(CandidateInfo {
                            id: f.to_string(),
                            explanation: String::new(),
                            payload: json!({"floor": f}),
                        });
                    }
                }
            }
            if cands.is_empty() {
                break;
            }
            let a = ask(
                &set.oracle,
                Query::Parameter {
                    instruction: instruction.into(),
                    subtask: subtask.clone(),
                    skill: name.clone(),
                    parameter: pname.clone(),
                    generator: generator.into(),
                    candidates: cands.clone(),
                    step,
                },
            );
            let id = a[pname.as_str()]
                .as_str()
                .expect("parameter answer")
                .to_string();
            let k = cands
                .iter()
                .position(|c| c.id == id)
                .expect("a candidate id");
            let c = &cands[k];
            let ch = match &p.generator {
                GeneratorSpec::Landmarks => {
                    let pose = c.payload["pose"].as_array().expect("pose");
                    Chosen::Landmark(
                        c.payload["landmark"].as_str().unwrap_or_default().into(),
                        c.payload["floor"].as_i64().unwrap_or(0) as i32,
                        bumble_geom::Pose2::new(
                            pose[0].as_f64().expect("test data"),
                            pose[1].as_f64().expect("test data"),
                            pose[2].as_f64().expect("test data"),
                        ),
                    )
                }
                GeneratorSpec::Segments { .. } => Chosen::Segment(target_of(&obs, &segs[k])),
                GeneratorSpec::BaseOffsets { .. } => Chosen::Offset(
                    id.clone(),
                    c.payload["dx_m"].as_f64().expect("test data"),
                    c.payload["dy_m"].as_f64().expect("test data"),
                ),
                GeneratorSpec::PushDirections { .. } => Chosen::Push(
                    id.clone(),
                    [
                        c.payload["direction_map"][0].as_f64().expect("test data"),
                        c.payload["direction_map"][1].as_f64().expect("test data"),
                    ],
                    c.payload["distance_m"].as_f64().expect("test data"),
                ),
                GeneratorSpec::FixedMarks { .. } => Chosen::Side(if id == "left" {
                    Side::Left
                } else {
                    Side::Right
                }),
                GeneratorSpec::Floors => Chosen::Floor(id.parse().unwrap_or(0)),
            };
            segs_by_param.insert(pname.clone(), (segs.clone(), cands.clone()));
            params.insert(pname.clone(), id);
            chosen.insert(pname.clone(), ch);
        }
        let first_target = || {
            chosen.values().find_map(|c| {
                if let Chosen::Segment(t) = c {
                    Some(t.clone())
                } else {
                    None
                }
            })
        };
        let call = match &skill.executor {
            PrimitiveSpec::NavigateToPose { .. } => chosen.values().find_map(|c| {
                if let Chosen::Landmark(l, f, p) = c {
                    Some(PrimitiveCall::NavigateToPose {
                        landmark: Some(l.clone()),
                        floor: *f,
                        pose: *p,
                    })
                } else {
                    None
                }
            }),
            PrimitiveSpec::NavigateNear { .. } => {
                first_target().map(|target| PrimitiveCall::NavigateNear { target })
            }
            PrimitiveSpec::Pick { .. } => {
                first_target().map(|target| PrimitiveCall::Pick { target })
            }
            PrimitiveSpec::MoveBaseRelative { .. } => chosen.values().find_map(|c| {
                if let Chosen::Offset(d, dx, dy) = c {
                    Some(PrimitiveCall::MoveBaseRelative {
                        direction: d.clone(),
                        dx_m: *dx,
                        dy_m: *dy,
                    })
                } else {
                    None
                }
            }),
            PrimitiveSpec::Push { .. } => {
                let t = first_target();
                let d = chosen.values().find_map(|c| {
                    if let Chosen::Push(d, v, m) = c {
                        Some((d.clone(), *v, *m))
                    } else {
                        None
                    }
                });
                t.zip(d)
                    .map(
                        |(target, (direction, direction_map, distance_m))| PrimitiveCall::Push {
                            target,
                            direction,
                            direction_map,
                            distance_m,
                        },
                    )
            }
            PrimitiveSpec::OpenDoor { .. } => chosen.values().find_map(|c| {
                if let Chosen::Side(s) = c {
                    Some(PrimitiveCall::OpenDoor { side: *s })
                } else {
                    None
                }
            }),
            PrimitiveSpec::PressButton { action, .. } => {
                first_target().map(|target| PrimitiveCall::PressButton {
                    target,
                    action: *action,
                })
            }
            PrimitiveSpec::SetState { .. } => panic!("the driver does not run set_state skills"),
            PrimitiveSpec::Done { .. } => Some(PrimitiveCall::Done { answer: None }),
        };
        let Some(call) = call else {
            log.push(StepLog {
                skill: name.clone(),
                params,
                success: false,
                reason: Some("no candidates".into()),
                reasoning: reasoning.clone(),
            });
            continue;
        };
        let out = set.backend.execute(&call);
        let is_done = matches!(call, PrimitiveCall::Done { .. });
        log.push(StepLog {
            skill: name,
            params,
            success: out.success,
            reason: out.reason,
            reasoning,
        });
        if is_done {
            break;
        }
    }
    let j = set.judge.judge();
    (log, j.success)
}
