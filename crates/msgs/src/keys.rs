//! Every key expression UMR uses, built here and nowhere else.
//!
//! The layout follows DESIGN §4. Robot and agent ids become single chunks, so they must be
//! valid key chunks themselves: [`valid_id`] is the check every config and request goes through.

/// The sim's clock.
pub const CLOCK: &str = "umr/clock";
/// Every robot's state (subscribe to this for the fleet).
pub const ALL_ROBOT_STATES: &str = "umr/robot/*/state";
/// Every task event of every robot.
pub const ALL_TASK_EVENTS: &str = "umr/robot/*/task/event";
/// Every robot's localization (navigation of the other robots follows it).
pub const ALL_LOCALIZATIONS: &str = "umr/robot/*/localization";
/// Every robot's plan.
pub const ALL_SCHEDULES: &str = "umr/schedule/*";
/// Every liveliness token of every agent.
pub const ALL_ALIVE: &str = "umr/alive/**";
/// The robot managers' tokens: which robots are online.
pub const ALL_ROBOT_MANAGERS_ALIVE: &str = "umr/alive/robot-manager/*";
/// In place of a robot id in a `robot_*` builder: every robot's key of that kind
/// (`robot_cmd_vel(ANY_ROBOT)` is `umr/robot/*/cmd_vel`).
pub const ANY_ROBOT: &str = "*";

/// Queryables of the scheduling agent.
pub const SCHEDULING_QUOTE: &str = "umr/scheduling/quote";
pub const SCHEDULING_BOOK: &str = "umr/scheduling/book";
pub const SCHEDULING_CONFIRM: &str = "umr/scheduling/confirm";
pub const SCHEDULING_CANCEL: &str = "umr/scheduling/cancel";
/// Booking changes published by the scheduling agent (status, robot, planned times).
pub const BOOKING_EVENTS: &str = "umr/booking/event";

/// All queryables of the kbase agent live under this prefix.
pub const KBASE_PREFIX: &str = "umr/kbase";

/// Queryable of the launcher: stop, start or kill one process ([`crate::LaunchCommand`]).
pub const LAUNCH_CONTROL: &str = "umr/launch/control";

/// Queryable of the sim: scenario commands ([`crate::SimCommand`] → [`crate::SimReply`]).
pub const SIM_CONTROL: &str = "umr/sim/control";
/// The sim's counters ([`crate::SimStats`]), once a simulated second.
pub const SIM_STATS: &str = "umr/sim/stats";

/// Whether `id` can name a robot or agent instance: one key chunk of ASCII letters, digits,
/// `-` and `_`, not starting with `@`, at most 64 bytes.
pub fn valid_id(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= 64
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
}

fn robot(id: &str, leaf: &str) -> String {
    debug_assert!(
        id == ANY_ROBOT || valid_id(id),
        "robot id `{id}` is not a valid key chunk"
    );
    format!("umr/robot/{id}/{leaf}")
}

