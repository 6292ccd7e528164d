//! The JSON API and the page forms over real HTTP on 127.0.0.1, against the memory backend:
//! every endpoint, and its refusals.

mod support;

use std::time::Duration;

use serde_json::{json, Value};
use support::*;
use umr_interface::BookingRecord;
use umr_msgs::{BookingStatus, RobotStatus, SimTime, TaskSpec, Teleop, TimeRequest};

fn running_example() -> Value {
    json!({"kind": "transport", "from": "7705", "to": "7005", "object": "a bottle of water", "when": {"asap": true}})
}

fn assert_error(r: &Resp, status: u16, detail_has: &str) {
    assert_eq!(r.status, status, "{}", r.text());
    let b = r.json();
    assert!(b["error"].is_string(), "{b}");
    let d = b["detail"].as_str().unwrap();
    assert!(d.contains(detail_has), "detail {d:?} lacks {detail_has:?}");
}

#[tokio::test]
async fn login_gives_a_token_and_refuses_bad_credentials() {
    let s = site().await;
    let r = send_json(
        s.addr,
        "POST",
        "/api/login",
        None,
        &json!({"username": "alice", "password": "alice-pass"}),
    )
    .await;
    assert_eq!(r.status, 200);
    let b = r.json();
    assert_eq!(b["user"], "alice");
    assert_eq!(b["admin"], false);
    assert_eq!(b["token"].as_str().unwrap().len(), 64);
    let me = get(s.addr, "/api/me", b["token"].as_str()).await;
    assert_eq!(me.json()["user"], "alice");

    let r = send_json(
        s.addr,
        "POST",
        "/api/login",
        None,
        &json!({"username": "alice", "password": "nope"}),
    )
    .await;
    assert_error(&r, 401, "wrong");
    let r = send_json(
        s.addr,
        "POST",
        "/api/login",
        None,
        &json!({"username": "nobody", "password": "x"}),
    )
    .await;
    assert_error(&r, 401, "wrong");
    let r = send_json(
        s.addr,
        "POST",
        "/api/login",
        None,
        &json!({"username": "a b<c>", "password": "x"}),
    )
    .await;
    assert_error(&r, 400, "username");
    let r = request(s.addr, "POST", "/api/login", &[], b"{username").await;
    assert_error(&r, 400, "body");
    let r = send_json(
        s.addr,
        "POST",
        "/api/login",
        None,
        &json!({"username": "alice", "password": "alice-pass", "admin": true}),
    )
    .await;
    assert_error(&r, 400, "unknown field");
}

#[tokio::test]
async fn login_attempts_are_rate_limited_per_user_and_address() {
    let s = site().await;
    for _ in 0..5 {
        let r = send_json(
            s.addr,
            "POST",
            "/api/login",
            None,
            &json!({"username": "alice", "password": "guess"}),
        )
        .await;
        assert_eq!(r.status, 401);
    }
    // Now even the right password is refused for a while.
    let r = send_json(
        s.addr,
        "POST",
        "/api/login",
        None,
        &json!({"username": "alice", "password": "alice-pass"}),
    )
    .await;
    assert_error(&r, 429, "too many failed logins");
    assert!(r.json()["retry_after_s"].as_u64().unwrap() > 0);
    // Someone else is not locked out.
    login(s.addr, "bob", "bob-pass").await;
}

#[tokio::test]
async fn every_endpoint_refuses_callers_who_are_not_logged_in() {
    let s = site().await;
    let cases = [
        ("GET", "/api/me"),
        ("GET", "/api/locations"),
        ("GET", "/api/floors"),
        ("POST", "/api/quote"),
        ("POST", "/api/bookings"),
        ("GET", "/api/bookings"),
        ("GET", "/api/bookings/1"),
        ("DELETE", "/api/bookings/1"),
        ("GET", "/api/robots"),
        ("POST", "/api/robots/cobot2/teleop"),
        ("GET", "/api/robots/cobot2/camera"),
        ("GET", "/api/events"),
        ("POST", "/api/logout"),
        ("GET", "/maps/7.svg"),
    ];
    for (method, path) in cases {
        let r = request(
            s.addr,
            method,
            path,
            &[("Content-Type", "application/json")],
            b"{}",
        )
        .await;
        assert_error(&r, 401, "log in");
        let r = request(
            s.addr,
            method,
            path,
            &[("Authorization", "Bearer 0123")],
            b"{}",
        )
        .await;
        assert_error(&r, 401, "expired");
    }
    // Pages send the browser to the login page instead.
    for path in [
        "/book",
        "/bookings",
        "/monitor",
        "/telepresence",
        "/telepresence/cobot2",
        "/admin",
    ] {
        let r = get(s.addr, path, None).await;
        assert_eq!(r.status, 303, "{path}");
        assert_eq!(r.header("location"), Some("/login"), "{path}");
    }
    let r = get(s.addr, "/api/nothing-here", None).await;
    assert_error(&r, 404, "no such");
}

