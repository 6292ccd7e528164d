//! Tests of the store: migrations, durability, the booking lifecycle, users, hostile input.

use super::*;
use umr_msgs::kbase::{
    Assignment, AuthReply, BookingChange, BookingFilter, BookingRecord, CreateBooking,
    ListBookings, NavLeg, StateHistory, UpdateBooking,
};
use umr_msgs::{
    BookingStatus, FailureReason, Pose, RobotPlan, RobotState, RobotStatus, TaskSpec, TimeRequest,
};

fn tmp() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kbase.sqlite");
    (dir, path)
}

fn transport(object: &str) -> TaskSpec {
    TaskSpec::Transport {
        from: "7705".into(),
        to: "7005".into(),
        object: object.into(),
    }
}

fn request(user: &str, spec: TaskSpec, schedule: Option<Assignment>) -> CreateBooking {
    CreateBooking {
        user: user.into(),
        spec,
        when: TimeRequest::Asap,
        window_start: SimTime(1_000),
        window_end: SimTime(3_600_000),
        schedule,
        stamp: None,
    }
}

fn assign(robot: &str, start: i64, end: i64) -> Assignment {
    Assignment {
        robot: robot.into(),
        planned_start: SimTime(start),
        planned_end: SimTime(end),
    }
}

fn change(id: u64, stamp: i64, change: BookingChange) -> UpdateBooking {
    UpdateBooking {
        booking_id: id,
        stamp: Some(SimTime(stamp)),
        change,
    }
}

fn statuses(rec: &BookingRecord) -> Vec<BookingStatus> {
    rec.history.iter().map(|h| h.status).collect()
}

fn state(robot: &str, stamp: i64, status: RobotStatus, booking: Option<u64>) -> RobotState {
    RobotState {
        robot: robot.into(),
        stamp: SimTime(stamp),
        floor: 7,
        pose: Pose {
            x: 1.0,
            y: 2.0,
            theta: 0.5,
        },
        battery: 0.8,
        status,
        booking_id: booking,
        step: None,
        progress: Some("Going to 7705".into()),
        path: vec![[1.0, 2.0], [3.0, 4.0]],
    }
}

// ----- migrations and opening -----

#[test]
fn new_file_gets_every_migration_and_reopening_changes_nothing() {
    let (_d, path) = tmp();
    let store = Store::open(&path).unwrap();
    assert_eq!(store.schema_version().unwrap(), migrations::latest());
    let applied = |s: &Store| -> Vec<(u32, i64)> {
        let mut st = s
            .conn()
            .prepare("SELECT version, applied_ms FROM schema_migrations ORDER BY version")
            .unwrap();
        st.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .unwrap()
            .collect::<rusqlite::Result<_>>()
            .unwrap()
    };
    let first = applied(&store);
    assert_eq!(first.len(), MIGRATIONS.len());
    drop(store);
    let store = Store::open(&path).unwrap();
    assert_eq!(applied(&store), first, "reopening re-ran a migration");
    let app_id: i32 = store
        .conn()
        .query_row("PRAGMA application_id", [], |r| r.get(0))
        .unwrap();
    assert_eq!(app_id, APPLICATION_ID);
}

#[test]
fn upgrade_from_version_one_keeps_the_data() {
    let (_d, path) = tmp();
    {
        let mut old = Store::open_at_version(&path, StoreOptions::default(), 1).unwrap();
        assert_eq!(old.schema_version().unwrap(), 1);
        old.add_user("ann", "pw-ann", false, false).unwrap();
        old.create_booking(
            &request("ann", transport("water"), Some(assign("cobot1", 10, 20))),
            SimTime(5),
        )
        .unwrap();
        // Version 1 has no leg table yet.
        assert!(old.leg_count("cobot1").is_err());
    }
    let mut store = Store::open(&path).unwrap();
    assert_eq!(store.schema_version().unwrap(), migrations::latest());
    let b = store.booking(1).unwrap();
    assert_eq!(b.user, "ann");
    assert_eq!(b.status, BookingStatus::Scheduled);
    assert!(matches!(
        store.authenticate("ann", "pw-ann").unwrap(),
        AuthReply::Accepted { .. }
    ));
    store
        .record_leg(&NavLeg {
            robot: "cobot1".into(),
            booking_id: Some(1),
            stamp: SimTime(30),
            distance_m: 12.0,
            duration_s: 20.0,
            arrived: true,
        })
        .unwrap();
    assert_eq!(store.leg_count("cobot1").unwrap(), 1);
}

