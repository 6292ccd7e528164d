//! Every message kind end to end through a real router on loopback, reconnect, liveliness of a
//! killed process, queue policies with slow subscribers, and bad input of each kind.
//!
//! Waits are generous (a loaded 2-core machine) and nothing asserts on timing.
//!
//! The behaviour tests (put/delete, own puts, gets, liveliness, a killed process, queue
//! policies, typed subscribers) run on both backends: `tcp::NAME` through our router and, with
//! the `zenoh` feature, `zenoh::NAME` through an in-process Zenoh router. The rest test our
//! router and wire protocol themselves.

use std::time::Duration;

use bytes::Bytes;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use umr_bus::frame::{DeclKind, Message, DEFAULT_MAX_FRAME};
use umr_bus::{
    open, BusError, Config, CongestionControl, Router, RouterConfig, RouterHandle, SampleKind,
    Session,
};

const WAIT: Duration = Duration::from_secs(20);
/// The longest a test on the Zenoh backend may take.
#[cfg(feature = "zenoh")]
const ZENOH_TEST_LIMIT: Duration = Duration::from_secs(90);

async fn router_with(config: RouterConfig) -> RouterHandle {
    Router::bind("127.0.0.1:0", config)
        .await
        .expect("bind a free port")
        .spawn()
        .expect("router spawns")
}

async fn router() -> RouterHandle {
    router_with(RouterConfig::default()).await
}

/// Something sessions connect to: our router, or (feature `zenoh`) a Zenoh router.
trait Endpoint {
    fn spec(&self) -> String;
}

impl Endpoint for RouterHandle {
    fn spec(&self) -> String {
        self.local_addr().to_string()
    }
}

/// The bus a behaviour test runs on: each such test runs once per backend (`tcp::NAME`,
/// `zenoh::NAME`).
enum Net {
    Tcp(RouterHandle),
    #[cfg(feature = "zenoh")]
    Zenoh(umr_bus::ZenohRouter),
}

impl Net {
    async fn tcp() -> Net {
        Net::Tcp(router().await)
    }

    #[cfg(feature = "zenoh")]
    async fn zenoh() -> Net {
        let r = umr_bus::ZenohRouter::start(&["tcp/127.0.0.1:0".to_string()], &[])
            .await
            .expect("a Zenoh router starts");
        Net::Zenoh(r)
    }
}

impl Endpoint for Net {
    fn spec(&self) -> String {
        match self {
            Net::Tcp(r) => r.spec(),
            #[cfg(feature = "zenoh")]
            Net::Zenoh(r) => format!("zenoh:{}", r.listeners()[0]),
        }
    }
}

/// Runs a test on the Zenoh backend on a multi-thread runtime of its own (two workers), watched
/// from a plain thread: if the test has not finished within [`ZENOH_TEST_LIMIT`] — its body, or
/// the runtime's shutdown, which ends what is left of its Zenoh sessions — the watchdog names
/// it and aborts the process. A Zenoh test has hung once in a CI run (see docs/bus.md, "Known
/// problems"); nextest runs each test in its own process, reports the abort as a failure and
/// retries it once in CI. A tokio timeout alone fires neither during the runtime's shutdown nor
/// while the runtime's threads are blocked; `abort`, unlike `exit`, runs no exit handler (Zenoh
/// has one, which could wait on the very thing that hangs).
#[cfg(feature = "zenoh")]
fn zenoh_test(name: &str, test: impl std::future::Future<Output = ()>) {
    let (done, finished) = std::sync::mpsc::channel::<()>();
    let name = name.to_string();
    std::thread::spawn(move || {
        // A panicking test drops `done`: Disconnected, and the panic is the failure.
        if let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
            finished.recv_timeout(ZENOH_TEST_LIMIT)
        {
            eprintln!(
                "{name} did not finish within {ZENOH_TEST_LIMIT:?} (including closing \
                 its Zenoh sessions): aborting the test process"
            );
            std::process::abort();
        }
    });
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("a tokio runtime");
    runtime.block_on(test);
    drop(runtime);
    let _ = done.send(());
}

/// Runs each listed test once per backend (Zenoh's half under the `zenoh` feature).
macro_rules! on_both_backends {
    ($($name:ident),* $(,)?) => {
        mod tcp {
            $(
                #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
                async fn $name() {
                    super::$name(super::Net::tcp().await).await
                }
            )*
        }
        #[cfg(feature = "zenoh")]
        mod zenoh {
            $(
                #[test]
                fn $name() {
                    super::zenoh_test(concat!("zenoh::", stringify!($name)), async {
                        super::$name(super::Net::zenoh().await).await
                    })
                }
            )*
        }
    };
}

