//! The kbase agent end to end: a real router, the agent on its own session, a client that
//! books, updates, reads back, publishes robot states — and a restart of the agent on the same
//! file that loses nothing it confirmed.

use std::time::Duration;

use serde_json::{json, Value};
use umr_bus::{Router, RouterConfig, Session};
use umr_kbase::agent::{run_agent_on, AgentConfig};
use umr_kbase::StoreOptions;
use umr_msgs::keys;

async fn ask(client: &Session, suffix: &str, body: Value) -> Value {
    let replies = client
        .get(&keys::kbase(suffix))
        .payload(body.to_string())
        .timeout(Duration::from_secs(10))
        .await
        .unwrap();
    let reply = replies.recv_async().await.expect("no reply from the kbase");
    let sample = reply.into_result().expect("error reply");
    serde_json::from_slice(sample.payload()).unwrap()
}

/// Asks until the kbase answers (its queryable is declared a moment after it starts).
async fn ask_when_up(client: &Session, suffix: &str, body: Value) -> Value {
    for _ in 0..100 {
        let replies = client
            .get(&keys::kbase(suffix))
            .payload(body.to_string())
            .timeout(Duration::from_millis(500))
            .await
            .unwrap();
        if let Ok(reply) = replies.recv_async().await {
            return serde_json::from_slice(reply.into_result().unwrap().payload()).unwrap();
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("the kbase never answered {suffix}");
}

fn start(
    addr: &str,
    config: AgentConfig,
) -> (
    tokio::sync::oneshot::Sender<()>,
    tokio::task::JoinHandle<anyhow::Result<()>>,
) {
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let addr = addr.to_string();
    let task = tokio::spawn(async move {
        let session = umr_bus::open(umr_bus::Config::connect(&addr).name("kbase-test"))
            .await
            .unwrap();
        run_agent_on(config, session, async {
            let _ = stop_rx.await;
        })
        .await
    });
    (stop_tx, task)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_kbase_serves_the_bus_and_survives_a_restart() {
    let router = Router::bind("127.0.0.1:0", RouterConfig::default())
        .await
        .unwrap()
        .spawn()
        .unwrap();
    let addr = router.local_addr().to_string();
    let dir = tempfile::tempdir().unwrap();
    let config = AgentConfig {
        bus: addr.clone(),
        db: dir.path().join("data").join("kbase.sqlite"),
        nominal_speed_mps: 0.6,
        store: StoreOptions::default(),
        demo_users: vec!["alice".into()],
        admin_user: None,
    };
    let client = umr_bus::open(umr_bus::Config::connect(&addr).name("client"))
        .await
        .unwrap();

    let (stop, task) = start(&addr, config.clone());
    // First launch made the demo account.
    let auth = ask_when_up(
        &client,
        "users/authenticate",
        json!({"name": "alice", "password": "alice"}),
    )
    .await;
    assert_eq!(auth["ok"]["result"], "accepted", "{auth}");

    let created = ask(
        &client,
        "bookings/create",
        json!({"user": "alice",
            "spec": {"kind": "transport", "from": "7705", "to": "7005", "object": "a bottle of water"},
            "when": "asap", "window_start": 0, "window_end": 600000,
            "schedule": {"robot": "cobot1", "planned_start": 1000, "planned_end": 90000},
            "stamp": 500}),
    )
    .await;
    let id = created["ok"]["id"].as_u64().expect("booking id");
    let updated = ask(
        &client,
        "bookings/update",
        json!({"booking_id": id, "stamp": 1000, "change": {"status": "executing", "actual_start": 1000}}),
    )
    .await;
    assert_eq!(updated["ok"]["status"], "executing", "{updated}");
    let bad = ask(&client, "bookings/update", json!({"booking_id": id})).await;
    assert_eq!(bad["error"]["kind"], "bad_request", "{bad}");

    // Robot states published on the bus are recorded.
    let state = json!({"robot": "cobot1", "stamp": 2000, "floor": 7,
        "pose": {"x": 3.0, "y": 4.0, "theta": 0.1}, "battery": 0.75, "status": "executing",
        "booking_id": id, "step": "navigate to 7705", "progress": "Going to 7705", "path": []});
    client
        .put(keys::robot_state("cobot1"), state.to_string())
        .await
        .unwrap();
    let mut history = Value::Null;
    for _ in 0..100 {
        history = ask(&client, "states/history", json!({"robot": "cobot1"})).await;
        if history["ok"].as_array().is_some_and(|a| !a.is_empty()) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(history["ok"][0]["battery"], 0.75, "{history}");

    // Stop the agent and start it again on the same file: everything confirmed is there.
    stop.send(()).unwrap();
    task.await.unwrap().unwrap();
    let (stop, task) = start(&addr, config);
    let rec = ask_when_up(&client, "bookings/get", json!({"booking_id": id})).await;
    assert_eq!(rec["ok"]["booking"]["status"], "executing", "{rec}");
    assert_eq!(rec["ok"]["booking"]["created"], 500);
    let statuses: Vec<&str> = rec["ok"]["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h["status"].as_str().unwrap())
        .collect();
    assert_eq!(statuses, ["requested", "scheduled", "executing"]);
    // The demo account was not made twice (and still works).
    let users = ask(&client, "users/list", json!({})).await;
    assert_eq!(users["ok"].as_array().unwrap().len(), 1, "{users}");
    stop.send(()).unwrap();
    task.await.unwrap().unwrap();
    router.shutdown().await;
}