#[test]
fn wal_and_full_sync_are_on() {
    let (_d, path) = tmp();
    let store = Store::open(&path).unwrap();
    let mode: String = store
        .conn()
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
    let sync: i64 = store
        .conn()
        .query_row("PRAGMA synchronous", [], |r| r.get(0))
        .unwrap();
    assert_eq!(sync, 2, "synchronous must be FULL (2)");
}

#[test]
fn a_file_that_is_not_sqlite_is_refused_untouched() {
    let (_d, path) = tmp();
    let bytes = b"booking list, 1 per line\n42 ann 7705\n".repeat(50);
    std::fs::write(&path, &bytes).unwrap();
    let err = Store::open(&path).err().expect("opened a text file");
    assert!(matches!(err, StoreError::NotADatabase { .. }), "{err}");
    assert!(err.to_string().contains("kbase.sqlite"), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
}

#[test]
fn another_programs_database_is_refused_untouched() {
    let (_d, path) = tmp();
    {
        let c = Connection::open(&path).unwrap();
        c.execute_batch(
            "CREATE TABLE accounts (id INTEGER, owner TEXT); INSERT INTO accounts VALUES (1, 'x');",
        )
        .unwrap();
    }
    let before = std::fs::read(&path).unwrap();
    let err = Store::open(&path).err().expect("opened a foreign db");
    assert!(matches!(err, StoreError::Foreign { .. }), "{err}");
    assert!(err.to_string().contains("accounts"), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    let c = Connection::open(&path).unwrap();
    let n: i64 = c
        .query_row("SELECT COUNT(*) FROM accounts", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 1);
}

#[test]
fn a_newer_schema_is_refused_not_downgraded() {
    let (_d, path) = tmp();
    {
        let store = Store::open(&path).unwrap();
        store
            .conn()
            .execute(
                "INSERT INTO schema_migrations VALUES (99, 'from the future', 0)",
                [],
            )
            .unwrap();
    }
    let err = Store::open(&path).err().expect("opened a newer schema");
    match err {
        StoreError::TooNew {
            found, supported, ..
        } => {
            assert_eq!(found, 99);
            assert_eq!(supported, migrations::latest());
        }
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn a_damaged_file_is_reported_not_papered_over() {
    let (_d, path) = tmp();
    {
        let mut store = Store::open(&path).unwrap();
        for i in 0..200 {
            store
                .create_booking(
                    &request(
                        "ann",
                        transport(&format!("box {i} {}", "x".repeat(200))),
                        None,
                    ),
                    SimTime(i),
                )
                .unwrap();
        }
    }
    // Closing the last connection checkpointed the WAL into the file; now scribble over the
    // middle pages (the header and schema page stay intact).
    let mut bytes = std::fs::read(&path).unwrap();
    assert!(bytes.len() > 8 * 4096, "file too small: {}", bytes.len());
    for b in &mut bytes[3 * 4096..6 * 4096] {
        *b = 0xA5;
    }
    std::fs::write(&path, &bytes).unwrap();
    let err = Store::open(&path).err().expect("opened a damaged file");
    assert!(
        matches!(err, StoreError::Corrupt { .. }),
        "expected Corrupt, got {err}"
    );
    assert_eq!(
        std::fs::read(&path).unwrap(),
        bytes,
        "the damaged file was changed"
    );
}

// ----- durability -----

#[test]
fn everything_is_there_after_dropping_the_connection() {
    let (_d, path) = tmp();
    {
        let mut store = Store::open(&path).unwrap();
        store.add_user("ann", "secret", true, false).unwrap();
        let b = store
            .create_booking(
                &request("ann", transport("water"), Some(assign("cobot1", 100, 200))),
                SimTime(50),
            )
            .unwrap();
        store
            .update_booking(
                &change(
                    b.id,
                    110,
                    BookingChange::Executing {
                        actual_start: SimTime(110),
                    },
                ),
                SimTime(110),
            )
            .unwrap();
        store
            .set_plan(&RobotPlan {
                robot: "cobot1".into(),
                stamp: SimTime(50),
                tasks: vec![],
                charges: vec![],
            })
            .unwrap();
        // Leaked, not closed: no orderly shutdown of the connection at all.
        std::mem::forget(store);
    }
    let store = Store::open(&path).unwrap();
    let rec = store.booking_record(1).unwrap();
    assert_eq!(rec.booking.status, BookingStatus::Executing);
    assert_eq!(
        statuses(&rec),
        [
            BookingStatus::Requested,
            BookingStatus::Scheduled,
            BookingStatus::Executing
        ]
    );
    assert!(store.plan("cobot1").unwrap().is_some());
    assert_eq!(store.users().unwrap().len(), 1);
}

const CRASH_ENV: &str = "UMR_KBASE_CRASH_CHILD_DB";

/// Run only as the child of `a_commit_survives_the_process_being_killed`: writes, prints the
/// booking id, and dies without any cleanup.
#[test]
#[ignore = "helper: run by a_commit_survives_the_process_being_killed"]
fn crash_child() {
    let Ok(path) = std::env::var(CRASH_ENV) else {
        return;
    };
    let mut store = Store::open(&path).unwrap();
    let b = store
        .create_booking(
            &request("ann", transport("water"), Some(assign("cobot2", 100, 200))),
            SimTime(1),
        )
        .unwrap();
    println!("BOOKED {}", b.id);
    use std::io::Write;
    std::io::stdout().flush().unwrap();
    std::process::abort();
}

#[test]
fn a_commit_survives_the_process_being_killed() {
    let (_d, path) = tmp();
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "store::tests::crash_child",
            "--ignored",
            "--nocapture",
        ])
        .env(CRASH_ENV, &path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "child did not die: {stdout}");
    let id: u64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("BOOKED "))
        .unwrap_or_else(|| {
            panic!(
                "child never confirmed a booking: {stdout} {}",
                String::from_utf8_lossy(&out.stderr)
            )
        })
        .trim()
        .parse()
        .unwrap();
    // The WAL was never checkpointed by an orderly close; the commit must still be there.
    assert!(path.with_extension("sqlite-wal").exists());
    let store = Store::open(&path).unwrap();
    let b = store.booking(id).unwrap();
    assert_eq!(b.status, BookingStatus::Scheduled);
    assert_eq!(b.robot.as_deref(), Some("cobot2"));
}

// ----- bookings -----

#[test]
fn booking_lifecycle_keeps_every_change_in_history() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    let b = store
        .create_booking(
            &request("ann", transport("water"), Some(assign("cobot1", 100, 200))),
            SimTime(50),
        )
        .unwrap();
    assert_eq!(b.status, BookingStatus::Scheduled);
    assert_eq!(b.planned_start, Some(SimTime(100)));
    assert_eq!(b.created, SimTime(50));
    let id = b.id;
    // Rescheduled onto another robot: a new history row.
    store
        .update_booking(
            &change(
                id,
                60,
                BookingChange::Scheduled {
                    assignment: assign("cobot2", 150, 250),
                },
            ),
            SimTime(60),
        )
        .unwrap();
    // The same schedule again (a replan that changed nothing): no new row.
    store
        .update_booking(
            &change(
                id,
                70,
                BookingChange::Scheduled {
                    assignment: assign("cobot2", 150, 250),
                },
            ),
            SimTime(70),
        )
        .unwrap();
    store
        .update_booking(
            &change(
                id,
                151,
                BookingChange::Executing {
                    actual_start: SimTime(151),
                },
            ),
            SimTime(151),
        )
        .unwrap();
    let done = store
        .update_booking(
            &change(
                id,
                260,
                BookingChange::Completed {
                    actual_end: SimTime(260),
                    distance_m: 42.5,
                },
            ),
            SimTime(999),
        )
        .unwrap();
    assert_eq!(done.status, BookingStatus::Completed);
    assert_eq!(done.robot.as_deref(), Some("cobot2"));
    assert_eq!(done.actual_start, Some(SimTime(151)));
    assert_eq!(done.actual_end, Some(SimTime(260)));
    assert_eq!(done.distance_m, Some(42.5));
    assert_eq!(
        done.updated,
        SimTime(260),
        "update stamp is the change's stamp"
    );
    let rec = store.booking_record(id).unwrap();
    use BookingStatus::*;
    assert_eq!(
        statuses(&rec),
        [Requested, Scheduled, Scheduled, Executing, Completed]
    );
    assert_eq!(rec.history[1].robot.as_deref(), Some("cobot1"));
    assert_eq!(rec.history[2].robot.as_deref(), Some("cobot2"));
    assert_eq!(rec.history[2].planned_start, Some(SimTime(150)));
    // Retrying the completion is harmless; anything else is refused.
    store
        .update_booking(
            &change(
                id,
                270,
                BookingChange::Completed {
                    actual_end: SimTime(260),
                    distance_m: 42.5,
                },
            ),
            SimTime(270),
        )
        .unwrap();
    assert_eq!(store.booking_record(id).unwrap().history.len(), 5);
    let err = store
        .update_booking(
            &change(
                id,
                280,
                BookingChange::Cancelled {
                    detail: "too late".into(),
                    actual_end: None,
                    distance_m: None,
                },
            ),
            SimTime(280),
        )
        .unwrap_err();
    assert!(
        matches!(
            err,
            StoreError::InvalidTransition {
                from: Completed,
                to: Cancelled,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(store.booking(id).unwrap().status, Completed);
}

#[test]
fn failures_and_cancels_record_their_reason() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    let a = store
        .create_booking(
            &request("ann", transport("mail"), Some(assign("cobot1", 10, 20))),
            SimTime(1),
        )
        .unwrap();
    store
        .update_booking(
            &change(
                a.id,
                10,
                BookingChange::Executing {
                    actual_start: SimTime(10),
                },
            ),
            SimTime(10),
        )
        .unwrap();
    let failed = store
        .update_booking(
            &change(
                a.id,
                15,
                BookingChange::Failed {
                    reason: FailureReason::BlockedPath,
                    detail: "corridor 7A blocked".into(),
                    actual_end: None,
                    distance_m: Some(3.0),
                },
            ),
            SimTime(15),
        )
        .unwrap();
    assert_eq!(failed.failure_reason, Some(FailureReason::BlockedPath));
    assert_eq!(
        failed.failure_detail.as_deref(),
        Some("corridor 7A blocked")
    );
    assert_eq!(
        failed.actual_end,
        Some(SimTime(15)),
        "executing → ended now"
    );
    assert_eq!(failed.distance_m, Some(3.0));
    let rec = store.booking_record(a.id).unwrap();
    assert_eq!(
        rec.history.last().unwrap().reason,
        Some(FailureReason::BlockedPath)
    );

    // Cancelled while queued: never started, so no actual end.
    let b = store
        .create_booking(
            &request("bob", transport("mail"), Some(assign("cobot1", 30, 40))),
            SimTime(2),
        )
        .unwrap();
    let c = store
        .update_booking(
            &change(
                b.id,
                5,
                BookingChange::Cancelled {
                    detail: "by bob".into(),
                    actual_end: None,
                    distance_m: None,
                },
            ),
            SimTime(5),
        )
        .unwrap();
    assert_eq!(c.status, BookingStatus::Cancelled);
    assert_eq!(c.failure_reason, Some(FailureReason::CancelledByUser));
    assert_eq!(c.actual_end, None);

    // A booking that does not exist.
    let err = store
        .update_booking(
            &change(
                999,
                5,
                BookingChange::Executing {
                    actual_start: SimTime(5),
                },
            ),
            SimTime(5),
        )
        .unwrap_err();
    assert!(matches!(err, StoreError::NotFound { .. }), "{err}");
    let err = store.booking(u64::MAX).unwrap_err();
    assert!(matches!(err, StoreError::NotFound { .. }), "{err}");
}

#[test]
fn lists_filter_by_user_and_split_current_from_past() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    let mut ids = vec![];
    for (i, user) in ["ann", "bob", "ann", "ann"].iter().enumerate() {
        let start = 1000 - 100 * i as i64; // later bookings start earlier
        let b = store
            .create_booking(
                &request(
                    user,
                    transport("x"),
                    Some(assign("cobot1", start, start + 50)),
                ),
                SimTime(i as i64),
            )
            .unwrap();
        ids.push(b.id);
    }
    store
        .update_booking(
            &change(
                ids[2],
                10,
                BookingChange::Cancelled {
                    detail: String::new(),
                    actual_end: None,
                    distance_m: None,
                },
            ),
            SimTime(10),
        )
        .unwrap();
    let list = |user: Option<&str>, filter| -> Vec<u64> {
        store
            .list_bookings(&ListBookings {
                user: user.map(String::from),
                filter,
                limit: None,
            })
            .unwrap()
            .iter()
            .map(|b| b.id)
            .collect()
    };
    assert_eq!(list(None, BookingFilter::All), [4, 3, 2, 1]);
    // Current: soonest planned start first.
    assert_eq!(list(Some("ann"), BookingFilter::Current), [4, 1]);
    assert_eq!(list(Some("ann"), BookingFilter::Past), [3]);
    assert_eq!(list(Some("bob"), BookingFilter::All), [2]);
    assert!(list(Some("nobody"), BookingFilter::All).is_empty());
    let limited = store
        .list_bookings(&ListBookings {
            user: None,
            filter: BookingFilter::All,
            limit: Some(2),
        })
        .unwrap();
    assert_eq!(limited.len(), 2);
}

#[test]
fn hostile_strings_are_stored_and_returned_verbatim() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    let hostile = [
        "'); DROP TABLE bookings; --",
        "\" OR 1=1 --",
        "<script>alert('x')</script>",
        "Robert'); DELETE FROM users WHERE ('1'='1",
        "ünïcödé ✓ 🤖 \u{202e}rtl",
        "line one\nline two",
        "%_*?\\",
    ];
    let mut ids = vec![];
    for h in hostile {
        let spec = TaskSpec::DeliverMessage {
            room: h.replace('\n', " "),
            message: h.into(),
        };
        let b = store
            .create_booking(&request("ann", spec.clone(), None), SimTime(1))
            .unwrap();
        assert_eq!(b.spec, spec);
        store
            .update_booking(
                &change(
                    b.id,
                    2,
                    BookingChange::Failed {
                        reason: FailureReason::NoResponse,
                        detail: h.into(),
                        actual_end: None,
                        distance_m: None,
                    },
                ),
                SimTime(2),
            )
            .unwrap();
        ids.push((b.id, spec, h));
    }
    drop(store);
    let store = Store::open(&path).unwrap();
    for (id, spec, h) in ids {
        let rec = store.booking_record(id).unwrap();
        assert_eq!(rec.booking.spec, spec);
        assert_eq!(rec.booking.failure_detail.as_deref(), Some(h));
        assert_eq!(rec.history.last().unwrap().detail.as_deref(), Some(h));
    }
    // The searchable column holds the exact text too.
    let room: String = store
        .conn()
        .query_row(
            "SELECT start_location FROM bookings WHERE id = 1",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(room, hostile[0]);
    // A hostile user filter matches nothing rather than everything.
    let got = store
        .list_bookings(&ListBookings {
            user: Some("x' OR '1'='1".into()),
            filter: BookingFilter::All,
            limit: None,
        })
        .unwrap();
    assert!(got.is_empty());
    assert_eq!(
        store.list_bookings(&ListBookings::default()).unwrap().len(),
        7
    );
}

// ----- users -----

#[test]
fn users_are_added_verified_changed_and_removed() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    store
        .add_user("ann", "correct horse", false, false)
        .unwrap();
    store
        .add_user("root", "battery staple", true, true)
        .unwrap();
    assert!(matches!(
        store.add_user("ann", "again", false, false),
        Err(StoreError::UserExists(_))
    ));
    assert!(matches!(
        store.add_user("a b", "pw", false, false),
        Err(StoreError::Invalid { .. })
    ));
    assert!(matches!(
        store.add_user("x", "", false, false),
        Err(StoreError::Invalid { .. })
    ));
    assert_eq!(
        store.authenticate("ann", "correct horse").unwrap(),
        AuthReply::Accepted {
            name: "ann".into(),
            admin: false
        }
    );
    assert_eq!(
        store.authenticate("root", "battery staple").unwrap(),
        AuthReply::Accepted {
            name: "root".into(),
            admin: true
        }
    );
    assert_eq!(
        store.authenticate("ann", "correct horsE").unwrap(),
        AuthReply::Refused
    );
    assert_eq!(
        store.authenticate("nobody", "correct horse").unwrap(),
        AuthReply::Refused
    );
    assert_eq!(
        store.authenticate("' OR 1=1 --", "x").unwrap(),
        AuthReply::Refused
    );
    // Stored as an argon2id PHC string, never the password.
    let hash: String = store
        .conn()
        .query_row(
            "SELECT password_hash FROM users WHERE name = 'ann'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert!(hash.starts_with("$argon2id$"), "{hash}");
    assert!(!hash.contains("correct horse"));

    store.set_password("ann", "new one").unwrap();
    assert_eq!(
        store.authenticate("ann", "correct horse").unwrap(),
        AuthReply::Refused
    );
    assert!(matches!(
        store.authenticate("ann", "new one").unwrap(),
        AuthReply::Accepted { .. }
    ));
    assert!(matches!(
        store.set_password("nobody", "x"),
        Err(StoreError::NotFound { .. })
    ));

    let users = store.users().unwrap();
    assert_eq!(
        users
            .iter()
            .map(|u| (u.name.as_str(), u.admin, u.demo))
            .collect::<Vec<_>>(),
        [("ann", false, false), ("root", true, true)]
    );
    store.remove_user("ann").unwrap();
    assert_eq!(
        store.authenticate("ann", "new one").unwrap(),
        AuthReply::Refused
    );
    assert!(matches!(
        store.remove_user("ann"),
        Err(StoreError::NotFound { .. })
    ));
}

#[test]
fn first_launch_accounts_are_made_once() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    let demo = vec!["alice".to_string(), "bob".to_string()];
    let made = store.ensure_accounts(&demo, Some("admin")).unwrap();
    assert_eq!(made.len(), 3);
    let admin_pw = made[2].generated_password.clone().unwrap();
    assert!(made[0].generated_password.is_none());
    assert_eq!(
        store.authenticate("alice", "alice").unwrap(),
        AuthReply::Accepted {
            name: "alice".into(),
            admin: false
        }
    );
    assert_eq!(
        store.authenticate("admin", &admin_pw).unwrap(),
        AuthReply::Accepted {
            name: "admin".into(),
            admin: true
        }
    );
    assert!(store.users().unwrap()[1].demo, "alice is a demo account");
    // Second launch: nothing new, passwords unchanged.
    store.set_password("alice", "changed").unwrap();
    assert!(store
        .ensure_accounts(&demo, Some("admin"))
        .unwrap()
        .is_empty());
    assert!(matches!(
        store.authenticate("alice", "changed").unwrap(),
        AuthReply::Accepted { .. }
    ));
}