on_both_backends!(
    put_and_delete_reach_matching_subscribers_only,
    a_session_receives_its_own_puts_and_undeclare_stops_delivery,
    get_streams_replies_from_every_queryable_then_ends,
    get_ends_at_its_timeout_when_a_queryable_never_finishes,
    liveliness_tokens_come_and_go_with_their_session,
    a_killed_process_loses_its_liveliness_token,
    drop_policy_keeps_the_newest_for_a_slow_subscriber_and_counts_the_rest,
    block_policy_delivers_everything_to_a_slow_subscriber,
    the_tools_see_subscriber_counts
);

async fn session(r: &impl Endpoint, name: &str) -> Session {
    open(Config::connect(r.spec()).name(name))
        .await
        .expect("session opens")
}

async fn within<T>(what: &str, f: impl std::future::Future<Output = T>) -> T {
    tokio::time::timeout(WAIT, f)
        .await
        .unwrap_or_else(|_| panic!("timed out waiting for {what}"))
}

/// A subscriber is active once the router has its declaration: probe until a put arrives,
/// then put a fence and read up to it, so that no probe is still on its way afterwards.
async fn until_routed(publisher: &Session, key: &str, sub: &umr_bus::Subscriber) {
    within("the subscription to reach the router", async {
        loop {
            publisher.put(key, "probe").await.unwrap();
            if let Ok(Ok(_)) =
                tokio::time::timeout(Duration::from_millis(50), sub.recv_async()).await
            {
                break;
            }
        }
        publisher
            .put(key, "fence")
            .congestion_control(CongestionControl::Block)
            .await
            .unwrap();
        while sub.recv_async().await.unwrap().payload().as_ref() != b"fence" {}
    })
    .await;
}

/// The next sample that is not one of [`until_routed`]'s probes or fences (for the other
/// subscribers of a session that probed).
async fn recv_real(sub: &umr_bus::Subscriber, what: &str) -> umr_bus::Sample {
    within(what, async {
        loop {
            let s = sub.recv_async().await.unwrap();
            if !matches!(s.payload().as_ref(), b"probe" | b"fence") {
                break s;
            }
        }
    })
    .await
}

