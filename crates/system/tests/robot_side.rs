//! The three robot-side agents as they run in their processes — planner, manager, onboard UI —
//! over a real router: the paper's running example on the office map, with a scripted
//! navigation that arrives, and the Done buttons pressed on the robot's touch-screen page.
//! The test plays the sim (clock, odometry, battery) and navigation.

use std::time::{Duration, Instant};

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use umr_behavior_planner::{PlannerConfig, Site};
use umr_bus::{Router, RouterConfig, Session};
use umr_msgs::{
    keys, BatteryState, ClockTick, NavCommand, NavState, NavStatus, Odometry, Pose, RobotState,
    RobotStatus, SimTime, TaskCommand, TaskEvent, TaskSpec, Twist, UiShow,
};
use umr_onboard_ui::OnboardUiConfig;
use umr_robot_manager::{ManagerConfig, RobotManager};
use umr_runtime::ClockMode;

const R: &str = "cobot1";

async fn open(addr: &str) -> Session {
    umr_bus::open(umr_bus::Config::connect(addr)).await.unwrap()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

async fn press_on_page(port: u16, prompt_id: u64) -> String {
    let body = format!(r#"{{"prompt_id":{prompt_id},"button":"Done"}}"#);
    let req = format!(
        "POST /press HTTP/1.1\r\nHost: robot\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    let mut s = tokio::net::TcpStream::connect(("127.0.0.1", port))
        .await
        .unwrap();
    s.write_all(req.as_bytes()).await.unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).await.unwrap();
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn running_example_over_the_bus() {
    let router = Router::bind("127.0.0.1:0", RouterConfig::default())
        .await
        .unwrap()
        .spawn()
        .unwrap();
    let addr = router.local_addr().to_string();
    // The office map's names (loading the map itself is slow unoptimised; the site test
    // covers it).
    let site = Site::default()
        .with_place("7705", 7)
        .with_place("7005", 7)
        .with_place("dock-1", 7);
    let ui_port = free_port();

    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let stop = |rx: tokio::sync::watch::Receiver<bool>| async move {
        let mut rx = rx;
        let _ = rx.wait_for(|s| *s).await;
    };
    let planner = umr_behavior_planner::build_core(PlannerConfig::new(R, "dock-1"), site).unwrap();
    let planner = tokio::spawn(umr_runtime::run(
        planner,
        open(&addr).await,
        ClockMode::FollowSim,
        stop(stop_rx.clone()),
    ));
    let manager = tokio::spawn(umr_runtime::run(
        RobotManager::new(ManagerConfig::new(R)),
        open(&addr).await,
        ClockMode::FollowSim,
        stop(stop_rx.clone()),
    ));
    let ui = tokio::spawn(umr_onboard_ui::run_agent(
        OnboardUiConfig {
            speak: false,
            ..OnboardUiConfig::new(R, &format!("127.0.0.1:{ui_port}"))
        },
        open(&addr).await,
        stop(stop_rx.clone()),
    ));

    let test = open(&addr).await;
    let goals = test
        .declare_subscriber(keys::robot_nav_goal(R))
        .await
        .unwrap();
    let shows = test
        .declare_subscriber(keys::robot_ui_show(R))
        .await
        .unwrap();
    let events = test
        .declare_subscriber(keys::robot_task_event(R))
        .await
        .unwrap();
    let states = test.declare_subscriber(keys::robot_state(R)).await.unwrap();
    let alive = test
        .liveliness()
        .declare_subscriber(keys::alive("robot-manager", R))
        .history(true)
        .await
        .unwrap();
    tokio::time::timeout(Duration::from_secs(10), alive.recv_async())
        .await
        .expect("the manager's liveliness token")
        .unwrap();

    // The sim's part: the clock (10× real time), odometry and battery.
    let clock = test.clone();
    let sim = tokio::spawn(async move {
        let t0 = Instant::now();
        for step in 0u64.. {
            let now = SimTime(1_700_000_000_000 + t0.elapsed().as_millis() as i64 * 10);
            let tick = ClockTick {
                now,
                rtf: 10.0,
                step,
            };
            let _ = clock.put(keys::CLOCK, umr_msgs::encode(&tick)).await;
            let odom = Odometry {
                stamp: now,
                floor: 7,
                pose: Pose {
                    x: 53.5,
                    y: 15.3,
                    theta: 0.0,
                },
                velocity: Twist::default(),
            };
            let _ = clock
                .put(keys::robot_odom(R), umr_msgs::encode(&odom))
                .await;
            let battery = BatteryState {
                stamp: now,
                charge: 0.9,
                charging: false,
            };
            let _ = clock
                .put(keys::robot_battery(R), umr_msgs::encode(&battery))
                .await;
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });
    // The manager reports the idle robot once the planner is up.
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        assert!(Instant::now() < deadline, "no idle robot state");
        let s = tokio::time::timeout(Duration::from_secs(10), states.recv_async())
            .await
            .unwrap()
            .unwrap();
        let state: RobotState = umr_msgs::decode(s.key_expr().as_str(), s.payload()).unwrap();
        if state.status == RobotStatus::Idle {
            assert_eq!((state.floor, state.battery), (7, 0.9));
            break;
        }
    }
    let start = TaskCommand::Start {
        booking_id: 42,
        spec: TaskSpec::Transport {
            from: "7705".into(),
            to: "7005".into(),
            object: "a bottle of water".into(),
        },
        user: "alice".into(),
        planned_start: SimTime(0),
        planned_end: SimTime(0),
    };
    test.put(keys::robot_task(R), umr_msgs::encode(&start))
        .await
        .unwrap();

    // Play navigation and the people until the task is done.
    let mut texts = vec![];
    let mut goal_names = vec![];
    let mut done = false;
    let deadline = Instant::now() + Duration::from_secs(30);
    while !done {
        assert!(Instant::now() < deadline, "timed out; said {texts:#?}");
        tokio::select! {
            g = goals.recv_async() => {
                let g = g.unwrap();
                let cmd: NavCommand = umr_msgs::decode(g.key_expr().as_str(), g.payload()).unwrap();
                if let NavCommand::Go { goal_id, target, .. } = cmd {
                    goal_names.push(format!("{target:?}"));
                    let status = NavStatus { goal_id, stamp: SimTime(0), state: NavState::Arrived };
                    test.put(keys::robot_nav_status(R), umr_msgs::encode(&status)).await.unwrap();
                }
            }
            s = shows.recv_async() => {
                let s = s.unwrap();
                let show: UiShow = umr_msgs::decode(s.key_expr().as_str(), s.payload()).unwrap();
                texts.push(show.text.clone());
                if !show.buttons.is_empty() {
                    // Give the page's long poll a moment, as a person would take.
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    let reply = press_on_page(ui_port, show.prompt_id).await;
                    assert!(reply.starts_with("HTTP/1.1 200"), "{reply}");
                }
            }
            e = events.recv_async() => {
                let e = e.unwrap();
                let ev: TaskEvent = umr_msgs::decode(e.key_expr().as_str(), e.payload()).unwrap();
                assert!(!matches!(ev, TaskEvent::Failed { .. }), "{ev:?}");
                done = matches!(ev, TaskEvent::Done { booking_id: 42, .. });
            }
        }
    }
    let expected = [
        "Going to 7705 to pick up a bottle of water and bring it to 7005",
        "Please place a bottle of water on me to deliver",
        "Going to 7005 to deliver a bottle of water",
        "Please press 'Done' to release me from my task",
    ];
    assert_eq!(texts[..4], expected, "{texts:#?}");
    assert!(
        goal_names[0].contains("7705") && goal_names[1].contains("7005"),
        "{goal_names:?}"
    );
    let _ = stop_tx.send(true);
    for h in [planner, manager, ui] {
        tokio::time::timeout(Duration::from_secs(10), h)
            .await
            .expect("agent stops")
            .unwrap()
            .unwrap();
    }
    sim.abort();
}
