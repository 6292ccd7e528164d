//! Browser tests: the site in headless Chromium, driven over WebDriver (chromedriver), against
//! the memory backend. They log in, book the paper's running example (a bottle of water from
//! 7705 to 7005, as soon as possible), read the confirmation's start and end, view and cancel
//! bookings, watch a robot move on the monitor, drive in a telepresence slot, and open the
//! admin view — saving a screenshot of each page under `tests/artifacts/browser/`.
//!
//! Chromium and chromedriver come from Debian's `chromium` and `chromium-driver` (or the
//! paths in `UMR_CHROMIUM` / `UMR_CHROMEDRIVER`). When they are missing the test fails under
//! `CI=true` and is skipped with a notice otherwise.

#[path = "../../crates/agents/interface/tests/support/mod.rs"]
mod support;
mod webdriver;

use std::path::PathBuf;

use support::*;
use umr_msgs::{BookingStatus, RobotStatus, Teleop};
use webdriver::{find, Driver};

fn artifacts() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../tests/artifacts/browser");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The browser and its driver, or `None` (with a notice) when they are missing outside CI.
fn browser() -> Option<(PathBuf, PathBuf)> {
    let chromium = find(
        "UMR_CHROMIUM",
        &["chromium", "chromium-browser", "google-chrome"],
    );
    let driver = find("UMR_CHROMEDRIVER", &["chromedriver"]);
    match (chromium, driver) {
        (Some(c), Some(d)) => Some((c, d)),
        (c, d) => {
            let msg = format!(
                "browser tests need chromium ({}) and chromedriver ({}): apt-get install chromium chromium-driver",
                if c.is_some() { "found" } else { "missing" },
                if d.is_some() { "found" } else { "missing" },
            );
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("{msg} (CI=true, so this is a failure, not a skip)");
            }
            eprintln!("SKIPPED: {msg}");
            None
        }
    }
}