async fn put_and_delete_reach_matching_subscribers_only(r: Net) {
    let a = session(&r, "a").await;
    let b = session(&r, "b").await;
    let all = b.declare_subscriber("umr/robot/*/state").await.unwrap();
    let one = b.declare_subscriber("umr/robot/cobot2/**").await.unwrap();
    let other = b.declare_subscriber("umr/clock").await.unwrap();
    let admin = b.declare_subscriber("**").await.unwrap();
    // Each subscription on its own: one routed says nothing of the others (on Zenoh, the
    // clock's once missed its put: "timed out waiting for clock").
    until_routed(&a, "umr/robot/cobot2/state", &all).await;
    until_routed(&a, "umr/clock", &other).await;
    until_routed(&a, "probe/admin", &admin).await;

    a.put("umr/robot/cobot1/state", r#"{"n":1}"#).await.unwrap();
    a.put("umr/robot/cobot2/state", r#"{"n":2}"#).await.unwrap();
    a.delete("umr/robot/cobot2/state").await.unwrap();
    a.put("@router/x", "verbatim").await.unwrap();
    a.put("umr/clock", "3").await.unwrap();

    let s1 = within("sample 1", all.recv_async()).await.unwrap();
    assert_eq!(s1.key_expr().as_str(), "umr/robot/cobot1/state");
    assert_eq!(s1.payload().as_ref(), br#"{"n":1}"#);
    assert_eq!(s1.kind(), SampleKind::Put);
    assert!(s1.timestamp_ns() > 0);
    let s2 = within("sample 2", all.recv_async()).await.unwrap();
    assert_eq!(s2.key_expr().as_str(), "umr/robot/cobot2/state");
    let del = within("delete", all.recv_async()).await.unwrap();
    assert_eq!(del.kind(), SampleKind::Delete);

    let o1 = recv_real(&one, "one").await;
    assert_eq!(o1.payload().as_ref(), br#"{"n":2}"#);
    assert_eq!(
        recv_real(&one, "one delete").await.kind(),
        SampleKind::Delete
    );

    assert_eq!(recv_real(&other, "clock").await.payload().as_ref(), b"3");
    // `**` saw every put except the one under the verbatim `@router` chunk.
    let mut keys = Vec::new();
    while keys.len() < 4 {
        keys.push(recv_real(&admin, "admin").await.key_expr().to_string());
    }
    assert!(!keys.iter().any(|k| k.starts_with('@')), "{keys:?}");
    assert!(all.try_recv().is_none());
}

async fn a_session_receives_its_own_puts_and_undeclare_stops_delivery(r: Net) {
    let a = session(&r, "a").await;
    let sub = a.declare_subscriber("t/**").await.unwrap();
    until_routed(&a, "t/x", &sub).await;
    let publisher = a
        .declare_publisher("t/x")
        .congestion_control(CongestionControl::Block)
        .express(true)
        .await
        .unwrap();
    publisher.put("hello").await.unwrap();
    let s = within("own put", sub.recv_async()).await.unwrap();
    assert_eq!(s.payload().as_ref(), b"hello");
    assert_eq!(s.congestion_control(), CongestionControl::Block);

    let b = session(&r, "b").await;
    let watcher = b.declare_subscriber("t/x").await.unwrap();
    until_routed(&a, "t/x", &watcher).await;
    drop(sub);
    // After the undeclare, only the other subscriber hears; it proves the put went through.
    a.put("t/x", "after").await.unwrap();
    assert_eq!(
        within("watcher", watcher.recv_async())
            .await
            .unwrap()
            .payload()
            .as_ref(),
        b"after"
    );
}

async fn get_streams_replies_from_every_queryable_then_ends(r: Net) {
    let server = session(&r, "server").await;
    let client = session(&r, "client").await;
    let q1 = server.declare_queryable("umr/kbase/**").await.unwrap();
    let q2 = server
        .declare_queryable("umr/kbase/bookings/*")
        .await
        .unwrap();
    let answer = |q: umr_bus::Queryable, n: usize| {
        tokio::spawn(async move {
            while let Ok(query) = q.recv_async().await {
                let body = query.payload().cloned().unwrap_or_default();
                for i in 0..n {
                    query
                        .reply(
                            "umr/kbase/bookings/list",
                            format!(
                                "{}:{i}:{}",
                                query.parameters(),
                                String::from_utf8_lossy(&body)
                            ),
                        )
                        .await
                        .unwrap();
                }
                // A reply key outside the query is refused locally.
                assert!(matches!(
                    query.reply("elsewhere", "x").await,
                    Err(BusError::ReplyKey { .. })
                ));
                if n == 1 {
                    query.reply_err("\"no such booking\"").await.unwrap();
                }
            }
        })
    };
    let _t1 = answer(q1, 2);
    let _t2 = answer(q2, 1);

    // The queryables may not be declared at the router yet: ask until both answer.
    let replies = within("both queryables", async {
        loop {
            let replies = client
                .get("umr/kbase/bookings/list?limit=3")
                .payload("[1]")
                .timeout(Duration::from_secs(5))
                .await
                .unwrap();
            let mut got = Vec::new();
            while let Ok(reply) = replies.recv_async().await {
                got.push(reply);
            }
            if got.len() == 4 {
                break got;
            }
        }
    })
    .await;
    let mut ok: Vec<String> = replies
        .iter()
        .filter_map(|r| r.result().ok())
        .map(|s| String::from_utf8_lossy(s.payload()).into_owned())
        .collect();
    ok.sort();
    assert_eq!(ok, vec!["limit=3:0:[1]", "limit=3:0:[1]", "limit=3:1:[1]"]);
    let errs: Vec<_> = replies.iter().filter_map(|r| r.result().err()).collect();
    assert_eq!(errs.len(), 1);
    assert_eq!(errs[0].payload().as_ref(), b"\"no such booking\"");

    // Nobody answers here: the stream ends at once with the router's final, not the timeout.
    let none = client
        .get("umr/nobody")
        .timeout(Duration::from_secs(60))
        .await
        .unwrap();
    assert!(within("an empty get to end", none.recv_async())
        .await
        .is_err());
}

async fn get_ends_at_its_timeout_when_a_queryable_never_finishes(r: Net) {
    let server = session(&r, "server").await;
    let client = session(&r, "client").await;
    let q = server.declare_queryable("slow").await.unwrap();
    let holder = tokio::spawn(async move {
        let mut held = Vec::new();
        while let Ok(query) = q.recv_async().await {
            query.reply("slow", "partial").await.unwrap();
            held.push(query); // never dropped: no final
        }
    });
    let got = within("a partial reply", async {
        loop {
            let replies = client
                .get("slow")
                .timeout(Duration::from_millis(300))
                .await
                .unwrap();
            let mut got = Vec::new();
            while let Ok(r) = replies.recv_async().await {
                got.push(r);
            }
            if !got.is_empty() {
                break got;
            }
        }
    })
    .await;
    assert_eq!(got.len(), 1, "{got:?}");
    holder.abort();
}

async fn liveliness_tokens_come_and_go_with_their_session(r: Net) {
    let watcher = session(&r, "watcher").await;
    let events = watcher
        .liveliness()
        .declare_subscriber("umr/alive/**")
        .await
        .unwrap();
    let agent = session(&r, "agent").await;
    let token = agent
        .liveliness()
        .declare_token("umr/alive/navigation/cobot1")
        .await
        .unwrap();
    let s = within("token appears", events.recv_async()).await.unwrap();
    assert_eq!(s.kind(), SampleKind::Put);
    assert_eq!(s.key_expr().as_str(), "umr/alive/navigation/cobot1");

    // Asked again if empty: right after a token appears, a Zenoh liveliness get sometimes
    // comes back empty (seen about one run in five on 1.10.2, never with our router).
    let (r1, replies) = within("liveliness get", async {
        loop {
            let replies = watcher.liveliness().get("umr/alive/*/*").await.unwrap();
            if let Ok(r) = replies.recv_async().await {
                break (r, replies);
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    assert_eq!(r1.result().unwrap().key_expr(), token.key_expr());
    assert!(within("get end", replies.recv_async()).await.is_err());

    // History: a late subscriber learns the tokens alive now.
    let late = watcher
        .liveliness()
        .declare_subscriber("umr/alive/navigation/*")
        .history(true)
        .await
        .unwrap();
    let h = within("history", late.recv_async()).await.unwrap();
    assert_eq!(h.kind(), SampleKind::Put);

    drop(token);
    let gone = within("token vanishes on undeclare", events.recv_async())
        .await
        .unwrap();
    assert_eq!(gone.kind(), SampleKind::Delete);

    let _token2 = agent
        .liveliness()
        .declare_token("umr/alive/sim/world")
        .await
        .unwrap();
    assert_eq!(
        within("second token", events.recv_async())
            .await
            .unwrap()
            .kind(),
        SampleKind::Put
    );
    drop(agent); // the session ends: its tokens vanish
    let gone = within("token vanishes with its session", events.recv_async())
        .await
        .unwrap();
    assert_eq!(gone.kind(), SampleKind::Delete);
    assert_eq!(gone.key_expr().as_str(), "umr/alive/sim/world");
}

async fn a_killed_process_loses_its_liveliness_token(r: Net) {
    let watcher = session(&r, "watcher").await;
    let events = watcher
        .liveliness()
        .declare_subscriber("umr/alive/child/**")
        .await
        .unwrap();
    let exe = std::env::current_exe().unwrap();
    let mut child = std::process::Command::new(exe)
        .args(["child_holds_a_token", "--exact", "--ignored", "--nocapture"])
        .env("UMR_TEST_CHILD_ROUTER", r.spec())
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("spawn the child test process");
    let up = within("the child's token", events.recv_async())
        .await
        .unwrap();
    assert_eq!(up.kind(), SampleKind::Put);
    assert_eq!(up.key_expr().as_str(), "umr/alive/child/1");
    child.kill().expect("kill the child");
    let _ = child.wait();
    let down = within("the token to vanish", events.recv_async())
        .await
        .unwrap();
    assert_eq!(down.kind(), SampleKind::Delete);
    assert_eq!(down.key_expr().as_str(), "umr/alive/child/1");
}

/// Run only as the child of `a_killed_process_loses_its_liveliness_token`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore]
async fn child_holds_a_token() {
    let Ok(addr) = std::env::var("UMR_TEST_CHILD_ROUTER") else {
        return;
    };
    let s = open(Config::connect(addr).name("child")).await.unwrap();
    let _token = s
        .liveliness()
        .declare_token("umr/alive/child/1")
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_secs(120)).await;
}

/// What the reconnect tests declare on the subscribing side: a subscriber on `re/**`, a
/// queryable on `re/q` that answers "answer" (with the task answering it) and a token
/// `re/alive`.
async fn declare_for_reconnect(
    s: &Session,
) -> (
    umr_bus::Subscriber,
    umr_bus::LivelinessToken,
    tokio::task::JoinHandle<()>,
) {
    let sub = s.declare_subscriber("re/**").await.unwrap();
    let qbl = s.declare_queryable("re/q").await.unwrap();
    let token = s.liveliness().declare_token("re/alive").await.unwrap();
    let answer = tokio::spawn(async move {
        while let Ok(q) = qbl.recv_async().await {
            q.reply("re/q", "answer").await.unwrap();
        }
    });
    (sub, token, answer)
}

async fn until_disconnected(a: &Session, b: &Session) {
    within("the sessions to notice", async {
        while a.is_connected() || b.is_connected() {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await;
}

/// After a reconnect: `declare_for_reconnect`'s queryable answers again and its token is seen.
async fn assert_redeclared(watcher: &Session) {
    let answered = within("the queryable after reconnect", async {
        loop {
            let replies = watcher
                .get("re/q")
                .timeout(Duration::from_secs(2))
                .await
                .unwrap();
            if let Ok(r) = replies.recv_async().await {
                break r;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    assert_eq!(answered.result().unwrap().payload().as_ref(), b"answer");
    let alive = within("the token after reconnect", async {
        loop {
            let replies = watcher.liveliness().get("re/**").await.unwrap();
            if let Ok(r) = replies.recv_async().await {
                break r;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    assert_eq!(alive.result().unwrap().key_expr().as_str(), "re/alive");
}

#[tokio::test]
async fn sessions_reconnect_and_redeclare_after_the_router_restarts() {
    let r = router().await;
    let addr = r.local_addr();
    let sub_side = session(&r, "sub").await;
    let pub_side = session(&r, "pub").await;
    let watcher = session(&r, "watcher").await;
    let (sub, _token, _answer) = declare_for_reconnect(&sub_side).await;
    until_routed(&pub_side, "re/x", &sub).await;

    r.shutdown().await;
    until_disconnected(&sub_side, &pub_side).await;
    // A put while the router is down is discarded and counted, not an error.
    pub_side.put("re/x", "lost").await.unwrap();
    assert!(pub_side.dropped_while_disconnected() >= 1);

    let _r2 = Router::bind(&addr.to_string(), RouterConfig::default())
        .await
        .expect("rebind the same port")
        .spawn()
        .unwrap();
    assert!(sub_side.wait_connected(WAIT).await);
    assert!(pub_side.wait_connected(WAIT).await);
    assert!(watcher.wait_connected(WAIT).await);
    // The subscription came back without the application doing anything.
    until_routed(&pub_side, "re/x", &sub).await;
    // So did the queryable and the token.
    assert_redeclared(&watcher).await;
}

async fn drop_policy_keeps_the_newest_for_a_slow_subscriber_and_counts_the_rest(r: Net) {
    let a = session(&r, "pub").await;
    let b = session(&r, "sub").await;
    let slow = b.declare_subscriber("drop/x").capacity(4).await.unwrap();
    until_routed(&a, "drop/x", &slow).await;
    for i in 0..100 {
        a.put("drop/x", i.to_string()).await.unwrap();
    }
    within("96 drops", async {
        while slow.dropped() < 96 {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    })
    .await;
    let mut got = Vec::new();
    while let Some(s) = slow.try_recv() {
        got.push(String::from_utf8_lossy(s.payload()).into_owned());
    }
    assert_eq!(got, vec!["96", "97", "98", "99"]);
    assert_eq!(slow.dropped(), 96);
}

async fn block_policy_delivers_everything_to_a_slow_subscriber(r: Net) {
    let a = session(&r, "pub").await;
    let b = session(&r, "sub").await;
    let slow = b.declare_subscriber("block/x").capacity(4).await.unwrap();
    until_routed(&a, "block/x", &slow).await;
    let publisher = a
        .declare_publisher("block/x")
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
    let reader = tokio::spawn(async move {
        let mut got = Vec::new();
        while got.len() < 200 {
            let s = slow.recv_async().await.unwrap();
            got.push(String::from_utf8_lossy(s.payload()).parse::<u32>().unwrap());
            if got.len() % 20 == 0 {
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
        }
        (got, slow.dropped())
    });
    for i in 0..200u32 {
        publisher.put(i.to_string()).await.unwrap();
    }
    let (got, dropped) = within("all 200", reader).await.unwrap();
    assert_eq!(got, (0..200).collect::<Vec<_>>());
    assert_eq!(dropped, 0);
}

/// A raw client that says hello and subscribes, then never reads.
async fn stuck_subscriber(r: &RouterHandle, key: &str) -> TcpStream {
    let mut s = TcpStream::connect(r.local_addr()).await.unwrap();
    for msg in [
        Message::Hello {
            version: umr_bus::PROTOCOL_VERSION,
            name: "stuck".into(),
        },
        Message::Declare {
            kind: DeclKind::Subscriber,
            id: 1,
            key: key.into(),
            history: false,
        },
    ] {
        s.write_all(&msg.to_frame(DEFAULT_MAX_FRAME).unwrap())
            .await
            .unwrap();
    }
    s
}

async fn session_names(s: &Session) -> Vec<String> {
    let replies = s.get("@router/sessions").await.unwrap();
    let r = within("admin reply", replies.recv_async()).await.unwrap();
    let v: serde_json::Value = serde_json::from_slice(r.result().unwrap().payload()).unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap().to_string())
        .collect()
}

#[tokio::test]
async fn a_subscriber_that_stops_reading_is_dropped_and_never_stalls_the_others() {
    let r = router_with(RouterConfig {
        queue_capacity: 16,
        block_timeout: Duration::from_millis(300),
        write_timeout: Duration::from_secs(1),
        ..RouterConfig::default()
    })
    .await;
    let a = session(&r, "pub").await;
    let b = session(&r, "good").await;
    let good = b
        .declare_subscriber("big/x")
        .capacity(100_000)
        .await
        .unwrap();
    until_routed(&a, "big/x", &good).await;
    let _stuck = stuck_subscriber(&r, "big/**").await;
    within("the stuck session to register", async {
        while !session_names(&a).await.contains(&"stuck".to_string()) {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    let publisher = a
        .declare_publisher("big/x")
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
    // 64 KiB × 400 = 25 MiB: far more than the socket buffers and the stuck queue hold.
    let payload = Bytes::from(vec![b'x'; 64 * 1024]);
    let n = 400;
    let reader = tokio::spawn(async move {
        for _ in 0..n {
            good.recv_async().await.unwrap();
        }
    });
    for _ in 0..n {
        publisher.put(&payload).await.unwrap();
    }
    within("the good subscriber to get everything", reader)
        .await
        .unwrap();
    let names = session_names(&a).await;
    assert!(
        !names.contains(&"stuck".to_string()),
        "stuck still there: {names:?}"
    );
    assert!(names.contains(&"good".to_string()));
}

#[tokio::test]
async fn drop_policy_never_waits_on_a_subscriber_that_stops_reading() {
    let r = router_with(RouterConfig {
        queue_capacity: 16,
        ..RouterConfig::default()
    })
    .await;
    let a = session(&r, "pub").await;
    let b = session(&r, "good").await;
    let good = b
        .declare_subscriber("big/x")
        .capacity(100_000)
        .await
        .unwrap();
    until_routed(&a, "big/x", &good).await;
    let _stuck = stuck_subscriber(&r, "big/**").await;
    within("the stuck session to register", async {
        while !session_names(&a).await.contains(&"stuck".to_string()) {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    let payload = Bytes::from(vec![b'x'; 64 * 1024]);
    for _ in 0..300 {
        a.put("big/x", payload.clone()).await.unwrap();
    }
    // Drop-oldest always keeps the newest: the good subscriber sees the last put.
    a.put("big/x", "end").await.unwrap();
    within("the good subscriber to see the last put", async {
        while good.recv_async().await.unwrap().payload().as_ref() != b"end" {}
    })
    .await;
    let replies = a.get("@router/sessions").await.unwrap();
    let reply = within("admin", replies.recv_async()).await.unwrap();
    let v: serde_json::Value = serde_json::from_slice(reply.result().unwrap().payload()).unwrap();
    let stuck = v
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "stuck")
        .expect("a drop-policy publisher does not get the stuck session dropped");
    assert!(stuck["dropped"].as_u64().unwrap() > 0, "{stuck}");
}

async fn raw_hello(r: &RouterHandle) -> TcpStream {
    let mut s = TcpStream::connect(r.local_addr()).await.unwrap();
    let hello = Message::Hello {
        version: umr_bus::PROTOCOL_VERSION,
        name: "raw".into(),
    };
    s.write_all(&hello.to_frame(DEFAULT_MAX_FRAME).unwrap())
        .await
        .unwrap();
    // Read the welcome first: unread data would be lost when the router resets the connection.
    let mut prefix = [0u8; 4];
    within("welcome", s.read_exact(&mut prefix)).await.unwrap();
    let mut body = vec![0u8; u32::from_le_bytes(prefix) as usize];
    within("welcome body", s.read_exact(&mut body))
        .await
        .unwrap();
    assert!(matches!(
        Message::parse(&Bytes::from(body)),
        Ok(Message::Welcome { .. })
    ));
    s
}

/// Reads until the router closes the connection; returns the last frame it sent, if any.
async fn read_until_closed(s: &mut TcpStream) -> Vec<u8> {
    let mut all = Vec::new();
    within("the router to close the connection", async {
        let mut buf = [0u8; 4096];
        loop {
            match s.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => all.extend_from_slice(&buf[..n]),
            }
        }
    })
    .await;
    all
}

fn frames(mut bytes: &[u8]) -> Vec<Message> {
    let mut out = Vec::new();
    while bytes.len() >= 4 {
        let len = u32::from_le_bytes(bytes[..4].try_into().unwrap()) as usize;
        let body = Bytes::copy_from_slice(&bytes[4..4 + len]);
        out.push(Message::parse(&body).unwrap());
        bytes = &bytes[4 + len..];
    }
    out
}

#[tokio::test]
async fn bad_input_drops_only_the_offending_connection() {
    let r = router().await;
    let a = session(&r, "a").await;
    let sub = a.declare_subscriber("ok/x").await.unwrap();
    until_routed(&a, "ok/x", &sub).await;

    // Not our protocol at all.
    let mut http = TcpStream::connect(r.local_addr()).await.unwrap();
    http.write_all(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    let got = frames(&read_until_closed(&mut http).await);
    assert!(matches!(&got[..], [Message::Refuse { .. }]), "{got:?}");

    // A hello of another version: a refusal that says so.
    let mut old = TcpStream::connect(r.local_addr()).await.unwrap();
    let hello = Message::Hello {
        version: umr_bus::PROTOCOL_VERSION + 1,
        name: "future".into(),
    };
    old.write_all(&hello.to_frame(DEFAULT_MAX_FRAME).unwrap())
        .await
        .unwrap();
    match &frames(&read_until_closed(&mut old).await)[..] {
        [Message::Refuse { reason }] => assert!(reason.contains("version"), "{reason}"),
        other => panic!("expected a refusal, got {other:?}"),
    }

    // After the handshake: an oversized frame, an unknown tag, a truncated frame, an invalid
    // key, a frame only a router may send.
    let oversized = (u32::MAX).to_le_bytes().to_vec();
    let unknown = [1u8, 0, 0, 0, 0xee].to_vec();
    let truncated = [3u8, 0, 0, 0, 0x11, 0, 1].to_vec();
    let bad_key = Message::Declare {
        kind: DeclKind::Subscriber,
        id: 1,
        key: "a//b".into(),
        history: false,
    }
    .to_frame(DEFAULT_MAX_FRAME)
    .unwrap()
    .to_vec();
    let wrong_way = Message::Welcome {
        version: 1,
        session_id: 1,
    }
    .to_frame(DEFAULT_MAX_FRAME)
    .unwrap()
    .to_vec();
    for bad in [oversized, unknown, truncated, bad_key, wrong_way] {
        let mut s = raw_hello(&r).await;
        s.write_all(&bad).await.unwrap();
        // The router closes it; the reason is in its log.
        read_until_closed(&mut s).await;
    }

    // Everyone else was served all along.
    a.put("ok/x", "still here").await.unwrap();
    assert_eq!(
        within("a put after the bad input", sub.recv_async())
            .await
            .unwrap()
            .payload()
            .as_ref(),
        b"still here"
    );
    assert_eq!(session_names(&a).await, vec!["a".to_string()]);
}

#[tokio::test]
async fn client_side_errors_are_clear() {
    let r = router().await;
    let a = session(&r, "a").await;
    assert!(matches!(
        a.put("a//b", "x").await,
        Err(BusError::KeyExpr(_))
    ));
    assert!(matches!(
        a.declare_subscriber("a/b*").await,
        Err(BusError::KeyExpr(_))
    ));
    // A payload over the frame limit is refused before it is sent.
    let big = Bytes::from(vec![0u8; DEFAULT_MAX_FRAME + 1]);
    assert!(matches!(a.put("k", big).await, Err(BusError::Frame(_))));

    // Nothing listens here.
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = free.local_addr().unwrap().to_string();
    drop(free);
    let err = match open(Config::connect(addr)).await {
        Err(e) => e,
        Ok(_) => panic!("connected to nothing"),
    };
    assert!(matches!(err, BusError::Connect { .. }), "{err}");
    assert!(err.to_string().contains("umr bus router"), "{err}");
}

#[tokio::test]
async fn router_reports_keys_publishers_and_subscriber_counts() {
    let r = router().await;
    let a = session(&r, "navigation").await;
    let b = session(&r, "monitor").await;
    let sub = b.declare_subscriber("umr/robot/*/state").await.unwrap();
    let _sub2 = b.declare_subscriber("umr/**").await.unwrap();
    until_routed(&a, "umr/robot/r1/state", &sub).await;
    for _ in 0..5 {
        a.put("umr/robot/r1/state", "{}").await.unwrap();
    }
    for _ in 0..5 {
        within("samples", sub.recv_async()).await.unwrap();
    }
    let replies = b.get("@router/keys").await.unwrap();
    let r1 = within("keys", replies.recv_async()).await.unwrap();
    let keys: serde_json::Value = serde_json::from_slice(r1.result().unwrap().payload()).unwrap();
    let entry = keys
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["key"] == "umr/robot/r1/state")
        .expect("the key is listed");
    assert!(entry["messages"].as_u64().unwrap() >= 6);
    assert_eq!(entry["publishers"][0]["name"], "navigation");
    assert_eq!(entry["subscribers"], 2);

    let replies = b
        .get("@router/subscribers?key=umr/robot/r1/state")
        .await
        .unwrap();
    let r2 = within("count", replies.recv_async()).await.unwrap();
    let count: serde_json::Value = serde_json::from_slice(r2.result().unwrap().payload()).unwrap();
    assert_eq!(count["subscribers"], 2);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn zenoh_endpoints_fail_clearly() {
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let spec = format!("zenoh:tcp/{}", free.local_addr().unwrap());
    drop(free);
    let mut config = Config::connect(&spec);
    config.connect_timeout = Duration::from_millis(300);
    let err = open(config).await.err().expect("nothing listens there");
    let text = err.to_string();
    if umr_bus::ZENOH_BUILT {
        assert!(matches!(err, BusError::Connect { .. }), "{text}");
    } else {
        assert!(matches!(err, BusError::ZenohNotBuilt { .. }), "{text}");
        assert!(text.contains("--features zenoh"), "{text}");
    }
    assert!(text.contains(&spec), "{text}");
    let err = open(Config::connect("zenoh:udp/127.0.0.1:7447"))
        .await
        .err()
        .expect("a bad endpoint");
    assert!(matches!(err, BusError::Endpoint(_)), "{err}");
    assert!(err.to_string().contains("only the TCP transport"), "{err}");
}

/// Zenoh blocks in place when a session closes, which a current-thread runtime cannot do: the
/// open says so instead of panicking later.
#[cfg(feature = "zenoh")]
#[tokio::test]
async fn zenoh_refuses_a_current_thread_runtime() {
    let err = open(Config::connect("zenoh:tcp/127.0.0.1:1"))
        .await
        .err()
        .expect("refused");
    assert!(err.to_string().contains("multi-thread"), "{err}");
}

/// Zenoh's half of `sessions_reconnect_and_redeclare_after_the_router_restarts`: Zenoh clients
/// reconnect by themselves, and their subscribers, queryables and tokens come back.
#[cfg(feature = "zenoh")]
#[test]
fn zenoh_sessions_reconnect_and_redeclare_after_the_router_restarts() {
    zenoh_test(
        "zenoh_sessions_reconnect_and_redeclare_after_the_router_restarts",
        zenoh_reconnect(),
    )
}

#[cfg(feature = "zenoh")]
async fn zenoh_reconnect() {
    let r = Net::zenoh().await;
    let Net::Zenoh(router) = r else {
        unreachable!()
    };
    let listen = router.listeners().to_vec();
    let spec = format!("zenoh:{}", listen[0]);
    let open_named = |name: &'static str| open(Config::connect(&spec).name(name));
    let sub_side = open_named("sub").await.unwrap();
    let pub_side = open_named("pub").await.unwrap();
    let watcher = open_named("watcher").await.unwrap();
    let (sub, _token, _answer) = declare_for_reconnect(&sub_side).await;
    assert!(sub_side.wait_connected(WAIT).await);
    until_routed(&pub_side, "re/x", &sub).await;

    router.close().await;
    until_disconnected(&sub_side, &pub_side).await;
    // A put while the router is down is not an error.
    pub_side.put("re/x", "lost").await.unwrap();

    let _r2 = within("the router to restart on its port", async {
        loop {
            match umr_bus::ZenohRouter::start(&listen, &[]).await {
                Ok(r) => break r,
                Err(_) => tokio::time::sleep(Duration::from_millis(100)).await,
            }
        }
    })
    .await;
    assert!(sub_side.wait_connected(WAIT).await);
    assert!(pub_side.wait_connected(WAIT).await);
    assert!(watcher.wait_connected(WAIT).await);
    until_routed(&pub_side, "re/x", &sub).await;
    assert_redeclared(&watcher).await;
}

/// What `umr bus pub --wait-subscribers` reads: our router's count, or Zenoh's admin space.
///
/// The admin space is read only while no declaration is on its way to the router: Zenoh 1.10.2's
/// router answers `@/*/router/subscriber/**` holding its routing tables' read lock and, under
/// it, takes the same read lock again to send each reply; a declaration arriving in between
/// (a writer waiting on that `std` RwLock, which makes later readers wait) deadlocks the router
/// for good (see docs/bus.md, "Known problems on Zenoh"). This is what hung this test in CI. So
/// each (un)declaration is first proved processed with a put (declarations and puts of one
/// session reach the router in order), and only then is the count asked.
async fn the_tools_see_subscriber_counts(r: Net) {
    let a = session(&r, "tool").await;
    let b = session(&r, "b").await;
    let c = session(&r, "c").await;
    let key = umr_bus::KeyExpr::new("cnt/a").unwrap();
    let none = umr_bus::KeyExpr::new("nobody/listens").unwrap();
    let s1 = b.declare_subscriber("cnt/a").await.unwrap();
    let s2 = c.declare_subscriber("cnt/**").await.unwrap();
    until_routed(&a, "cnt/a", &s1).await;
    until_routed(&a, "cnt/a", &s2).await;
    within("both subscriptions counted", async {
        while umr_bus::admin::subscriber_count(&a, &key).await.unwrap() < 2 {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    let count = within("a count", umr_bus::admin::subscriber_count(&a, &key)).await;
    assert_eq!(count.unwrap(), 2);
    let count = within("a count", umr_bus::admin::subscriber_count(&a, &none)).await;
    assert_eq!(count.unwrap(), 0);
    drop(s2);
    // c's next declaration reaches the router after the undeclare.
    let fence = c.declare_subscriber("cnt-fence/x").await.unwrap();
    until_routed(&a, "cnt-fence/x", &fence).await;
    within("the undeclared one no longer counted", async {
        while umr_bus::admin::subscriber_count(&a, &key).await.unwrap() != 1 {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
}
