//! A core run by the runtime through a real router: subscriptions, publishes, queries,
//! gets, liveliness, timers in followed sim time, and the start/stop inputs.

use std::time::Duration;

use umr_agent::{Core, Declarations, Input, Outputs, RequestId};
use umr_bus::{Router, RouterConfig};
use umr_msgs::{keys, ClockTick, SimTime};
use umr_runtime::{run, ClockMode};

/// Echoes `t/in` to `t/out`, answers `t/q`, asks `t/peer` when told, and reports a timer.
struct Echo {
    started: bool,
}

impl Core for Echo {
    fn name(&self) -> (&str, &str) {
        ("echo", "main")
    }
    fn declarations(&self) -> Declarations {
        Declarations {
            subscriptions: vec!["t/in".into(), "t/ask".into()],
            queryables: vec!["t/q".into()],
            liveliness_subscriptions: vec!["umr/alive/peer/*".into()],
        }
    }
    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Start => {
                self.started = true;
                // Fires once the followed clock passes start + 10 s.
                out.timer(1, now.plus_secs(10.0));
            }
            Input::Message { key, payload } if key == "t/in" => {
                let v: u32 = serde_json::from_slice(&payload).unwrap();
                out.publish("t/out", &(v * 2));
            }
            Input::Message { key, .. } if key == "t/ask" => {
                out.get(RequestId(5), "t/peer", &"hi", 2_000);
            }
            Input::Reply {
                request, payload, ..
            } => {
                let s: String = serde_json::from_slice(&payload).unwrap();
                out.publish("t/out", &format!("reply {} {s}", request.0));
            }
            Input::RequestDone { request } => {
                out.publish("t/out", &format!("done {}", request.0));
            }
            Input::Query { id, .. } => out.reply_once(id, "t/q", &self.started),
            Input::Liveliness { key, alive } => {
                out.publish("t/out", &format!("{key} {alive}"));
            }
            Input::Timer { id } => out.publish("t/out", &format!("timer {id} at {}", now.0)),
            _ => {}
        }
    }
}

async fn next(sub: &umr_bus::Subscriber) -> serde_json::Value {
    let s = tokio::time::timeout(Duration::from_secs(10), sub.recv_async())
        .await
        .expect("timed out waiting for t/out")
        .expect("open");
    serde_json::from_slice(s.payload()).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_core_runs_on_the_bus_following_the_sim_clock() {
    let router = Router::bind("127.0.0.1:0", RouterConfig::default())
        .await
        .unwrap()
        .spawn()
        .unwrap();
    let addr = router.local_addr().to_string();
    let agent_session = umr_bus::open(umr_bus::Config::connect(&addr))
        .await
        .unwrap();
    let test = umr_bus::open(umr_bus::Config::connect(&addr))
        .await
        .unwrap();
    let out = test.declare_subscriber("t/out").await.unwrap();
    let alive = test
        .liveliness()
        .declare_subscriber("umr/alive/echo/main")
        // Declarations travel asynchronously (as in Zenoh): with history, the token is seen
        // whether it reaches the router before or after this subscriber does.
        .history(true)
        .await
        .unwrap();

    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let agent = tokio::spawn(run(
        Echo { started: false },
        agent_session,
        ClockMode::FollowSim,
        async {
            let _ = stop_rx.await;
        },
    ));
    // The token comes up.
    tokio::time::timeout(Duration::from_secs(10), alive.recv_async())
        .await
        .unwrap()
        .unwrap();

    // A sample before the first tick waits for the clock.
    test.put("t/in", "21").await.unwrap();
    let tick = |ms: i64| {
        umr_msgs::encode(&ClockTick {
            now: SimTime(ms),
            rtf: 1.0,
            step: 0,
        })
    };
    test.put(keys::CLOCK, tick(1_000)).await.unwrap();
    assert_eq!(next(&out).await, serde_json::json!(42));

    // Queries are answered.
    let replies = test
        .get("t/q")
        .timeout(Duration::from_secs(5))
        .await
        .unwrap();
    let r = replies.recv_async().await.unwrap().into_result().unwrap();
    assert_eq!(r.payload().as_ref(), b"true");
    assert!(replies.recv_async().await.is_err(), "done after one reply");

    // A get the core sends is answered by a peer queryable, then finishes.
    let peer = test.declare_queryable("t/peer").await.unwrap();
    test.put("t/ask", "0").await.unwrap();
    let q = tokio::time::timeout(Duration::from_secs(10), peer.recv_async())
        .await
        .unwrap()
        .unwrap();
    q.reply("t/peer", "\"yo\"").await.unwrap();
    drop(q);
    assert_eq!(next(&out).await, serde_json::json!("reply 5 yo"));
    assert_eq!(next(&out).await, serde_json::json!("done 5"));

    // Liveliness of watched agents reaches the core.
    let token = test
        .liveliness()
        .declare_token("umr/alive/peer/x")
        .await
        .unwrap();
    assert_eq!(next(&out).await, serde_json::json!("umr/alive/peer/x true"));
    drop(token);
    assert_eq!(
        next(&out).await,
        serde_json::json!("umr/alive/peer/x false")
    );

    // The timer (start + 10 s of sim time) fires once the clock gets there, not before.
    test.put(keys::CLOCK, tick(5_000)).await.unwrap();
    test.put(keys::CLOCK, tick(11_000)).await.unwrap();
    let v = next(&out).await;
    let text = v.as_str().unwrap();
    assert!(text.starts_with("timer 1 at "), "{text}");
    let at: i64 = text.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(at >= 11_000, "fired at {at}, before the clock reached it");

    stop_tx.send(()).unwrap();
    tokio::time::timeout(Duration::from_secs(10), agent)
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    // Its token is gone with it.
    let gone = tokio::time::timeout(Duration::from_secs(10), alive.recv_async())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(gone.kind(), umr_bus::SampleKind::Delete);
    router.shutdown().await;
}