async fn log_in(d: &Driver, s: &Site, user: &str, password: &str) {
    d.goto(&s.url("/login")).await;
    d.type_into("#username", user).await;
    d.type_into("#password", password).await;
    d.click("#login-submit").await;
    d.wait_for("the Book a Robot page", || async {
        d.current_url().await.ends_with("/book").then_some(())
    })
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn book_view_cancel_monitor_telepresence_admin() {
    let Some((chromium, chromedriver)) = browser() else {
        return;
    };
    // The scenario's future is large in a debug build: keep it off the test thread's stack.
    Box::pin(scenario(chromium, chromedriver)).await;
}

async fn scenario(chromium: PathBuf, chromedriver: PathBuf) {
    let out = artifacts();
    let s = site().await;
    let d = Driver::start(&chromedriver, &chromium).await;

    // Log in (a wrong password first: the page says so).
    d.goto(&s.url("/login")).await;
    d.screenshot(&out.join("01-login.png")).await;
    d.type_into("#username", "alice").await;
    d.type_into("#password", "wrong").await;
    d.click("#login-submit").await;
    assert!(d.text("#login-error").await.contains("wrong"));
    log_in(&d, &s, "alice", "alice-pass").await;
    assert_eq!(d.text("#whoami").await, "alice");

    // Book the running example: Transport a bottle of water from 7705 to 7005, ASAP.
    d.click("#kind option[value=transport]").await;
    d.type_into("#from", "7705").await;
    d.type_into("#to", "7005").await;
    d.type_into("#object", "a bottle of water").await;
    d.click("#when-asap").await;
    d.screenshot(&out.join("02-book.png")).await;
    d.click("#quote").await;

    // The confirmation screen shows robot, start and estimated end before booking.
    let robot = d.text("#confirm-robot").await;
    assert!(robot.starts_with("cobot"), "{robot}");
    assert_eq!(d.text("#confirm-start").await, "2026-12-14 18:35");
    assert_eq!(d.text("#confirm-end").await, "2026-12-14 18:45");
    assert_eq!(
        d.text("#confirm-task").await,
        "Transport a bottle of water from 7705 to 7005"
    );
    d.screenshot(&out.join("03-confirm.png")).await;
    d.click("#confirm-submit").await;

    // View Bookings: the new one is current.
    assert!(d.appears("#current #booking-1").await);
    let flash = d.text("#flash").await;
    assert!(
        flash.starts_with("Booked #1:") && flash.contains("18:35") && flash.contains("18:45"),
        "{flash}"
    );

    // A second booking at a time from the 10-minute picker, which then gets cancelled.
    d.click("nav a[href='/book']").await;
    d.click("#kind option[value=goto]").await;
    d.type_into("#room", "kitchen-7").await;
    d.click("#at_time option[value='19:00']").await;
    d.click("#when-at").await;
    d.click("#quote").await;
    assert_eq!(d.text("#confirm-start").await, "2026-12-14 19:00");
    d.click("#confirm-submit").await;
    assert!(d.appears("#current #booking-2").await);
    d.screenshot(&out.join("04-bookings.png")).await;
    d.click("#cancel-2").await;
    // The page the cancel leads to (reading the flash at once can read the old page's).
    assert!(d.appears("#past #booking-2").await);
    assert_eq!(d.text("#flash").await, "Booking #2 is cancelled.");
    assert!(d.appears("#current #booking-1").await);
    assert_eq!(d.text("#past #booking-2 .status").await, "cancelled");
    assert_eq!(
        d.text("#past #booking-2 .outcome").await,
        "cancelled by the user"
    );
    d.screenshot(&out.join("05-bookings-after-cancel.png"))
        .await;

    // Two robots at the same time: the third request does not fit and offers times.
    let t = login(s.addr, "bob", "bob-pass").await;
    for _ in 0..2 {
        let body = serde_json::json!({"kind": "goto", "room": "7001", "when": {"at": "20:00"}});
        assert_eq!(
            send_json(s.addr, "POST", "/api/bookings", Some(&t), &body)
                .await
                .status,
            201
        );
    }
    d.click("nav a[href='/book']").await;
    d.click("#kind option[value=goto]").await;
    d.type_into("#room", "7001").await;
    d.click("#at_time option[value='20:00']").await;
    d.click("#when-at").await;
    d.click("#quote").await;
    assert!(d.text("#nofit-reason").await.contains("busy"));
    assert_eq!(
        d.text("#proposals li:first-child button").await,
        "2026-12-14 20:10"
    );
    d.screenshot(&out.join("06-does-not-fit.png")).await;
    d.click("#proposals li:first-child button").await;
    assert_eq!(d.text("#confirm-start").await, "2026-12-14 20:10");

    // Monitor: cobot2 is drawn where it is and follows its states without a reload.
    d.click("nav a[href='/monitor']").await;
    d.wait_for("the live connection", || async {
        (d.text("#live-status").await == "connected").then_some(())
    })
    .await;
    let cx = || async { d.attribute("#robot-cobot2 .robot-body", "cx").await };
    assert_eq!(
        d.wait_for("cobot2 drawn", || async { cx().await }).await,
        "10"
    );
    assert_eq!(d.text("#row-cobot2 .progress").await, "");
    assert_eq!(
        d.attribute("#row-cobot2 a", "href").await.as_deref(),
        Some("http://127.0.0.1:7461/")
    );
    d.screenshot(&out.join("07-monitor.png")).await;
    let mut st = robot_state("cobot2", 25.0, 6.0, 10_000);
    st.status = RobotStatus::Executing;
    st.booking_id = Some(1);
    st.progress = Some("Going to 7705 to pick up a bottle of water".into());
    s.backend.push_state(st);
    d.wait_for("cobot2 to move", || async {
        (cx().await.as_deref() == Some("25")).then_some(())
    })
    .await;
    // page y = flip (20) - map y (6)
    assert_eq!(
        d.attribute("#robot-cobot2 .robot-body", "cy")
            .await
            .as_deref(),
        Some("14")
    );
    assert_eq!(
        d.text("#row-cobot2 .progress").await,
        "Going to 7705 to pick up a bottle of water"
    );
    let trail = d
        .attribute("#robot-cobot2 .robot-trail", "points")
        .await
        .unwrap();
    assert_eq!(trail, "10,15 25,14");
    d.screenshot(&out.join("08-monitor-moved.png")).await;

    // Telepresence: alice's slot is under way on cobot1; she drives it from the page.
    let tp = send_json(
        s.addr,
        "POST",
        "/api/bookings",
        Some(&login(s.addr, "alice", "alice-pass").await),
        &serde_json::json!({"kind": "telepresence", "room": "7705", "when": {"asap": true}}),
    )
    .await;
    let tid = tp.json()["booking_id"].as_u64().unwrap();
    s.backend.update_booking(tid, |b| {
        b.status = BookingStatus::Executing;
        b.robot = Some("cobot1".into());
    });
    let mut st = robot_state("cobot1", 40.0, 8.0, 10_000);
    st.status = RobotStatus::Executing;
    st.booking_id = Some(tid);
    s.backend.push_state(st);
    d.goto(&s.url("/telepresence/cobot1")).await;
    d.click("#drive-forward").await;
    d.wait_for("the drive command", || async {
        s.backend
            .teleops()
            .iter()
            .any(|(r, c)| r == "cobot1" && matches!(c, Teleop::Drive { .. }))
            .then_some(())
    })
    .await;
    d.type_into("#say-text", "Hello, I am calling from home")
        .await;
    d.click("#say button").await;
    d.wait_for("the say command", || async {
        s.backend
            .teleops()
            .iter()
            .any(|(_, c)| {
                *c == Teleop::Say {
                    text: "Hello, I am calling from home".into(),
                }
            })
            .then_some(())
    })
    .await;
    // A click on the map sends the robot there. WebDriver clicks the middle of the map's
    // part in view: x = 25 m, and y from where that is.
    d.click("#map").await;
    // (After the click: clicking scrolls the map into view first.)
    let want_y = d
        .script(
            "const r = document.getElementById('map').getBoundingClientRect();\
             const mid = (Math.max(r.top, 0) + Math.min(r.bottom, window.innerHeight)) / 2;\
             return 20 - (mid - r.top) / r.height * 20;",
        )
        .await
        .as_f64()
        .unwrap();
    let (x, y) = d
        .wait_for("the go-to command", || async {
            s.backend.teleops().iter().find_map(|(_, c)| match c {
                Teleop::GoTo { floor: 7, x, y } => Some((*x, *y)),
                _ => None,
            })
        })
        .await;
    assert!(
        (x - 25.0).abs() < 0.2 && (y - want_y).abs() < 0.2,
        "({x}, {y}) for y {want_y}"
    );
    // What the depth camera sees shows on the map.
    s.backend.push_scan(
        "cobot1",
        &umr_msgs::Scan {
            stamp: now(),
            angle_min: -0.5,
            angle_step: 0.1,
            range_min_m: 0.1,
            range_max_m: 5.0,
            ranges: vec![Some(1.5); 11],
        },
    );
    d.wait_for("the obstacles", || async {
        d.exists("#obstacles circle.obstacle").await.then_some(())
    })
    .await;
    // The camera image loaded (the memory backend's is 2×2).
    let w = d
        .wait_for("the camera image", || async {
            let w = d
                .script("return document.getElementById('camera').naturalWidth")
                .await;
            (w.as_u64() > Some(0)).then_some(w)
        })
        .await;
    assert_eq!(w, 2);
    d.screenshot(&out.join("09-telepresence.png")).await;

    // Bob may watch cobot1 but not drive it.
    d.click("header form.logout button").await;
    log_in(&d, &s, "bob", "bob-pass").await;
    d.goto(&s.url("/telepresence/cobot1")).await;
    assert!(d.text("#tele-refused").await.contains("someone else"));
    assert!(!d.exists("#camera").await);

    // The admin sees every booking and robot.
    d.click("header form.logout button").await;
    log_in(&d, &s, "root", "root-pass").await;
    d.click("nav a[href='/admin']").await;
    assert!(d.appears("#current #booking-1").await);
    d.wait_for("the robots table", || async {
        d.exists("#row-cobot2").await.then_some(())
    })
    .await;
    d.screenshot(&out.join("10-admin.png")).await;
}
