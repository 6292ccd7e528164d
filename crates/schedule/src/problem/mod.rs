//! The scheduling problem: the JSON instance a user or the scheduling agent writes, and its
//! validated, index-based form that every solver works on.
//!
//! Times are whole seconds (`i64`). A task's `window_s` bounds its *start*; it occupies its robot
//! for `duration_s` (which, for a transport, includes the drive from pickup to drop-off); between
//! two tasks of one robot the robot drives from the first one's `end` location to the second's
//! `start` location. A robot is free from `available_s` at `location`, so its first task starts
//! no earlier than `available_s + travel(location, start)`. Without `robots` the instance is the
//! paper's batch form: one robot with no start location, whose first task only obeys its window.

mod index;
mod instance;
mod invalid;
mod validate;

pub use index::{Problem, RobotP, NO_LOCATION, TIME_LIMIT_S};
pub use instance::{Battery, Fixed, Instance, Objective, Robot, Task};
pub use invalid::InvalidInstance;

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Instance {
        Instance::from_json(
            r#"{"locations":["a","b"],"travel_s":[[0,10],[10,0]],
                "robots":[{"id":"r0","location":0,"available_s":0}],
                "tasks":[{"id":"t0","window_s":[0,100],"duration_s":15,"start":0,"end":1}],
                "objective":"sum_start"}"#,
        )
        .unwrap()
    }

    #[test]
    fn round_trips_json() {
        let i = tiny();
        assert_eq!(Instance::from_json(&i.to_json()).unwrap(), i);
        assert!(i.validate().is_ok());
    }

    #[test]
    fn refuses_bad_input_with_clear_errors() {
        let mut i = tiny();
        i.tasks[0].duration_s = -1;
        assert_eq!(
            i.validate().unwrap_err().to_string(),
            "task \"t0\": duration_s = -1 is negative"
        );
        let mut i = tiny();
        i.tasks[0].window_s = [50, 10];
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("window_s [50, 10] is empty"));
        let mut i = tiny();
        i.travel_s.pop();
        assert_eq!(
            i.validate().unwrap_err(),
            InvalidInstance::MatrixRows {
                rows: 1,
                locations: 2
            }
        );
        let mut i = tiny();
        i.travel_s[1].push(3);
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("row 1 has 3 entries"));
        let mut i = tiny();
        i.tasks[0].end = 7;
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("task \"t0\": end = 7 is not a location index"));
        let mut i = tiny();
        i.robots.as_mut().unwrap()[0].location = 2;
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("robot \"r0\": location = 2 is not a location index"));
        let mut i = tiny();
        i.tasks.push(i.tasks[0].clone());
        assert_eq!(
            i.validate().unwrap_err(),
            InvalidInstance::DuplicateTask("t0".into())
        );
        let mut i = tiny();
        i.tasks[0].fixed = Some(Fixed {
            robot: "r9".into(),
            start_s: 3,
        });
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("robot \"r9\", which does not exist"));
        let mut i = tiny();
        i.travel_s[0][1] = -4;
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("must be >= 0"));
        let mut i = tiny();
        i.travel_s[0][1] = 30;
        i.locations.push("c".into());
        i.travel_s = vec![vec![0, 30, 10], vec![30, 0, 10], vec![10, 10, 0]];
        assert!(i
            .validate()
            .unwrap_err()
            .to_string()
            .contains("0->1 = 30 s but 0->2->1 = 20 s"));
        let e = Instance::from_json(r#"{"locations":[],"travel_s":[],"tasks":[{"id":"x"}]}"#)
            .unwrap_err();
        assert!(e.to_string().contains("missing field `window_s`"), "{e}");
    }
}
