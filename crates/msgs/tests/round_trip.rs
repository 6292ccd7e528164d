//! Every message type survives encode → decode unchanged, and each refuses a wrong shape.

use umr_msgs::*;

fn round_trip<T>(key: &str, msg: T)
where
    T: serde::Serialize + serde::de::DeserializeOwned + Validate + PartialEq + std::fmt::Debug,
{
    let bytes = encode(&msg);
    let back: T = decode(key, &bytes).unwrap_or_else(|e| panic!("{key}: {e}"));
    assert_eq!(back, msg, "{key}");
    // Every message is a JSON object or tagged value: a bare number never passes as one.
    assert!(decode::<T>(key, b"42").is_err(), "{key} accepted 42");
}

fn pose() -> Pose {
    Pose {
        x: 12.5,
        y: -3.0,
        theta: 1.2,
    }
}

#[test]
fn every_message_round_trips() {
    let t = SimTime(1_700_000_000_000);
    round_trip(
        keys::CLOCK,
        ClockTick {
            now: t,
            rtf: 50.0,
            step: 7,
        },
    );
    round_trip(
        "umr/robot/r/odom",
        Odometry {
            stamp: t,
            floor: 7,
            pose: pose(),
            velocity: Twist {
                vx: 0.5,
                vy: 0.0,
                omega: 0.1,
            },
        },
    );
    round_trip(
        "umr/robot/r/scan",
        Scan {
            stamp: t,
            angle_min: -0.5,
            angle_step: 0.01,
            range_min_m: 0.5,
            range_max_m: 4.0,
            ranges: vec![Some(1.5), None, Some(3.25)],
        },
    );
    round_trip(
        "umr/robot/r/cmd_vel",
        CmdVel {
            stamp: t,
            twist: Twist::default(),
        },
    );
    round_trip(
        "umr/robot/r/collision",
        Collision {
            stamp: t,
            floor: 7,
            x: 1.0,
            y: 2.0,
            with: "wall".into(),
        },
    );
    round_trip(
        "umr/robot/r/camera",
        CameraRequest {
            pan: 0.2,
            tilt: 0.0,
            width: Some(320),
            height: Some(240),
            format: Some("png".into()),
        },
    );
    round_trip(
        "umr/robot/r/camera",
        CameraImage {
            stamp: t,
            format: "png".into(),
            width: 2,
            height: 2,
            data_base64: "AAAA".into(),
        },
    );
    round_trip(
        "umr/robot/r/state",
        RobotState {
            robot: "r".into(),
            stamp: t,
            floor: 7,
            pose: pose(),
            battery: 0.8,
            status: RobotStatus::Executing,
            booking_id: Some(3),
            step: Some("navigate to 7705".into()),
            progress: Some("Going to 7705".into()),
            path: vec![[0.0, 1.0], [2.0, 3.0]],
        },
    );
    for target in [
        NavTarget::Location {
            name: "7705".into(),
        },
        NavTarget::Pose {
            floor: 6,
            pose: pose(),
        },
    ] {
        for cleared in [false, true] {
            round_trip(
                "umr/robot/r/nav/goal",
                NavCommand::Go {
                    goal_id: 1,
                    target: target.clone(),
                    max_speed: Some(0.5),
                    cleared,
                },
            );
        }
    }
    // Written before `cleared` and `too_near` were: both are false.
    let old: NavCommand = serde_json::from_str(
        r#"{"command":"go","goal_id":3,"target":{"target":"location","name":"7705"},"max_speed":null}"#,
    )
    .unwrap();
    assert!(
        matches!(old, NavCommand::Go { cleared: false, .. }),
        "{old:?}"
    );
    let old: NavStatus = serde_json::from_str(
        r#"{"goal_id":3,"stamp":5,"state":"blocked","floor":7,"x":1.0,"y":2.0,"detail":"box"}"#,
    )
    .unwrap();
    assert!(
        matches!(
            old.state,
            NavState::Blocked {
                too_near: false,
                ..
            }
        ),
        "{old:?}"
    );
    round_trip("umr/robot/r/nav/goal", NavCommand::Cancel { goal_id: 1 });
    for state in [
        NavState::Progress {
            distance_left_m: 10.0,
            eta_s: 14.0,
        },
        NavState::Arrived,
        NavState::Blocked {
            floor: 7,
            x: 1.0,
            y: 2.0,
            detail: "trolley".into(),
            too_near: false,
        },
        NavState::Blocked {
            floor: 7,
            x: 1.0,
            y: 2.0,
            detail: "something too near to measure".into(),
            too_near: true,
        },
        NavState::Cancelled,
        NavState::Refused {
            reason: "unknown location".into(),
        },
    ] {
        round_trip(
            "umr/robot/r/nav/status",
            NavStatus {
                goal_id: 1,
                stamp: t,
                state,
            },
        );
    }
    round_trip(
        "umr/robot/r/nav/excuse",
        ExcuseMe {
            stamp: t,
            floor: 7,
            text: "Excuse me, may I pass?".into(),
            path: vec![[60.5, 7.0], [66.0, 7.0]],
        },
    );
    round_trip(
        "umr/robot/r/ui/show",
        UiShow {
            prompt_id: 4,
            text: "Please place a bottle of water on me to deliver".into(),
            speak: true,
            buttons: vec!["Done".into()],
        },
    );
    round_trip(
        "umr/robot/r/ui/press",
        UiPress {
            prompt_id: 4,
            button: "Done".into(),
        },
    );
    for cmd in [
        Teleop::Drive {
            twist: Twist {
                vx: 0.3,
                vy: 0.0,
                omega: 0.0,
            },
        },
        Teleop::Camera {
            pan: 0.1,
            tilt: -0.1,
        },
        Teleop::GoTo {
            floor: 7,
            x: 3.0,
            y: 4.0,
        },
        Teleop::Say {
            text: "hello".into(),
        },
        Teleop::Release,
    ] {
        round_trip("umr/robot/r/teleop", cmd);
    }
    let specs = [
        TaskSpec::GoToRoom {
            room: "7005".into(),
        },
        TaskSpec::Transport {
            from: "7705".into(),
            to: "7005".into(),
            object: "a bottle of water".into(),
        },
        TaskSpec::DeliverMessage {
            room: "7101".into(),
            message: "Meeting moved to 3 PM".into(),
        },
        TaskSpec::Escort {
            from: "elevator-7".into(),
            to: "7412".into(),
        },
        TaskSpec::Telepresence {
            room: "7501".into(),
            duration_s: 1800,
        },
    ];
    for spec in specs {
        round_trip(
            "umr/robot/r/task",
            TaskCommand::Start {
                booking_id: 9,
                spec: spec.clone(),
                user: "alice".into(),
                planned_start: t,
                planned_end: t.plus_secs(300.0),
            },
        );
        for when in [
            TimeRequest::Asap,
            TimeRequest::At(t),
            TimeRequest::Window(t, t.plus_secs(3600.0)),
        ] {
            round_trip(
                keys::SCHEDULING_QUOTE,
                BookingRequest {
                    user: "alice".into(),
                    spec: spec.clone(),
                    when,
                },
            );
        }
    }
    round_trip(
        "umr/robot/r/task",
        TaskCommand::Abort {
            booking_id: 9,
            reason: "cancelled".into(),
        },
    );
    for ev in [
        TaskEvent::Accepted {
            booking_id: 1,
            stamp: t,
        },
        TaskEvent::Step {
            booking_id: 1,
            stamp: t,
            index: 0,
            total: 5,
            description: "navigate to 7705".into(),
        },
        TaskEvent::Leg {
            booking_id: 1,
            stamp: t,
            distance_m: 40.0,
            duration_s: 60.0,
            arrived: true,
        },
        TaskEvent::Done {
            booking_id: 1,
            stamp: t,
            distance_m: 80.0,
        },
        TaskEvent::Failed {
            booking_id: 1,
            stamp: t,
            reason: FailureReason::LowBattery,
            detail: "battery 9%".into(),
            distance_m: 10.0,
        },
    ] {
        round_trip("umr/robot/r/task/event", ev);
    }
    for reply in [
        QuoteReply::Fits {
            booking_id: Some(5),
            robot: "cobot1".into(),
            start: t,
            end: t.plus_secs(600.0),
        },
        QuoteReply::DoesNotFit {
            reason: "collides".into(),
            conflicts: vec![1, 2],
            proposals: vec![t.plus_secs(1200.0)],
        },
        QuoteReply::Invalid {
            error: "unknown room 9999".into(),
        },
    ] {
        round_trip(keys::SCHEDULING_QUOTE, reply);
    }
    round_trip(
        keys::SCHEDULING_CANCEL,
        CancelRequest {
            booking_id: 5,
            user: "alice".into(),
            admin: false,
        },
    );
    round_trip(
        "umr/schedule/cobot1",
        RobotPlan {
            robot: "cobot1".into(),
            stamp: t,
            tasks: vec![PlannedTask {
                booking_id: 5,
                user: "alice".into(),
                spec: TaskSpec::GoToRoom {
                    room: "7005".into(),
                },
                start: t,
                end: t.plus_secs(60.0),
                start_location: "7705".into(),
                end_location: "7005".into(),
            }],
            charges: vec![PlannedCharge {
                start: t.plus_secs(60.0),
                end: t.plus_secs(3660.0),
                dock: "dock-1".into(),
            }],
        },
    );
    // A plan without charge stops (as older agents write it) still reads.
    let plan: RobotPlan =
        serde_json::from_str(r#"{"robot":"cobot1","stamp":0,"tasks":[]}"#).unwrap();
    assert!(plan.charges.is_empty());
    round_trip(
        "umr/robot/cobot1/task",
        TaskCommand::Charge {
            reason: "a charge stop before booking #5".into(),
        },
    );
}

#[test]
fn validation_refuses_bad_values() {
    // JSON has no NaN, but a number too large for f64 is refused by the parser.
    assert!(decode::<Pose>("k", br#"{"x":1e999,"y":0,"theta":0}"#).is_err());
    let bad_battery = br#"{"robot":"r","stamp":0,"floor":7,"pose":{"x":0,"y":0,"theta":0},
        "battery":1.5,"status":"idle","booking_id":null,"step":null,"progress":null}"#;
    assert!(matches!(
        decode::<RobotState>("k", bad_battery),
        Err(MsgError::Invalid { .. })
    ));
    let empty_object = br#"{"user":"alice","spec":{"kind":"transport","from":"7705","to":"7005","object":"  "},"when":"asap"}"#;
    let err = decode::<BookingRequest>("k", empty_object).unwrap_err();
    assert!(err.to_string().contains("object"), "{err}");
    let unknown_kind = br#"{"user":"alice","spec":{"kind":"fly","room":"7705"},"when":"asap"}"#;
    assert!(matches!(
        decode::<BookingRequest>("k", unknown_kind),
        Err(MsgError::WrongShape { .. })
    ));
    let hostile_user = br#"{"user":"<script>","spec":{"kind":"goto","room":"7705"},"when":"asap"}"#;
    assert!(decode::<BookingRequest>("k", hostile_user).is_err());
    let long_path: Vec<[f64; 2]> = (0..=MAX_EXCUSE_POINTS).map(|i| [i as f64, 0.0]).collect();
    let excuse = |text: &str, path: &[[f64; 2]]| {
        encode(&ExcuseMe {
            stamp: SimTime(0),
            floor: 7,
            text: text.into(),
            path: path.to_vec(),
        })
    };
    let err = decode::<ExcuseMe>("k", &excuse("Excuse me", &long_path)).unwrap_err();
    assert!(err.to_string().contains("points"), "{err}");
    let err = decode::<ExcuseMe>("k", &excuse(" ", &[[1.0, 2.0]])).unwrap_err();
    assert!(err.to_string().contains("text"), "{err}");
    let backwards =
        br#"{"user":"bob","spec":{"kind":"goto","room":"7705"},"when":{"window":[10,5]}}"#;
    assert!(decode::<BookingRequest>("k", backwards).is_err());
}
