//! The sim agent on a real bus: a router on a free local port, the agent in one session, a
//! client in another.

use std::time::Duration;

use umr_bus::{open, Config, Router, RouterConfig};
use umr_msgs::{
    decode, encode, keys, CameraImage, ClockTick, CmdVel, Odometry, SimReply, SimTime, Twist,
};
use umr_sim::config::RobotSpawn;
use umr_sim::{run_agent, SimAgent, SimConfig, World};

const WAIT: Duration = Duration::from_secs(20);

#[tokio::test]
async fn the_agent_publishes_the_clock_and_odometry_follows_cmd_vel() {
    let router = Router::bind("127.0.0.1:0", RouterConfig::default())
        .await
        .unwrap()
        .spawn()
        .unwrap();
    let addr = router.local_addr().to_string();
    let building = umr_map::Building::from_toml_str(
        include_str!("fixtures/two_floors.toml"),
        "two_floors.toml",
    )
    .unwrap();
    let cfg = SimConfig {
        rtf: 10.0,
        robots: vec![RobotSpawn {
            id: "r1".into(),
            start: "lobby-1".into(),
        }],
        ..SimConfig::default()
    };
    let agent = SimAgent::new(World::new(&building, cfg).unwrap());
    let sim_session = open(Config::connect(addr.clone()).name("sim"))
        .await
        .unwrap();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let sim = tokio::spawn(run_agent(agent, sim_session, async {
        let _ = stop_rx.await;
    }));

    let client = open(Config::connect(addr).name("client")).await.unwrap();
    let clock = client.declare_subscriber(keys::CLOCK).await.unwrap();
    let odom = client
        .declare_subscriber(keys::robot_odom("r1"))
        .await
        .unwrap();
    let tick = tokio::time::timeout(WAIT, clock.recv_async())
        .await
        .unwrap()
        .unwrap();
    let tick: ClockTick = decode(keys::CLOCK, tick.payload()).unwrap();
    assert_eq!(tick.rtf, 10.0);

    // Drive west until odometry shows it moved a metre (the agent must be subscribed first).
    let cmd = CmdVel {
        stamp: SimTime(0),
        twist: Twist {
            vx: -0.5,
            vy: 0.0,
            omega: 0.0,
        },
    };
    let moved = tokio::time::timeout(WAIT, async {
        loop {
            client
                .put(keys::robot_cmd_vel("r1"), encode(&cmd))
                .await
                .unwrap();
            let s = odom.recv_async().await.unwrap();
            let o: Odometry = decode("odom", s.payload()).unwrap();
            if o.pose.x < 7.0 {
                break o;
            }
        }
    })
    .await
    .expect("the robot drives");
    assert_eq!(moved.floor, 1);

    // Queries: a scenario command and a camera picture.
    let replies = client
        .get(keys::SIM_CONTROL)
        .payload(r#"{"command":"place_obstacle","id":"box","floor":1,"shape":"disc","x":2,"y":5,"radius":0.2}"#)
        .timeout(WAIT)
        .await
        .unwrap();
    let r = replies.recv_async().await.unwrap().into_result().unwrap();
    assert!(decode::<SimReply>("k", r.payload()).unwrap().ok);
    let replies = client
        .get(&keys::robot_camera("r1"))
        .payload(r#"{"width":40,"height":30}"#)
        .timeout(WAIT)
        .await
        .unwrap();
    let r = replies.recv_async().await.unwrap().into_result().unwrap();
    let img: CameraImage = decode("camera", r.payload()).unwrap();
    assert_eq!((img.width, img.height), (40, 30));
    // A bad command gets an error reply that says why.
    let replies = client
        .get(keys::SIM_CONTROL)
        .payload(r#"{"command":"remove_obstacle","id":"nope"}"#)
        .timeout(WAIT)
        .await
        .unwrap();
    let err = replies
        .recv_async()
        .await
        .unwrap()
        .into_result()
        .unwrap_err();
    let why: SimReply = serde_json::from_slice(err.payload()).unwrap();
    assert!(!why.ok && why.detail.contains("nope"), "{why:?}");

    stop_tx.send(()).unwrap();
    tokio::time::timeout(WAIT, sim)
        .await
        .unwrap()
        .unwrap()
        .unwrap();
}
