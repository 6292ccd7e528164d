//! The bus backend against the real bus router and the real kbase agent (SQLite in a temp
//! dir), with a scripted scheduling agent (the real one answers the same queryables), through
//! the web API on 127.0.0.1: logging in checks the kbase's argon2 hashes, bookings are stored
//! and listed from the kbase, robot states and booking events arrive live, teleop commands and
//! camera images cross the bus, the clock follows `umr/clock`, and a robot whose manager
//! vanishes shows offline.

mod support;

use std::time::{Duration, Instant};

use serde_json::{json, Value};
use support::*;
use umr_bus::{CongestionControl, Router, RouterConfig, Session};
use umr_interface::bus_backend::BusBackend;
use umr_interface::Backend;
use umr_msgs::kbase::{self as kb, KbaseReply};
use umr_msgs::{
    keys, BookingEvent, BookingRequest, CameraImage, CancelReply, CancelRequest, ClockTick,
    QuoteReply, RobotStatus, Teleop, TeleopRequest, TimeRequest,
};

async fn open(addr: &str, name: &str) -> Session {
    umr_bus::open(umr_bus::Config::connect(addr).name(name))
        .await
        .unwrap()
}

async fn kbase_get<Rep: serde::de::DeserializeOwned>(
    s: &Session,
    suffix: &str,
    body: Vec<u8>,
) -> Rep {
    let replies = s
        .get(&keys::kbase(suffix))
        .payload(body)
        .timeout(Duration::from_secs(5))
        .await
        .unwrap();
    let r = replies.recv_async().await.expect("the kbase answers");
    let sample = r.into_result().unwrap();
    let reply: KbaseReply<Rep> = serde_json::from_slice(sample.payload()).unwrap();
    reply.into_result().unwrap()
}

/// A scheduling agent that accepts everything ASAP on cobot2 (one minute from now, ten
/// minutes long), refuses exact times, and records bookings and cancels in the kbase.
async fn scheduler(s: Session) {
    let q = s.declare_queryable("umr/scheduling/*").await.unwrap();
    while let Ok(query) = q.recv_async().await {
        let key = query.key_expr().as_str().to_string();
        let body = query.payload().map(|b| b.to_vec()).unwrap_or_default();
        let now = support::now();
        let reply: Vec<u8> = if key == keys::SCHEDULING_CANCEL {
            let c: CancelRequest = serde_json::from_slice(&body).unwrap();
            let upd = kb::UpdateBooking {
                booking_id: c.booking_id,
                stamp: Some(now),
                change: kb::BookingChange::Cancelled {
                    detail: String::new(),
                    actual_end: None,
                    distance_m: None,
                },
            };
            let b: kb::Booking = kbase_get(&s, kb::BOOKINGS_UPDATE, umr_msgs::encode(&upd)).await;
            publish_event(&s, &b).await;
            umr_msgs::encode(&CancelReply::Cancelled {
                booking_id: b.id,
                was_executing: false,
            })
        } else {
            let r: BookingRequest = serde_json::from_slice(&body).unwrap();
            let (start, end) = (now.plus_secs(60.0), now.plus_secs(660.0));
            if let TimeRequest::At(t) = r.when {
                umr_msgs::encode(&QuoteReply::DoesNotFit {
                    reason: "cobot2 is busy then".into(),
                    conflicts: vec![],
                    proposals: vec![t.plus_secs(600.0)],
                })
            } else if key == keys::SCHEDULING_BOOK {
                let create = kb::CreateBooking {
                    user: r.user,
                    spec: r.spec,
                    when: r.when,
                    window_start: now,
                    window_end: now.plus_secs(3600.0),
                    schedule: Some(kb::Assignment {
                        robot: "cobot2".into(),
                        planned_start: start,
                        planned_end: end,
                    }),
                    stamp: Some(now),
                };
                let b: kb::Booking =
                    kbase_get(&s, kb::BOOKINGS_CREATE, umr_msgs::encode(&create)).await;
                publish_event(&s, &b).await;
                umr_msgs::encode(&QuoteReply::Fits {
                    booking_id: Some(b.id),
                    robot: "cobot2".into(),
                    start,
                    end,
                })
            } else {
                umr_msgs::encode(&QuoteReply::Fits {
                    booking_id: None,
                    robot: "cobot2".into(),
                    start,
                    end,
                })
            }
        };
        query.reply(key.as_str(), reply).await.unwrap();
    }
}

async fn publish_event(s: &Session, b: &kb::Booking) {
    let ev = BookingEvent {
        booking_id: b.id,
        user: b.user.clone(),
        status: b.status,
        robot: b.robot.clone(),
        planned_start: b.planned_start,
        planned_end: b.planned_end,
        detail: None,
        stamp: b.updated,
    };
    s.put(keys::BOOKING_EVENTS, umr_msgs::encode(&ev))
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
}