#[tokio::test]
async fn locations_and_floors() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    let b = get(s.addr, "/api/locations", Some(&t)).await.json();
    let names: Vec<&str> = b["locations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"7705") && names.contains(&"7005"),
        "{names:?}"
    );
    let f = get(s.addr, "/api/floors", Some(&t)).await.json();
    assert_eq!(f["floors"][0]["level"], 7);
    let svg = get(s.addr, "/maps/7.svg", Some(&t)).await;
    assert_eq!(svg.header("content-type"), Some("image/svg+xml"));
    assert!(svg.text().starts_with("<svg") && svg.text().contains("polyline"));
    assert_eq!(get(s.addr, "/maps/9.svg", Some(&t)).await.status, 404);
}

#[tokio::test]
async fn quote_then_book_the_running_example() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    let q = send_json(s.addr, "POST", "/api/quote", Some(&t), &running_example()).await;
    assert_eq!(q.status, 200, "{}", q.text());
    let q = q.json();
    assert_eq!(q["outcome"], "fits");
    assert!(q["robot"].as_str().unwrap().starts_with("cobot"));
    assert_eq!(q["start"], NOW);
    assert_eq!(q["end"], "2026-12-14T18:45:00Z");
    assert!(q.get("booking_id").is_none());
    // A quote stores nothing.
    assert_eq!(
        get(s.addr, "/api/bookings", Some(&t)).await.json()["bookings"],
        json!([])
    );

    let b = send_json(
        s.addr,
        "POST",
        "/api/bookings",
        Some(&t),
        &running_example(),
    )
    .await;
    assert_eq!(b.status, 201, "{}", b.text());
    let b = b.json();
    let id = b["booking_id"].as_u64().unwrap();
    assert_eq!(b["start"], NOW);

    let list = get(s.addr, "/api/bookings", Some(&t)).await.json();
    let one = &list["bookings"][0];
    assert_eq!(one["id"], id);
    assert_eq!(one["phase"], "current");
    assert_eq!(one["status"], "scheduled");
    assert_eq!(
        one["summary"],
        "Transport a bottle of water from 7705 to 7005"
    );
    assert_eq!(one["scheduled_start"], NOW);
    assert_eq!(one["task"]["kind"], "transport");

    let g = get(s.addr, &format!("/api/bookings/{id}"), Some(&t)).await;
    assert_eq!(g.status, 200);
    assert_eq!(g.json()["robot"], one["robot"]);
}

#[tokio::test]
async fn a_time_that_does_not_fit_gets_the_reason_and_proposals() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    let at = json!({"kind": "goto", "room": "7005", "when": {"at": "19:00"}});
    // Both robots get booked at 19:00; a third request at 19:00 cannot fit.
    for _ in 0..2 {
        assert_eq!(
            send_json(s.addr, "POST", "/api/bookings", Some(&t), &at)
                .await
                .status,
            201
        );
    }
    let q = send_json(s.addr, "POST", "/api/quote", Some(&t), &at).await;
    assert_eq!(q.status, 200);
    let q = q.json();
    assert_eq!(q["outcome"], "does_not_fit");
    assert!(q["reason"].as_str().unwrap().contains("busy"));
    assert_eq!(q["proposals"][0], "2026-12-14T19:10:00Z");

    let b = send_json(s.addr, "POST", "/api/bookings", Some(&t), &at).await;
    assert_error(&b, 409, "busy");
    let body = b.json();
    assert_eq!(body["error"], "does_not_fit");
    assert_eq!(body["proposals"][0], "2026-12-14T19:10:00Z");
    assert_eq!(body["conflicts"].as_array().unwrap().len(), 2);
    // Picking the proposal books it.
    let p = json!({"kind": "goto", "room": "7005", "when": {"at": "2026-12-14T19:10:00Z"}});
    assert_eq!(
        send_json(s.addr, "POST", "/api/bookings", Some(&t), &p)
            .await
            .status,
        201
    );
}

