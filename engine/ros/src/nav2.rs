//! Nav2 error codes and bumble's failure kinds, both ways.
//!
//! Jazzy's `NavigateToPose` result carries the error code of the behaviour-tree node that
//! failed: planner codes (`ComputePathToPose`, 200–299), controller codes (`FollowPath`,
//! 100–199), behaviour codes (700–799) or the navigator's own (9000–9999). Humble has no result
//! fields, so there every abort is [`FailureKind::Backend`] with the goal status.

use bumble_core::FailureKind;

/// Nav2 error codes bumble maps (names as in `nav2_msgs`).
pub mod code {
    /// No error.
    pub const NONE: u16 = 0;
    /// Controller: unknown.
    pub const CONTROLLER_UNKNOWN: u16 = 100;
    /// Controller: TF error.
    pub const CONTROLLER_TF_ERROR: u16 = 102;
    /// Controller: invalid path.
    pub const INVALID_PATH: u16 = 103;
    /// Controller: patience exceeded.
    pub const PATIENCE_EXCEEDED: u16 = 104;
    /// Controller: failed to make progress (blocked).
    pub const FAILED_TO_MAKE_PROGRESS: u16 = 105;
    /// Controller: no valid control (would collide).
    pub const NO_VALID_CONTROL: u16 = 106;
    /// Planner: unknown.
    pub const PLANNER_UNKNOWN: u16 = 200;
    /// Planner: TF error.
    pub const PLANNER_TF_ERROR: u16 = 202;
    /// Planner: start outside the map.
    pub const START_OUTSIDE_MAP: u16 = 203;
    /// Planner: goal outside the map.
    pub const GOAL_OUTSIDE_MAP: u16 = 204;
    /// Planner: start occupied.
    pub const START_OCCUPIED: u16 = 205;
    /// Planner: goal occupied.
    pub const GOAL_OCCUPIED: u16 = 206;
    /// Planner: timeout.
    pub const PLANNER_TIMEOUT: u16 = 207;
    /// Planner: no valid path.
    pub const NO_VALID_PATH: u16 = 208;
    /// Behaviour: timeout.
    pub const BEHAVIOR_TIMEOUT: u16 = 702;
    /// Behaviour: TF error.
    pub const BEHAVIOR_TF_ERROR: u16 = 703;
    /// Behaviour: collision ahead.
    pub const COLLISION_AHEAD: u16 = 704;
    /// Navigator: unknown.
    pub const NAVIGATOR_UNKNOWN: u16 = 9000;
    /// Navigator: behaviour tree failed to load.
    pub const FAILED_TO_LOAD_BEHAVIOR_TREE: u16 = 9001;
    /// Navigator: TF error.
    pub const NAVIGATOR_TF_ERROR: u16 = 9002;
    /// Navigator: timeout.
    pub const NAVIGATOR_TIMEOUT: u16 = 9003;
}

/// The failure kind of a Nav2 error code, and the code's name.
pub fn failure_of(error_code: u16) -> (FailureKind, &'static str) {
    use code::*;
    match error_code {
        NO_VALID_PATH => (FailureKind::PathBlocked, "NO_VALID_PATH"),
        FAILED_TO_MAKE_PROGRESS => (FailureKind::PathBlocked, "FAILED_TO_MAKE_PROGRESS"),
        PATIENCE_EXCEEDED => (FailureKind::PathBlocked, "PATIENCE_EXCEEDED"),
        GOAL_OCCUPIED => (FailureKind::NoPath, "GOAL_OCCUPIED"),
        GOAL_OUTSIDE_MAP => (FailureKind::NoPath, "GOAL_OUTSIDE_MAP"),
        START_OUTSIDE_MAP => (FailureKind::NoPath, "START_OUTSIDE_MAP"),
        INVALID_PATH => (FailureKind::NoPath, "INVALID_PATH"),
        START_OCCUPIED => (FailureKind::Collision, "START_OCCUPIED"),
        NO_VALID_CONTROL => (FailureKind::Collision, "NO_VALID_CONTROL"),
        COLLISION_AHEAD => (FailureKind::Collision, "COLLISION_AHEAD"),
        CONTROLLER_TF_ERROR => (FailureKind::SensorFault, "TF_ERROR (controller)"),
        PLANNER_TF_ERROR => (FailureKind::SensorFault, "TF_ERROR (planner)"),
        BEHAVIOR_TF_ERROR => (FailureKind::SensorFault, "TF_ERROR (behavior)"),
        NAVIGATOR_TF_ERROR => (FailureKind::SensorFault, "TF_ERROR (navigator)"),
        PLANNER_TIMEOUT => (FailureKind::Backend, "TIMEOUT (planner)"),
        BEHAVIOR_TIMEOUT => (FailureKind::Backend, "TIMEOUT (behavior)"),
        NAVIGATOR_TIMEOUT => (FailureKind::Backend, "TIMEOUT (navigator)"),
        FAILED_TO_LOAD_BEHAVIOR_TREE => (FailureKind::Backend, "FAILED_TO_LOAD_BEHAVIOR_TREE"),
        _ => (FailureKind::Backend, "UNKNOWN"),
    }
}

/// The Nav2 error code a robot (the simulator served over ROS) reports for a failure kind.
pub fn code_of(kind: FailureKind) -> u16 {
    match kind {
        FailureKind::PathBlocked => code::NO_VALID_PATH,
        FailureKind::NoPath => code::GOAL_OUTSIDE_MAP,
        FailureKind::Collision => code::NO_VALID_CONTROL,
        FailureKind::SensorFault => code::CONTROLLER_TF_ERROR,
        _ => code::NAVIGATOR_UNKNOWN,
    }
}

/// A failure kind's stable name (`path_blocked`), as bumble_interfaces results carry it.
pub fn kind_name(kind: FailureKind) -> String {
    serde_json::to_value(kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| "backend".into())
}

/// The failure kind of a name (`path_blocked`); None when unknown. The inverse of
/// [`kind_name`], from the same serde names.
pub fn kind_of(name: &str) -> Option<FailureKind> {
    serde_json::from_value(serde_json::Value::String(name.to_string())).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_sim_navigation_failure_round_trips() {
        for k in [
            FailureKind::PathBlocked,
            FailureKind::NoPath,
            FailureKind::Collision,
            FailureKind::SensorFault,
        ] {
            assert_eq!(failure_of(code_of(k)).0, k);
        }
        assert_eq!(failure_of(9999).0, FailureKind::Backend);
    }

    #[test]
    fn kind_names() {
        assert_eq!(kind_name(FailureKind::OutOfReach), "out_of_reach");
        assert_eq!(kind_of("not_graspable"), Some(FailureKind::NotGraspable));
        assert_eq!(kind_of("nonsense"), None);
    }
}