/// robot-manager → all: pose, floor, battery, status, task, progress text.
pub fn robot_state(id: &str) -> String {
    robot(id, "state")
}
/// executing-manager → robot-manager: start or abort a task.
pub fn robot_task(id: &str) -> String {
    robot(id, "task")
}
/// robot side → server: accepted, step started, done, failed.
pub fn robot_task_event(id: &str) -> String {
    robot(id, "task/event")
}
/// sim → navigation: odometry (pose estimate from wheel encoders, with noise).
pub fn robot_odom(id: &str) -> String {
    robot(id, "odom")
}
/// sim → tests and monitor only: the true pose.
pub fn robot_ground_truth(id: &str) -> String {
    robot(id, "ground_truth")
}
/// sim → navigation: depth camera scan.
pub fn robot_scan(id: &str) -> String {
    robot(id, "scan")
}
/// sim → navigation: planar laser scan (optional sensor).
pub fn robot_laser(id: &str) -> String {
    robot(id, "laser")
}
/// navigation → sim: velocity command.
pub fn robot_cmd_vel(id: &str) -> String {
    robot(id, "cmd_vel")
}
/// behaviour planner → navigation.
pub fn robot_nav_goal(id: &str) -> String {
    robot(id, "nav/goal")
}
/// navigation → behaviour planner.
pub fn robot_nav_status(id: &str) -> String {
    robot(id, "nav/status")
}
/// navigation → onboard UI and the people around: "excuse me", with the way the robot means to
/// take ([`crate::ExcuseMe`]).
pub fn robot_nav_excuse(id: &str) -> String {
    robot(id, "nav/excuse")
}
/// behaviour planner → onboard UI: text, speech, buttons.
pub fn robot_ui_show(id: &str) -> String {
    robot(id, "ui/show")
}
/// onboard UI (or a scripted person) → behaviour planner: a button press.
pub fn robot_ui_press(id: &str) -> String {
    robot(id, "ui/press")
}
/// interface → robot side: telepresence commands ([`crate::TeleopRequest`]: a command and
/// the user who sent it).
pub fn robot_teleop(id: &str) -> String {
    robot(id, "teleop")
}
/// sim → interface: camera image (a queryable: `get` it with a [`crate::CameraRequest`]).
pub fn robot_camera(id: &str) -> String {
    robot(id, "camera")
}
/// sim → all: collision events of this robot.
pub fn robot_collision(id: &str) -> String {
    robot(id, "collision")
}
/// behaviour planner ↔ sim: elevator ride requests and arrivals of this robot
/// ([`crate::ElevatorRide`]).
pub fn robot_elevator(id: &str) -> String {
    robot(id, "elevator")
}
/// scheduling → all: the current plan of one robot.
pub fn schedule(robot_id: &str) -> String {
    debug_assert!(valid_id(robot_id));
    format!("umr/schedule/{robot_id}")
}
/// A queryable of the kbase agent, e.g. `kbase("bookings/list")`.
pub fn kbase(path: &str) -> String {
    format!("{KBASE_PREFIX}/{path}")
}
/// Liveliness token of one agent instance (e.g. `alive("navigation", "cobot1")`).
pub fn alive(agent: &str, instance: &str) -> String {
    debug_assert!(valid_id(agent) && valid_id(instance));
    format!("umr/alive/{agent}/{instance}")
}

/// robot manager → behaviour planner: checked task commands ([`crate::PlanCommand`]).
pub fn robot_plan_command(id: &str) -> String {
    robot(id, "plan/command")
}
/// behaviour planner → robot manager: what the planner is doing ([`crate::PlanStatus`]).
pub fn robot_plan_status(id: &str) -> String {
    robot(id, "plan/status")
}
/// sim (battery driver) → robot side: state of charge ([`crate::BatteryState`]).
pub fn robot_battery(id: &str) -> String {
    robot(id, "battery")
}
/// behaviour planner → navigation's safety layer: telepresence drive commands
/// ([`crate::TeleopDrive`]).
pub fn robot_nav_teleop(id: &str) -> String {
    robot(id, "nav/teleop")
}

/// navigation → robot manager, monitor: the pose estimate ([`crate::Localization`]).
pub fn robot_localization(id: &str) -> String {
    robot(id, "localization")
}

/// The robot id in a key built by one of the `robot_*` builders.
pub fn robot_id_of(key: &str) -> Option<&str> {
    let rest = key.strip_prefix("umr/robot/")?;
    let id = rest.split('/').next()?;
    valid_id(id).then_some(id)
}

// scenario
/// Every robot's true pose (the scenario runner records trajectories from it).
pub const ALL_GROUND_TRUTHS: &str = "umr/robot/*/ground_truth";
/// Every robot's collisions.
pub const ALL_COLLISIONS: &str = "umr/robot/*/collision";
/// What every robot's screen shows (the scenario runner answers its asks).
pub const ALL_UI_SHOWS: &str = "umr/robot/*/ui/show";

#[cfg(test)]
mod scenario_tests {
    use super::*;