#[tokio::test]
async fn bad_booking_bodies_get_clear_400s() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    let cases = [
        (
            json!({"kind": "goto", "room": "7999", "when": {"asap": true}}),
            "no place is called \"7999\"",
        ),
        (
            json!({"kind": "goto", "room": "7005", "when": {"at": "18:00"}}),
            "in the past",
        ),
        (
            json!({"kind": "goto", "room": "7005", "when": {"at": "7 pm"}}),
            "when.at",
        ),
        (
            json!({"kind": "goto", "room": "7005", "when": {"window": ["20:00", "19:00"]}}),
            "after the start",
        ),
        (
            json!({"kind": "goto", "room": "7005", "when": {}}),
            "when must be",
        ),
        (
            json!({"kind": "goto", "room": "7005"}),
            "missing field `when`",
        ),
        (
            json!({"kind": "teleport", "room": "7005", "when": {"asap": true}}),
            "not one of",
        ),
        (
            json!({"kind": "transport", "from": "7705", "to": "7005", "when": {"asap": true}}),
            "needs object",
        ),
        (
            json!({"kind": "message", "room": "7705", "message": "x".repeat(501), "when": {"asap": true}}),
            "longer than 500",
        ),
        (
            json!({"kind": "goto", "room": "7005", "object": "x", "when": {"asap": true}}),
            "does not apply",
        ),
        (json!([1, 2]), "body"),
    ];
    for (body, want) in cases {
        for path in ["/api/quote", "/api/bookings"] {
            let r = send_json(s.addr, "POST", path, Some(&t), &body).await;
            assert_error(&r, 400, want);
        }
    }
    assert!(
        get(s.addr, "/api/bookings", Some(&t)).await.json()["bookings"]
            .as_array()
            .unwrap()
            .is_empty()
    );
}

#[tokio::test]
async fn users_see_and_cancel_only_their_own_bookings() {
    let s = site().await;
    let alice = login(s.addr, "alice", "alice-pass").await;
    let bob = login(s.addr, "bob", "bob-pass").await;
    let root = login(s.addr, "root", "root-pass").await;
    let id = send_json(
        s.addr,
        "POST",
        "/api/bookings",
        Some(&alice),
        &running_example(),
    )
    .await
    .json()["booking_id"]
        .as_u64()
        .unwrap();
    let path = format!("/api/bookings/{id}");

    assert_error(&get(s.addr, &path, Some(&bob)).await, 403, "someone else's");
    assert_error(
        &send_json(s.addr, "DELETE", &path, Some(&bob), &json!(null)).await,
        403,
        "not yours",
    );
    assert!(
        get(s.addr, "/api/bookings", Some(&bob)).await.json()["bookings"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    assert_error(
        &get(s.addr, "/api/bookings?all=true", Some(&bob)).await,
        403,
        "admin",
    );
    assert_error(
        &get(s.addr, "/api/bookings/999", Some(&alice)).await,
        404,
        "no booking 999",
    );
    assert_error(
        &get(s.addr, "/api/bookings/abc", Some(&alice)).await,
        400,
        "number",
    );
    assert_error(
        &get(s.addr, "/api/bookings?all=maybe", Some(&alice)).await,
        400,
        "query",
    );

    // The admin sees everyone's.
    let all = get(s.addr, "/api/bookings?all=true", Some(&root))
        .await
        .json();
    assert_eq!(all["bookings"][0]["user"], "alice");
    assert_eq!(get(s.addr, &path, Some(&root)).await.status, 200);

    // Alice cancels hers; a second cancel is a conflict.
    let r = send_json(s.addr, "DELETE", &path, Some(&alice), &json!(null)).await;
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.json()["booking"]["status"], "cancelled");
    assert_eq!(r.json()["booking"]["phase"], "past");
    assert_eq!(s.backend.cancels()[0].user, "alice");
    assert_error(
        &send_json(s.addr, "DELETE", &path, Some(&alice), &json!(null)).await,
        409,
        "already over",
    );

    // The admin may cancel anyone's.
    let id2 = send_json(
        s.addr,
        "POST",
        "/api/bookings",
        Some(&bob),
        &running_example(),
    )
    .await
    .json()["booking_id"]
        .as_u64()
        .unwrap();
    let r = send_json(
        s.addr,
        "DELETE",
        &format!("/api/bookings/{id2}"),
        Some(&root),
        &json!(null),
    )
    .await;
    assert_eq!(r.status, 200);
    assert!(s.backend.cancels()[1].admin);
}

#[tokio::test]
async fn past_bookings_show_scheduled_and_actual_times_and_outcome() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    let base = now().0;
    let rec = |status, outcome: Option<&str>| BookingRecord {
        id: 0,
        user: "alice".into(),
        spec: TaskSpec::GoToRoom {
            room: "7005".into(),
        },
        when: TimeRequest::Asap,
        status,
        robot: Some("cobot2".into()),
        scheduled_start: Some(SimTime(base - 3_600_000)),
        scheduled_end: Some(SimTime(base - 3_000_000)),
        actual_start: Some(SimTime(base - 3_540_000)),
        actual_end: Some(SimTime(base - 2_900_000)),
        outcome: outcome.map(str::to_string),
    };
    s.backend
        .insert_booking(rec(BookingStatus::Completed, None));
    s.backend
        .insert_booking(rec(BookingStatus::Failed, Some("low battery")));
    let list = get(s.addr, "/api/bookings", Some(&t)).await.json();
    let b = list["bookings"].as_array().unwrap();
    assert_eq!(b[0]["outcome"], "low battery");
    assert_eq!(b[1]["outcome"], "success");
    assert_eq!(b[1]["phase"], "past");
    assert_eq!(b[1]["scheduled_start"], "2026-12-14T17:35:00Z");
    assert_eq!(b[1]["actual_start"], "2026-12-14T17:36:00Z");
    assert_eq!(b[1]["actual_end"], "2026-12-14T17:46:40Z");
}