// ----- schedule, states, legs -----

#[test]
fn plans_are_replaced_per_robot() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    let plan = |robot: &str, stamp: i64, n: u64| RobotPlan {
        robot: robot.into(),
        stamp: SimTime(stamp),
        tasks: (0..n)
            .map(|i| umr_msgs::PlannedTask {
                booking_id: i,
                user: "alice".into(),
                spec: umr_msgs::TaskSpec::GoToRoom {
                    room: "7705".into(),
                },
                start: SimTime(i as i64 * 10),
                end: SimTime(i as i64 * 10 + 5),
                start_location: "7705".into(),
                end_location: "7005".into(),
            })
            .collect(),
        charges: vec![],
    };
    store.set_plan(&plan("cobot1", 1, 2)).unwrap();
    store.set_plan(&plan("cobot2", 1, 1)).unwrap();
    store.set_plan(&plan("cobot1", 2, 3)).unwrap();
    assert_eq!(store.plan("cobot1").unwrap(), Some(plan("cobot1", 2, 3)));
    assert_eq!(store.plan("cobot9").unwrap(), None);
    let all = store.plans().unwrap();
    assert_eq!(all.len(), 2);
    assert_eq!(all[1], plan("cobot2", 1, 1));
    assert!(store.set_plan(&plan("bad/robot", 1, 0)).is_err());
}

