//! Success predicates evaluated on simulator state, each with a detail string saying what was
//! checked and what was found.

use crate::world::{Sim, SimObject};
use bumble_bundle::model::{ObjectFilter, Predicate};
use bumble_core::Judgement;

/// Whether an object matches a filter: category, id (exact or a pool prefix `diet_cola` of
/// `diet_cola_2`), attributes and tags.
pub fn matches(filter: &ObjectFilter, o: &SimObject) -> bool {
    o.matches(filter)
}

fn describe(o: &SimObject) -> String {
    let attrs: Vec<String> = o
        .attributes
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    if attrs.is_empty() {
        format!("{} ({})", o.id, o.category)
    } else {
        format!("{} ({}, {})", o.id, o.category, attrs.join(", "))
    }
}

/// Largest distance of `points` from their total-least-squares line.
pub fn line_residual_m(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    if points.len() < 2 {
        return 0.0;
    }
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p.0 - mx, p.1 - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (ux, uy) = (theta.cos(), theta.sin());
    points
        .iter()
        .map(|p| ((p.0 - mx) * -uy + (p.1 - my) * ux).abs())
        .fold(0.0, f64::max)
}

/// Evaluates a predicate now.
pub fn evaluate(p: &Predicate, sim: &Sim) -> Judgement {
    match p {
        Predicate::Holding(filter) => {
            match sim.robot.holding.as_deref().and_then(|id| sim.object(id)) {
                Some(o) if matches(filter, o) => Judgement {
                    success: true,
                    detail: format!("holding {}", describe(o)),
                },
                Some(o) => Judgement {
                    success: false,
                    detail: format!("holding {}, which does not match", describe(o)),
                },
                None => Judgement {
                    success: false,
                    detail: "holding nothing".into(),
                },
            }
        }
        Predicate::RobotAt { landmark, within_m } => match sim.landmark(landmark) {
            None => Judgement {
                success: false,
                detail: format!("no landmark {landmark}"),
            },
            Some(l) => {
                let d = (l.pose.position() - sim.robot.pose.position()).norm();
                let ok =
                    l.floor == sim.robot.floor && d <= *within_m && sim.robot.in_elevator.is_none();
                Judgement {
                    success: ok,
                    detail: format!(
                        "robot on floor {} is {d:.2} m from {landmark} (floor {}, within {within_m} m)",
                        sim.robot.floor, l.floor
                    ),
                }
            }
        },
        Predicate::ObjectsNear {
            filter,
            landmark,
            within_m,
            min_count,
        } => match sim.landmark(landmark) {
            None => Judgement {
                success: false,
                detail: format!("no landmark {landmark}"),
            },
            Some(l) => {
                let all: Vec<&SimObject> =
                    sim.objects.iter().filter(|o| matches(filter, o)).collect();
                let far: Vec<String> = all
                    .iter()
                    .filter(|o| {
                        o.floor != l.floor
                            || (o.pose.position() - l.pose.position()).norm() > *within_m
                    })
                    .map(|o| o.id.clone())
                    .collect();
                let ok = all.len() >= *min_count as usize && far.is_empty();
                Judgement {
                    success: ok,
                    detail: format!(
                        "{} matching object(s), {} farther than {within_m} m from {landmark}{}",
                        all.len(),
                        far.len(),
                        if far.is_empty() {
                            String::new()
                        } else {
                            format!(": {}", far.join(", "))
                        }
                    ),
                }
            }
        },
        Predicate::Aligned {
            filter,
            tolerance_m,
            min_gap_m,
        } => {
            let objs: Vec<&SimObject> = sim.objects.iter().filter(|o| matches(filter, o)).collect();
            if objs.len() < 2 {
                return Judgement {
                    success: false,
                    detail: format!("{} matching object(s); a row needs at least 2", objs.len()),
                };
            }
            let pts: Vec<(f64, f64)> = objs.iter().map(|o| (o.pose.x_m, o.pose.y_m)).collect();
            let resid = line_residual_m(&pts);
            let mut gap = f64::INFINITY;
            for i in 0..pts.len() {
                for j in i + 1..pts.len() {
                    gap = gap.min((pts[i].0 - pts[j].0).hypot(pts[i].1 - pts[j].1));
                }
            }
            let same_floor = objs.iter().all(|o| o.floor == objs[0].floor);
            let ok = same_floor && resid <= *tolerance_m && gap >= *min_gap_m;
            Judgement {
                success: ok,
                detail: format!(
                    "{} objects: {resid:.2} m from one line (tolerance {tolerance_m} m), closest pair {gap:.2} m apart (minimum {min_gap_m} m)",
                    objs.len()
                ),
            }
        }
        Predicate::State { key, value } => {
            let now = sim.state.get(key);
            Judgement {
                success: now == Some(value),
                detail: format!(
                    "state {key} = {} (wanted {value})",
                    now.map_or("unset", String::as_str)
                ),
            }
        }
        Predicate::AllOf(ps) => {
            let js: Vec<Judgement> = ps.iter().map(|p| evaluate(p, sim)).collect();
            Judgement {
                success: js.iter().all(|j| j.success),
                detail: format!(
                    "all of: [{}]",
                    js.iter()
                        .map(|j| format!("{} {}", if j.success { "✓" } else { "✗" }, j.detail))
                        .collect::<Vec<_>>()
                        .join("; ")
                ),
            }
        }
        Predicate::AnyOf(ps) => {
            let js: Vec<Judgement> = ps.iter().map(|p| evaluate(p, sim)).collect();
            Judgement {
                success: js.iter().any(|j| j.success),
                detail: format!(
                    "any of: [{}]",
                    js.iter()
                        .map(|j| format!("{} {}", if j.success { "✓" } else { "✗" }, j.detail))
                        .collect::<Vec<_>>()
                        .join("; ")
                ),
            }
        }
    }
}