#[tokio::test]
async fn robots_are_listed_with_state_path_and_trail() {
    let s = site().await;
    let t = login(s.addr, "bob", "bob-pass").await;
    s.backend.push_state(robot_state("cobot2", 12.0, 5.0, 1000));
    let r = get(s.addr, "/api/robots", Some(&t)).await.json();
    let robot = &r["robots"][0];
    assert_eq!(robot["state"]["robot"], "cobot2");
    assert_eq!(robot["state"]["pose"]["x"], 12.0);
    assert_eq!(robot["state"]["battery"], 0.82);
    assert_eq!(robot["trail"], json!([[10.0, 5.0], [12.0, 5.0]]));
    assert_eq!(robot["state"]["path"][1], json!([17.0, 5.0]));
}

/// Books a telepresence slot for alice and puts cobot2 in it.
async fn alice_in_a_telepresence_slot(s: &Site, alice: &str) -> u64 {
    let body =
        json!({"kind": "telepresence", "room": "7705", "duration_min": 20, "when": {"asap": true}});
    let r = send_json(s.addr, "POST", "/api/bookings", Some(alice), &body).await;
    assert_eq!(r.status, 201, "{}", r.text());
    let id = r.json()["booking_id"].as_u64().unwrap();
    s.backend.update_booking(id, |b| {
        b.status = BookingStatus::Executing;
        b.robot = Some("cobot2".into());
    });
    let mut st = robot_state("cobot2", 40.0, 8.0, 5000);
    st.status = RobotStatus::Executing;
    st.booking_id = Some(id);
    s.backend.push_state(st);
    id
}

#[tokio::test]
async fn only_the_slot_owner_drives_and_sees_the_camera() {
    let s = site().await;
    let alice = login(s.addr, "alice", "alice-pass").await;
    let bob = login(s.addr, "bob", "bob-pass").await;
    let root = login(s.addr, "root", "root-pass").await;
    let fwd = json!({"command": "drive", "twist": {"vx": 0.3, "vy": 0.0, "omega": 0.0}});
    let teleop = "/api/robots/cobot2/teleop";

    // No slot yet: nobody drives.
    assert_error(
        &send_json(s.addr, "POST", teleop, Some(&alice), &fwd).await,
        403,
        "not in a telepresence slot",
    );
    alice_in_a_telepresence_slot(&s, &alice).await;

    let r = send_json(s.addr, "POST", teleop, Some(&alice), &fwd).await;
    assert_eq!(r.status, 202, "{}", r.text());
    for cmd in [
        json!({"command": "camera", "pan": 0.4, "tilt": -0.1}),
        json!({"command": "go_to", "floor": 7, "x": 20.0, "y": 15.0}),
        json!({"command": "say", "text": "Hello from afar"}),
        json!({"command": "release"}),
    ] {
        assert_eq!(
            send_json(s.addr, "POST", teleop, Some(&alice), &cmd)
                .await
                .status,
            202,
            "{cmd}"
        );
    }
    let sent = s.backend.teleops();
    assert_eq!(sent.len(), 5);
    assert!(s
        .backend
        .teleop_requests()
        .iter()
        .all(|(_, r)| r.user == "alice"));
    assert_eq!(
        sent[3],
        (
            "cobot2".to_string(),
            Teleop::Say {
                text: "Hello from afar".into()
            }
        )
    );

    assert_error(
        &send_json(s.addr, "POST", teleop, Some(&bob), &fwd).await,
        403,
        "someone else",
    );
    assert_error(
        &send_json(s.addr, "POST", teleop, Some(&root), &fwd).await,
        403,
        "someone else",
    );
    assert_error(
        &send_json(
            s.addr,
            "POST",
            "/api/robots/cobot9/teleop",
            Some(&alice),
            &fwd,
        )
        .await,
        404,
        "no robot",
    );
    for (bad, want) in [
        (
            json!({"command": "drive", "twist": {"vx": 5.0, "vy": 0.0, "omega": 0.0}}),
            "m/s",
        ),
        (
            json!({"command": "go_to", "floor": 3, "x": 1.0, "y": 1.0}),
            "no floor 3",
        ),
        (json!({"command": "say", "text": ""}), "say text"),
        (json!({"command": "jump"}), "body"),
    ] {
        assert_error(
            &send_json(s.addr, "POST", teleop, Some(&alice), &bad).await,
            400,
            want,
        );
    }
    assert_eq!(s.backend.teleops().len(), 5);

    let cam = get(s.addr, "/api/robots/cobot2/camera?pan=0.2", Some(&alice)).await;
    assert_eq!(cam.status, 200);
    assert_eq!(cam.header("content-type"), Some("image/png"));
    assert_eq!(&cam.body[..4], b"\x89PNG");
    assert_error(
        &get(s.addr, "/api/robots/cobot2/camera", Some(&bob)).await,
        403,
        "someone else",
    );
    assert_error(
        &get(s.addr, "/api/robots/cobot2/camera?width=5", Some(&alice)).await,
        400,
        "width",
    );
    assert_error(
        &get(s.addr, "/api/robots/cobot2/camera?pan=left", Some(&alice)).await,
        400,
        "query",
    );
}