    #[test]
    fn every_robot_wildcard_is_its_builder_with_a_star() {
        for (all, one) in [
            (ALL_GROUND_TRUTHS, robot_ground_truth("cobot1")),
            (ALL_COLLISIONS, robot_collision("cobot1")),
            (ALL_UI_SHOWS, robot_ui_show("cobot1")),
        ] {
            assert_eq!(all.replace('*', "cobot1"), one);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_robot_makes_the_fleet_wide_key() {
        assert_eq!(robot_cmd_vel(ANY_ROBOT), "umr/robot/*/cmd_vel");
        assert_eq!(robot_state(ANY_ROBOT), ALL_ROBOT_STATES);
        assert_eq!(robot_id_of(&robot_camera(ANY_ROBOT)), None);
    }

    #[test]
    fn ids_are_single_chunks() {
        assert!(valid_id("cobot2"));
        assert!(valid_id("nav_1-a"));
        for bad in ["", "a/b", "*", "**", "@x", "a b", "é"] {
            assert!(!valid_id(bad), "{bad:?} accepted");
        }
    }

    #[test]
    fn robot_keys_round_trip_their_id() {
        for key in [
            robot_state("cobot2"),
            robot_task_event("cobot2"),
            robot_nav_goal("cobot2"),
        ] {
            assert_eq!(robot_id_of(&key), Some("cobot2"), "{key}");
        }
        assert_eq!(robot_id_of("umr/clock"), None);
        assert_eq!(robot_state("cobot2"), "umr/robot/cobot2/state");
    }
}

// scheduling
//
// Parsers for the keys the server-side agents (scheduling, executing manager, interface)
// receive, so that they route a message by what its key is rather than by its suffix.

/// Every robot's depth scans.
pub const ALL_ROBOT_SCANS: &str = "umr/robot/*/scan";

/// The robot id of `key` if it is that robot's `leaf` key (`umr/robot/{id}/{leaf}`).
fn robot_leaf_of<'a>(key: &'a str, leaf: &str) -> Option<&'a str> {
    let id = key
        .strip_prefix("umr/robot/")?
        .strip_suffix(leaf)?
        .strip_suffix('/')?;
    valid_id(id).then_some(id)
}

/// The robot whose state `key` is ([`robot_state`]).
pub fn robot_state_of(key: &str) -> Option<&str> {
    robot_leaf_of(key, "state")
}

/// The robot whose task events `key` carries ([`robot_task_event`]).
pub fn robot_task_event_of(key: &str) -> Option<&str> {
    robot_leaf_of(key, "task/event")
}

/// The robot whose depth scans `key` carries ([`robot_scan`]).
pub fn robot_scan_of(key: &str) -> Option<&str> {
    robot_leaf_of(key, "scan")
}

/// The robot whose plan `key` is ([`schedule`]).
pub fn schedule_of(key: &str) -> Option<&str> {
    let id = key.strip_prefix("umr/schedule/")?;
    valid_id(id).then_some(id)
}

/// The agent and instance of a liveliness token ([`alive`]).
pub fn alive_of(key: &str) -> Option<(&str, &str)> {
    let (agent, instance) = key.strip_prefix("umr/alive/")?.split_once('/')?;
    (valid_id(agent) && valid_id(instance)).then_some((agent, instance))
}

/// The robot whose robot manager's liveliness token `key` is (`alive("robot-manager", id)`).
pub fn robot_manager_alive_of(key: &str) -> Option<&str> {
    match alive_of(key)? {
        ("robot-manager", robot) => Some(robot),
        _ => None,
    }
}

#[cfg(test)]
mod scheduling_tests {
    use super::*;

    #[test]
    fn server_side_keys_parse_back_to_what_built_them() {
        assert_eq!(robot_state_of(&robot_state("cobot2")), Some("cobot2"));
        assert_eq!(
            robot_task_event_of(&robot_task_event("cobot2")),
            Some("cobot2")
        );
        assert_eq!(robot_state_of(&robot_task_event("cobot2")), None);
        assert_eq!(robot_task_event_of(&robot_state("cobot2")), None);
        assert_eq!(robot_state_of("umr/robot/a/b/state"), None);
        assert_eq!(robot_state_of("umr/robot//state"), None);
        assert_eq!(robot_scan_of(&robot_scan("cobot2")), Some("cobot2"));
        assert_eq!(schedule_of(&schedule("cobot2")), Some("cobot2"));
        assert_eq!(schedule_of("umr/schedule/a/b"), None);
        assert_eq!(
            alive_of(&alive("navigation", "cobot1")),
            Some(("navigation", "cobot1"))
        );
        assert_eq!(
            robot_manager_alive_of(&alive("robot-manager", "cobot1")),
            Some("cobot1")
        );
        assert_eq!(robot_manager_alive_of(&alive("navigation", "cobot1")), None);
        assert_eq!(robot_manager_alive_of("umr/alive/robot-manager/a/b"), None);
        assert_eq!(alive_of("umr/clock"), None);
    }
}