/// The camera of cobot2: a 2×2 PNG.
async fn camera(s: Session) {
    let q = s
        .declare_queryable(keys::robot_camera("cobot2"))
        .await
        .unwrap();
    while let Ok(query) = q.recv_async().await {
        let img = CameraImage {
            stamp: support::now(),
            format: "png".into(),
            width: 2,
            height: 2,
            data_base64: "iVBORw0KGgoAAAANSUhEUgAAAAIAAAACCAIAAAD91JpzAAAAEklEQVR4nGM4YaOhUXGCAUIBACNyBSmC4Lu9AAAAAElFTkSuQmCC".into(),
        };
        query
            .reply(keys::robot_camera("cobot2"), umr_msgs::encode(&img))
            .await
            .unwrap();
    }
}

async fn eventually<T>(what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_site_over_the_bus_with_the_real_kbase() {
    let router = Router::bind("127.0.0.1:0", RouterConfig::default())
        .await
        .unwrap()
        .spawn()
        .unwrap();
    let bus = router.local_addr().to_string();
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("kbase.sqlite");
    {
        let mut store = umr_kbase::Store::open(&db).unwrap();
        store.add_user("alice", "alice-pass", false, false).unwrap();
        store.add_user("bob", "bob-pass", false, false).unwrap();
    }
    let (stop_kbase, kbase_stopped) = tokio::sync::oneshot::channel::<()>();
    let kbase = tokio::spawn(umr_kbase::agent::run_agent_on(
        umr_kbase::AgentConfig {
            bus: bus.clone(),
            db: db.clone(),
            nominal_speed_mps: 1.0,
            store: Default::default(),
            demo_users: vec![],
            admin_user: None,
        },
        open(&bus, "kbase").await,
        async {
            let _ = kbase_stopped.await;
        },
    ));
    tokio::spawn(scheduler(open(&bus, "scheduling").await));
    tokio::spawn(camera(open(&bus, "sim").await));
    let robot = open(&bus, "robot").await;
    // Wait until the kbase answers.
    let mut ready = false;
    for _ in 0..100 {
        let r = robot
            .get(&keys::kbase(kb::USERS_LIST))
            .payload("{}")
            .timeout(Duration::from_millis(500))
            .await
            .unwrap();
        if r.recv_async().await.is_ok() {
            ready = true;
            break;
        }
    }
    assert!(ready, "the kbase agent did not come up");

    let (locations, floors) = building();
    let backend = BusBackend::start(
        open(&bus, "interface").await,
        locations,
        floors,
        Duration::from_secs(3),
    )
    .await
    .unwrap();
    let (addr, _stop_web) = serve_backend(backend.clone()).await;

    // The clock follows umr/clock.
    let t0 = support::now();
    robot
        .put(
            keys::CLOCK,
            umr_msgs::encode(&ClockTick {
                now: t0,
                rtf: 1.0,
                step: 1,
            }),
        )
        .await
        .unwrap();
    eventually("the clock", || {
        let now = backend.now();
        (now >= t0 && now.secs_since(t0) < 5.0).then_some(())
    })
    .await;

    // Log in against the kbase's argon2 hashes.
    let r = send_json(
        addr,
        "POST",
        "/api/login",
        None,
        &json!({"username": "alice", "password": "nope"}),
    )
    .await;
    assert_eq!(r.status, 401, "{}", r.text());
    let alice = login(addr, "alice", "alice-pass").await;
    let bob = login(addr, "bob", "bob-pass").await;

    // Robot states and booking events stream live.
    let auth = format!("Bearer {alice}");
    let (status, mut events) =
        SseReader::open(addr, "/api/events", &[("Authorization", &auth)]).await;
    assert_eq!(status, 200);
    let mut st = robot_state("cobot2", 12.0, 4.0, 1000);
    st.status = RobotStatus::Executing;
    robot
        .put(keys::robot_state("cobot2"), umr_msgs::encode(&st))
        .await
        .unwrap();
    let (name, data) = events
        .next(Duration::from_secs(5))
        .await
        .expect("a robot event");
    assert_eq!(name, "robot");
    assert_eq!(
        serde_json::from_str::<Value>(&data).unwrap()["state"]["pose"]["x"],
        12.0
    );
    let robots = get(addr, "/api/robots", Some(&alice)).await.json();
    assert_eq!(robots["robots"][0]["state"]["status"], "executing");

    // Quote and book the running example: stored in the kbase, listed from it.
    let example = json!({"kind": "transport", "from": "7705", "to": "7005", "object": "a bottle of water", "when": {"asap": true}});
    let q = send_json(addr, "POST", "/api/quote", Some(&alice), &example).await;
    assert_eq!(q.status, 200, "{}", q.text());
    assert_eq!(q.json()["start"], "2026-12-14T18:36:00Z");
    let b = send_json(addr, "POST", "/api/bookings", Some(&alice), &example).await;
    assert_eq!(b.status, 201, "{}", b.text());
    let id = b.json()["booking_id"].as_u64().unwrap();
    let (name, data) = events
        .next(Duration::from_secs(5))
        .await
        .expect("a booking event");
    assert_eq!(name, "booking");
    let ev: Value = serde_json::from_str(&data).unwrap();
    assert_eq!(
        (ev["id"].as_u64(), ev["status"].as_str()),
        (Some(id), Some("scheduled"))
    );
    let list = get(addr, "/api/bookings", Some(&alice)).await.json();
    assert_eq!(list["bookings"][0]["id"], id);
    assert_eq!(list["bookings"][0]["scheduled_end"], "2026-12-14T18:46:00Z");
    assert_eq!(
        list["bookings"][0]["summary"],
        "Transport a bottle of water from 7705 to 7005"
    );
    assert!(
        get(addr, "/api/bookings", Some(&bob)).await.json()["bookings"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    assert_eq!(
        get(addr, &format!("/api/bookings/{id}"), Some(&bob))
            .await
            .status,
        403
    );
    assert_eq!(
        get(addr, "/api/bookings/999", Some(&alice)).await.status,
        404
    );

    // An exact time that does not fit: 409 with the scheduler's reason and proposal.
    let at = json!({"kind": "goto", "room": "7005", "when": {"at": "19:00"}});
    let r = send_json(addr, "POST", "/api/bookings", Some(&alice), &at).await;
    assert_eq!(r.status, 409, "{}", r.text());
    assert_eq!(r.json()["proposals"][0], "2026-12-14T19:10:00Z");

    // Cancel: recorded in the kbase, announced, shown as past.
    let r = send_json(
        addr,
        "DELETE",
        &format!("/api/bookings/{id}"),
        Some(&alice),
        &json!(null),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.json()["booking"]["status"], "cancelled");
    assert_eq!(r.json()["booking"]["outcome"], "cancelled by the user");
    let (_, data) = events
        .next(Duration::from_secs(5))
        .await
        .expect("the cancel event");
    assert_eq!(
        serde_json::from_str::<Value>(&data).unwrap()["status"],
        "cancelled"
    );

    // Telepresence: a slot under way on cobot2; the commands go out on its teleop key.
    let tele = send_json(
        addr,
        "POST",
        "/api/bookings",
        Some(&alice),
        &json!({"kind": "telepresence", "room": "7705", "when": {"asap": true}}),
    )
    .await;
    let tid = tele.json()["booking_id"].as_u64().unwrap();
    let upd = kb::UpdateBooking {
        booking_id: tid,
        stamp: Some(t0),
        change: kb::BookingChange::Executing { actual_start: t0 },
    };
    let _: kb::Booking = kbase_get(&robot, kb::BOOKINGS_UPDATE, umr_msgs::encode(&upd)).await;
    let teleops =
        umr_runtime::typed::subscribe::<TeleopRequest>(&robot, keys::robot_teleop("cobot2"))
            .await
            .unwrap();
    let mut st = robot_state("cobot2", 40.0, 8.0, 2000);
    st.status = RobotStatus::Executing;
    st.booking_id = Some(tid);
    robot
        .put(keys::robot_state("cobot2"), umr_msgs::encode(&st))
        .await
        .unwrap();
    eventually("cobot2 in the slot", || {
        backend
            .robots()
            .iter()
            .any(|r| r.state.booking_id == Some(tid))
            .then_some(())
    })
    .await;
    let say = json!({"command": "say", "text": "Hello from home"});
    assert_eq!(
        send_json(addr, "POST", "/api/robots/cobot2/teleop", Some(&bob), &say)
            .await
            .status,
        403
    );
    let r = send_json(
        addr,
        "POST",
        "/api/robots/cobot2/teleop",
        Some(&alice),
        &say,
    )
    .await;
    assert_eq!(r.status, 202, "{}", r.text());
    let got = tokio::time::timeout(Duration::from_secs(5), teleops.recv_async())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        got.msg,
        TeleopRequest {
            user: "alice".into(),
            command: Teleop::Say {
                text: "Hello from home".into()
            }
        }
    );
    let cam = get(addr, "/api/robots/cobot2/camera", Some(&alice)).await;
    assert_eq!(cam.status, 200, "{}", cam.text());
    assert_eq!(&cam.body[..4], b"\x89PNG");

    // The robot manager's token vanishes: the robot shows offline.
    let manager = open(&bus, "robot-manager").await;
    let token = manager
        .liveliness()
        .declare_token(keys::alive("robot-manager", "cobot2"))
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    drop(token);
    eventually("cobot2 offline", || {
        backend
            .robots()
            .iter()
            .any(|r| r.state.status == RobotStatus::Offline)
            .then_some(())
    })
    .await;

    // With the kbase gone, pages and API say so instead of hanging.
    let _ = stop_kbase.send(());
    kbase.await.unwrap().unwrap();
    let r = get(addr, "/api/bookings", Some(&alice)).await;
    assert_eq!(r.status, 503, "{}", r.text());
    assert!(
        r.json()["detail"].as_str().unwrap().contains("kbase"),
        "{}",
        r.text()
    );
}