#[tokio::test]
async fn events_stream_robot_states_and_only_the_callers_bookings() {
    let s = site().await;
    let alice = login(s.addr, "alice", "alice-pass").await;
    let bob = login(s.addr, "bob", "bob-pass").await;
    let auth = format!("Bearer {alice}");
    let (status, mut ev) =
        SseReader::open(s.addr, "/api/events", &[("Authorization", &auth)]).await;
    assert_eq!(status, 200);
    // The snapshot first.
    let (name, data) = ev.next(Duration::from_secs(5)).await.expect("snapshot");
    assert_eq!(name, "robot");
    assert_eq!(
        serde_json::from_str::<Value>(&data).unwrap()["state"]["pose"]["x"],
        10.0
    );

    s.backend.push_state(robot_state("cobot2", 11.5, 5.0, 2000));
    let (name, data) = ev
        .next(Duration::from_secs(5))
        .await
        .expect("a robot event");
    assert_eq!(name, "robot");
    assert_eq!(
        serde_json::from_str::<Value>(&data).unwrap()["state"]["pose"]["x"],
        11.5
    );

    // Bob's booking is not shown to alice; hers is.
    send_json(
        s.addr,
        "POST",
        "/api/bookings",
        Some(&bob),
        &running_example(),
    )
    .await;
    let id = send_json(
        s.addr,
        "POST",
        "/api/bookings",
        Some(&alice),
        &running_example(),
    )
    .await
    .json()["booking_id"]
        .as_u64()
        .unwrap();
    let (name, data) = ev
        .next(Duration::from_secs(5))
        .await
        .expect("a booking event");
    assert_eq!(name, "booking");
    let b: Value = serde_json::from_str(&data).unwrap();
    assert_eq!(b["id"], id);
    assert_eq!(b["user"], "alice");

    // After logout the stream ends at the next event.
    assert_eq!(
        send_json(s.addr, "POST", "/api/logout", Some(&alice), &json!(null))
            .await
            .status,
        200
    );
    s.backend.push_state(robot_state("cobot2", 13.0, 5.0, 3000));
    assert_eq!(ev.next(Duration::from_secs(5)).await, None);
}

#[tokio::test]
async fn backend_outage_is_503_json() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    s.backend.set_unavailable(true);
    assert_error(
        &send_json(s.addr, "POST", "/api/quote", Some(&t), &running_example()).await,
        503,
        "did not answer",
    );
    assert_error(
        &get(s.addr, "/api/bookings", Some(&t)).await,
        503,
        "did not answer",
    );
    let r = send_json(
        s.addr,
        "POST",
        "/api/login",
        None,
        &json!({"username": "bob", "password": "bob-pass"}),
    )
    .await;
    assert_error(&r, 503, "did not answer");
}

#[tokio::test]
async fn logout_ends_the_session() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    assert_eq!(
        send_json(s.addr, "POST", "/api/logout", Some(&t), &json!(null))
            .await
            .status,
        200
    );
    assert_error(&get(s.addr, "/api/me", Some(&t)).await, 401, "expired");
}