#[test]
fn robot_states_are_sampled_and_changes_always_kept() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    let mut stored = vec![];
    // 10 Hz for 3 s: the first, then one per second.
    for i in 0..30 {
        let t = i * 100;
        if store
            .record_state(&state("cobot1", t, RobotStatus::Idle, None))
            .unwrap()
        {
            stored.push(t);
        }
    }
    assert_eq!(stored, [0, 1000, 2000]);
    // A status change is kept at once.
    assert!(store
        .record_state(&state("cobot1", 2950, RobotStatus::Executing, Some(4)))
        .unwrap());
    // Another robot samples on its own.
    assert!(store
        .record_state(&state("cobot2", 2950, RobotStatus::Idle, None))
        .unwrap());
    let hist = store
        .state_history(&StateHistory {
            robot: "cobot1".into(),
            since: Some(SimTime(1000)),
            until: None,
            limit: None,
        })
        .unwrap();
    assert_eq!(
        hist.iter().map(|s| s.stamp.0).collect::<Vec<_>>(),
        [1000, 2000, 2950]
    );
    assert_eq!(
        hist[2],
        state("cobot1", 2950, RobotStatus::Executing, Some(4))
    );
    // Sampling resumes correctly after a restart (it reads the newest stored state).
    drop(store);
    let mut store = Store::open(&path).unwrap();
    assert!(!store
        .record_state(&state("cobot1", 3000, RobotStatus::Executing, Some(4)))
        .unwrap());
    assert!(store
        .record_state(&state("cobot1", 3950, RobotStatus::Executing, Some(4)))
        .unwrap());
}

