//! `navigate_near` as every backend does it, so the simulator in process and a robot over ROS 2
//! choose the same goals from the same observation: the target's points from its mask over the
//! depth of the frame it was seen in, approach poses on the floor map plus the obstacles the
//! robot sees ([`bumble_geom::SeenObstacles`]), tried in turn while navigation rejects them.

use crate::robot::{FailureKind, Frame, Outcome};
use bumble_geom::{InflatedMap, Mask, OccupancyGrid, Pose2, SeenObstacles, approach_poses};

/// Approach poses `navigate_near` tries at most (the best and two next-best).
pub const MAX_APPROACH_GOALS: usize = 3;
/// Furthest an approach pose stands from the target's nearest point, metres.
pub const MAX_STANDOFF_M: f64 = 1.0;
/// Motion below this (metres) counts as none when deciding whether a rejected goal left the
/// robot where it was.
pub const STILL_M: f64 = 0.01;

/// The goals for a target seen in `frame` under `mask`: approach poses on `map` (the floor map
/// inflated by the robot radius) with `seen` (the obstacles the robot sees beyond the map:
/// [`seen_obstacles`]; none for a map that holds them all) blocking as well, best first. A failed outcome when the mask has no valid depth (the paper's
/// NaN-depth failure) or there is no free ground next to it.
pub fn goals(
    frame: &Frame,
    mask: &Mask,
    map: &InflatedMap,
    seen: Option<&SeenObstacles>,
) -> Result<Vec<Pose2>, Outcome> {
    let bp = frame
        .camera
        .back_project(frame.base_pose, &frame.depth_m, mask)
        .map_err(|e| {
            Outcome::fail(
                FailureKind::InvalidCall,
                format!("back-projecting the target: {e}"),
            )
        })?;
    if bp.points_map.is_empty() {
        return Err(Outcome::fail(
            FailureKind::DepthInvalid,
            format!(
                "the depth under the target is invalid ({} of {} pixels): the robot cannot tell where it is",
                bp.invalid, bp.total
            ),
        )
        .with("depth_invalid", true));
    }
    let goals = approach_poses(
        map,
        seen,
        &[],
        &bp.points_map,
        frame.base_pose.position(),
        MAX_STANDOFF_M,
        MAX_APPROACH_GOALS,
    );
    if goals.is_empty() {
        return Err(Outcome::fail(
            FailureKind::NoPath,
            "there is no free ground next to the object",
        ));
    }
    Ok(goals)
}

/// The obstacles of a costmap-like `grid` (lethal cells) for a robot on `map` (inflated by the
/// same radius); a failed outcome when the grid cannot be used.
pub fn seen_obstacles(map: &InflatedMap, grid: &OccupancyGrid) -> Result<SeenObstacles, Outcome> {
    SeenObstacles::new(grid, map).map_err(|e| {
        Outcome::fail(
            FailureKind::Backend,
            format!("the obstacle grid cannot be used: {e}"),
        )
    })
}

/// Whether `navigate_near` tries its next goal after this navigation outcome: navigation
/// rejected the goal (no path, or blocked) and the robot did not move.
pub fn try_next(outcome: &Outcome, moved_m: f64) -> bool {
    !outcome.success
        && matches!(
            outcome.failure,
            Some(FailureKind::NoPath | FailureKind::PathBlocked)
        )
        && moved_m < STILL_M
}

/// `navigate_near`'s outcome with the goals it tried and, when it failed, where the robot ended
/// up (map frame, `[x, y, yaw]`, millimetres and milliradians).
pub fn annotate(outcome: Outcome, tried: &[Pose2], ended_at: Pose2) -> Outcome {
    let o = outcome.with("approach_goals_tried", tried.len());
    if o.success {
        o
    } else {
        o.with("ended_at", pose_detail(ended_at))
    }
}

/// A pose as a journal detail, `[x_m, y_m, yaw_rad]` rounded to 1 mm / 1 mrad.
pub fn pose_detail(p: Pose2) -> Vec<f64> {
    let r = |v: f64| {
        let x = (v * 1000.0).round() / 1000.0;
        if x == 0.0 { 0.0 } else { x }
    };
    vec![r(p.x_m), r(p.y_m), r(p.yaw_rad)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rejected_goal_is_retried_only_when_the_robot_stayed() {
        let no_path = Outcome::fail(FailureKind::NoPath, "no path");
        assert!(try_next(&no_path, 0.0));
        assert!(
            !try_next(&no_path, 0.5),
            "the robot moved: it is somewhere else now"
        );
        let blocked = Outcome::fail(FailureKind::PathBlocked, "blocked");
        assert!(try_next(&blocked, 0.001));
        assert!(!try_next(
            &Outcome::fail(FailureKind::SensorFault, "lidar"),
            0.0
        ));
        assert!(!try_next(&Outcome::ok(), 0.0));
    }

    #[test]
    fn a_failure_says_where_the_robot_ended_up() {
        let o = annotate(
            Outcome::fail(FailureKind::PathBlocked, "blocked"),
            &[Pose2::new(1.0, 2.0, 0.0)],
            Pose2::new(1.23456, -0.0001, 3.0),
        );
        assert_eq!(o.details["ended_at"], serde_json::json!([1.235, 0.0, 3.0]));
        assert_eq!(o.details["approach_goals_tried"], serde_json::json!(1));
        let ok = annotate(Outcome::ok(), &[Pose2::default()], Pose2::default());
        assert!(!ok.details.contains_key("ended_at"));
    }
}