// ------------------------------------------------------------- cookie sessions and pages

struct Browser {
    cookie: String,
    csrf: String,
}

/// Logs in through the login form, as a browser does.
async fn form_login(s: &Site, user: &str, password: &str) -> Browser {
    let page = get(s.addr, "/login", None).await;
    assert_eq!(page.status, 200);
    let (login_csrf, set) = page.cookie("umr_login_csrf").expect("a login CSRF cookie");
    assert!(
        set.contains("HttpOnly") && set.contains("SameSite=Strict"),
        "{set}"
    );
    assert!(page.text().contains(&login_csrf));
    let cookie = format!("umr_login_csrf={login_csrf}");
    let body = format!("username={user}&password={password}&csrf={login_csrf}");
    let r = request(
        s.addr,
        "POST",
        "/login",
        &[
            ("Content-Type", "application/x-www-form-urlencoded"),
            ("Cookie", &cookie),
        ],
        body.as_bytes(),
    )
    .await;
    assert_eq!(r.status, 303, "{}", r.text());
    let (session, set) = r.cookie("umr_session").expect("a session cookie");
    assert!(
        set.contains("HttpOnly") && set.contains("SameSite=Strict") && set.contains("Path=/"),
        "{set}"
    );
    let cookie = format!("umr_session={session}");
    let page = request(s.addr, "GET", "/book", &[("Cookie", &cookie)], b"").await;
    assert_eq!(page.status, 200);
    let text = page.text();
    let at = text
        .find("name=\"csrf-token\" content=\"")
        .expect("the CSRF meta tag")
        + 27;
    let csrf = text[at..at + 64].to_string();
    Browser { cookie, csrf }
}

#[tokio::test]
async fn the_login_form_needs_its_csrf_token() {
    let s = site().await;
    let page = get(s.addr, "/login", None).await;
    let (login_csrf, _) = page.cookie("umr_login_csrf").unwrap();
    let cookie = format!("umr_login_csrf={login_csrf}");
    let form = [
        ("Content-Type", "application/x-www-form-urlencoded"),
        ("Cookie", cookie.as_str()),
    ];
    let r = request(
        s.addr,
        "POST",
        "/login",
        &form,
        b"username=alice&password=alice-pass&csrf=forged",
    )
    .await;
    assert_eq!(r.status, 403);
    assert!(r.cookie("umr_session").is_none());
    let r = request(
        s.addr,
        "POST",
        "/login",
        &[("Content-Type", "application/x-www-form-urlencoded")],
        format!("username=alice&password=alice-pass&csrf={login_csrf}").as_bytes(),
    )
    .await;
    assert_eq!(r.status, 403, "no cookie");
    let r = request(
        s.addr,
        "POST",
        "/login",
        &form,
        format!("username=alice&password=bad&csrf={login_csrf}").as_bytes(),
    )
    .await;
    assert_eq!(r.status, 401);
    assert!(r.text().contains("wrong"));
}

#[tokio::test]
async fn cookie_sessions_need_the_csrf_token_on_every_change() {
    let s = site().await;
    let b = form_login(&s, "alice", "alice-pass").await;
    let json_ct = ("Content-Type", "application/json");
    let body = running_example().to_string();
    let no_csrf = [json_ct, ("Cookie", b.cookie.as_str())];
    let with_csrf = [
        json_ct,
        ("Cookie", b.cookie.as_str()),
        ("X-CSRF-Token", b.csrf.as_str()),
    ];
    let forged = [
        json_ct,
        ("Cookie", b.cookie.as_str()),
        ("X-CSRF-Token", "0000"),
    ];

    assert_error(
        &request(s.addr, "POST", "/api/quote", &no_csrf, body.as_bytes()).await,
        403,
        "CSRF",
    );
    assert_error(
        &request(s.addr, "POST", "/api/bookings", &forged, body.as_bytes()).await,
        403,
        "CSRF",
    );
    // Reads need no token.
    assert_eq!(
        request(s.addr, "GET", "/api/bookings", &no_csrf, b"")
            .await
            .status,
        200
    );
    let r = request(s.addr, "POST", "/api/bookings", &with_csrf, body.as_bytes()).await;
    assert_eq!(r.status, 201, "{}", r.text());
    let id = r.json()["booking_id"].as_u64().unwrap();

    let del = format!("/api/bookings/{id}");
    assert_error(
        &request(s.addr, "DELETE", &del, &no_csrf, b"").await,
        403,
        "CSRF",
    );
    let form = [
        ("Content-Type", "application/x-www-form-urlencoded"),
        ("Cookie", b.cookie.as_str()),
    ];
    let cancel = format!("/bookings/{id}/cancel");
    assert_eq!(
        request(s.addr, "POST", &cancel, &form, b"").await.status,
        403
    );
    assert_eq!(
        request(s.addr, "POST", &cancel, &form, b"csrf=bad")
            .await
            .status,
        403
    );
    let tele = json!({"command": "say", "text": "hi"}).to_string();
    assert_error(
        &request(
            s.addr,
            "POST",
            "/api/robots/cobot2/teleop",
            &no_csrf,
            tele.as_bytes(),
        )
        .await,
        403,
        "CSRF",
    );
    assert_eq!(
        request(s.addr, "POST", "/logout", &form, b"").await.status,
        403
    );
    // The booking is still there.
    assert_eq!(s.backend.cancels().len(), 0);
    let ok = request(
        s.addr,
        "POST",
        &cancel,
        &form,
        format!("csrf={}", b.csrf).as_bytes(),
    )
    .await;
    assert_eq!(ok.status, 303);
    assert_eq!(
        ok.header("location"),
        Some(format!("/bookings?cancelled={id}").as_str())
    );
}