#[test]
fn robot_states_respect_the_retention_limits() {
    let (_d, path) = tmp();
    let options = StoreOptions {
        state_sample_ms: 1_000,
        state_retention_ms: 10_000,
        state_max_rows_per_robot: 5,
    };
    let mut store = Store::open_with(&path, options).unwrap();
    for i in 0..30 {
        store
            .record_state(&state("cobot1", i * 1000, RobotStatus::Idle, None))
            .unwrap();
    }
    let removed = store.prune_states().unwrap();
    assert_eq!(removed, 25);
    let hist = store
        .state_history(&StateHistory {
            robot: "cobot1".into(),
            since: None,
            until: None,
            limit: None,
        })
        .unwrap();
    assert_eq!(
        hist.iter().map(|s| s.stamp.0).collect::<Vec<_>>(),
        [25_000, 26_000, 27_000, 28_000, 29_000]
    );
}

#[test]
fn legs_are_recorded_and_listed_newest_first() {
    let (_d, path) = tmp();
    let mut store = Store::open(&path).unwrap();
    for i in 0..5 {
        store
            .record_leg(&NavLeg {
                robot: if i % 2 == 0 { "cobot1" } else { "cobot2" }.into(),
                booking_id: Some(i),
                stamp: SimTime(i as i64),
                distance_m: 10.0 + i as f64,
                duration_s: 20.0,
                arrived: i != 4,
            })
            .unwrap();
    }
    let legs = store.legs(Some("cobot1"), None).unwrap();
    assert_eq!(
        legs.iter()
            .map(|l| l.booking_id.unwrap())
            .collect::<Vec<_>>(),
        [4, 2, 0]
    );
    assert!(!legs[0].arrived);
    assert_eq!(
        store.leg_counts().unwrap(),
        [("cobot1".to_string(), 3), ("cobot2".to_string(), 2)]
    );
    let bad = NavLeg {
        robot: "cobot1".into(),
        booking_id: None,
        stamp: SimTime(0),
        distance_m: f64::NAN,
        duration_s: 1.0,
        arrived: true,
    };
    assert!(matches!(
        store.record_leg(&bad),
        Err(StoreError::Invalid { .. })
    ));
}

#[test]
fn two_handles_on_one_file_see_each_others_commits() {
    // The agent and a `umr user` command open the same file at once.
    let (_d, path) = tmp();
    let mut agent = Store::open(&path).unwrap();
    let mut cli = Store::open(&path).unwrap();
    let mut ids = vec![];
    for i in 0..10 {
        let store = if i % 2 == 0 { &mut agent } else { &mut cli };
        ids.push(
            store
                .create_booking(&request("ann", transport("x"), None), SimTime(i))
                .unwrap()
                .id,
        );
    }
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 10, "ids collided");
    cli.add_user("bob", "pw", false, false).unwrap();
    assert!(matches!(
        agent.authenticate("bob", "pw").unwrap(),
        AuthReply::Accepted { .. }
    ));
    assert_eq!(
        agent.list_bookings(&ListBookings::default()).unwrap().len(),
        10
    );
}