#[tokio::test]
async fn the_booking_forms_quote_confirm_and_book() {
    let s = site().await;
    let b = form_login(&s, "alice", "alice-pass").await;
    let form = [
        ("Content-Type", "application/x-www-form-urlencoded"),
        ("Cookie", b.cookie.as_str()),
    ];
    let fields = format!(
        "csrf={}&kind=transport&from=7705&to=7005&object=a+bottle+of+water&room=&message=&when_mode=asap&at_time=&window_start=&window_end=",
        b.csrf
    );
    let r = request(s.addr, "POST", "/book/quote", &form, fields.as_bytes()).await;
    assert_eq!(r.status, 200, "{}", r.text());
    let page = r.text();
    assert!(
        page.contains("id=\"confirm-start\">2026-12-14 18:35<"),
        "{page}"
    );
    assert!(page.contains("id=\"confirm-end\">2026-12-14 18:45<"));
    assert!(page.contains("Transport a bottle of water from 7705 to 7005"));
    assert!(s.backend.cancels().is_empty());

    let r = request(s.addr, "POST", "/book/confirm", &form, fields.as_bytes()).await;
    assert_eq!(r.status, 303);
    let to = r.header("location").unwrap().to_string();
    assert!(to.starts_with("/bookings?booked="), "{to}");
    let list = request(s.addr, "GET", &to, &[("Cookie", &b.cookie)], b"")
        .await
        .text();
    assert!(list.contains("Booked #1: cobot"), "{list}");
    assert!(list.contains("id=\"cancel-1\""));

    // Unknown room: the form comes back with the reason.
    let bad = fields.replace("from=7705", "from=7999");
    let r = request(s.addr, "POST", "/book/quote", &form, bad.as_bytes()).await;
    assert_eq!(r.status, 400);
    assert!(
        r.text().contains("no place is called &quot;7999&quot;"),
        "{}",
        r.text()
    );
    // Without the token nothing is quoted.
    let r = request(
        s.addr,
        "POST",
        "/book/quote",
        &form,
        fields.replace(&b.csrf, "x").as_bytes(),
    )
    .await;
    assert_eq!(r.status, 403);
}

#[tokio::test]
async fn the_no_fit_page_offers_the_proposals() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    let at = json!({"kind": "goto", "room": "7005", "when": {"at": "19:00"}});
    for _ in 0..2 {
        send_json(s.addr, "POST", "/api/bookings", Some(&t), &at).await;
    }
    let b = form_login(&s, "alice", "alice-pass").await;
    let form = [
        ("Content-Type", "application/x-www-form-urlencoded"),
        ("Cookie", b.cookie.as_str()),
    ];
    let fields = format!(
        "csrf={}&kind=goto&room=7005&when_mode=at&at_time=19%3A00",
        b.csrf
    );
    let r = request(s.addr, "POST", "/book/quote", &form, fields.as_bytes()).await;
    assert_eq!(r.status, 409);
    let page = r.text();
    assert!(page.contains("id=\"nofit-reason\""), "{page}");
    assert!(page.contains("2026-12-14 19:10"));
    assert!(page.contains("value=\"2026-12-14T19:10:00Z\""));
}

#[tokio::test]
async fn no_field_injects_markup_into_pages() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    let evil = "<script>alert('x')</script><img src=x onerror=alert(1)>";
    let body = json!({"kind": "message", "room": "7705", "message": evil, "when": {"asap": true}});
    assert_eq!(
        send_json(s.addr, "POST", "/api/bookings", Some(&t), &body)
            .await
            .status,
        201
    );
    let mut st = robot_state("cobot2", 10.0, 5.0, 3000);
    st.progress = Some(evil.into());
    s.backend.push_state(st);
    let b = form_login(&s, "alice", "alice-pass").await;
    for path in [
        "/bookings",
        "/monitor",
        "/telepresence",
        "/telepresence/cobot2",
    ] {
        let page = request(s.addr, "GET", path, &[("Cookie", &b.cookie)], b"").await;
        assert_eq!(page.status, 200, "{path}");
        let text = page.text();
        assert!(!text.contains("<script>alert"), "{path}: {text}");
        assert!(!text.contains("<img src=x"), "{path}");
        let csp = page.header("content-security-policy").unwrap();
        assert!(csp.contains("script-src 'self'"), "{csp}");
        assert_eq!(page.header("x-frame-options"), Some("DENY"));
    }
    let list = request(s.addr, "GET", "/bookings", &[("Cookie", &b.cookie)], b"")
        .await
        .text();
    assert!(
        list.contains("&lt;script&gt;alert('x')&lt;/script&gt;"),
        "{list}"
    );
}

#[tokio::test]
async fn the_admin_page_is_for_admins() {
    let s = site().await;
    let alice = form_login(&s, "alice", "alice-pass").await;
    assert_eq!(
        request(s.addr, "GET", "/admin", &[("Cookie", &alice.cookie)], b"")
            .await
            .status,
        403
    );
    let t = login(s.addr, "bob", "bob-pass").await;
    send_json(
        s.addr,
        "POST",
        "/api/bookings",
        Some(&t),
        &running_example(),
    )
    .await;
    let root = form_login(&s, "root", "root-pass").await;
    let page = request(s.addr, "GET", "/admin", &[("Cookie", &root.cookie)], b"").await;
    assert_eq!(page.status, 200);
    assert!(page.text().contains("<td>bob</td>"), "{}", page.text());
}

#[tokio::test]
async fn the_telepresence_page_shows_controls_only_to_the_slot_owner() {
    let s = site().await;
    let t = login(s.addr, "alice", "alice-pass").await;
    alice_in_a_telepresence_slot(&s, &t).await;
    let alice = form_login(&s, "alice", "alice-pass").await;
    let bob = form_login(&s, "bob", "bob-pass").await;
    let a = request(
        s.addr,
        "GET",
        "/telepresence/cobot2",
        &[("Cookie", &alice.cookie)],
        b"",
    )
    .await
    .text();
    assert!(
        a.contains("id=\"camera\"") && a.contains("id=\"drive-forward\""),
        "{a}"
    );
    let b = request(
        s.addr,
        "GET",
        "/telepresence/cobot2",
        &[("Cookie", &bob.cookie)],
        b"",
    )
    .await
    .text();
    assert!(
        !b.contains("id=\"camera\"") && b.contains("id=\"tele-refused\""),
        "{b}"
    );
    let idx = request(
        s.addr,
        "GET",
        "/telepresence",
        &[("Cookie", &alice.cookie)],
        b"",
    )
    .await
    .text();
    assert!(idx.contains("your slot"), "{idx}");
}

#[tokio::test]
async fn obstacles_from_the_depth_scan_in_map_coordinates() {
    let s = site().await;
    let t = login(s.addr, "bob", "bob-pass").await;
    let none = get(s.addr, "/api/robots/cobot2/obstacles", Some(&t)).await;
    assert_eq!(none.status, 200);
    assert_eq!(none.json(), Value::Null);
    s.backend.push_scan(
        "cobot2",
        &umr_msgs::Scan {
            stamp: now(),
            angle_min: 0.0,
            angle_step: 0.1,
            range_min_m: 0.1,
            range_max_m: 5.0,
            ranges: vec![Some(2.0), None],
        },
    );
    let o = get(s.addr, "/api/robots/cobot2/obstacles", Some(&t))
        .await
        .json();
    assert_eq!(o["floor"], 7);
    assert_eq!(o["points"].as_array().unwrap().len(), 1);
    // cobot2 is at (10, 5) facing 0.5 rad
    let x = o["points"][0][0].as_f64().unwrap();
    assert!((x - (10.0 + 2.0 * 0.5f64.cos())).abs() < 1e-9, "{o}");
    assert_error(
        &get(s.addr, "/api/robots/cobot9/obstacles", Some(&t)).await,
        404,
        "no such robot",
    );
    assert_error(
        &get(s.addr, "/api/robots/cobot2/obstacles", None).await,
        401,
        "log in",
    );
}
