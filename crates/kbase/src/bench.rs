//! `umr kbase bench`: what the store's durability costs, measured on a scratch file.
//!
//! Every write commits with `synchronous=FULL` (an fsync per commit), so the write figures are
//! the disk's fsync latency more than SQLite's; they are what a booking confirmation waits for.

use std::path::Path;
use std::time::{Duration, Instant};

use umr_msgs::kbase::{
    Assignment, BookingChange, BookingFilter, CreateBooking, ListBookings, NavLeg, UpdateBooking,
};
use umr_msgs::{Pose, RobotState, RobotStatus, SimTime, TaskSpec, TimeRequest};

use crate::store::{Result, Store, StoreOptions, FIT_WINDOW_LEGS};

/// Latency figures of one operation.
#[derive(Debug, Clone)]
pub struct Timing {
    pub what: &'static str,
    pub count: usize,
    pub p50: Duration,
    pub p95: Duration,
    pub max: Duration,
}

impl Timing {
    fn of(what: &'static str, mut samples: Vec<Duration>) -> Timing {
        samples.sort();
        let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
        Timing {
            what,
            count: samples.len(),
            p50: at(0.5),
            p95: at(0.95),
            max: *samples.last().unwrap_or(&Duration::ZERO),
        }
    }
}

fn timed<T>(samples: &mut Vec<Duration>, f: impl FnOnce() -> Result<T>) -> Result<T> {
    let t = Instant::now();
    let v = f()?;
    samples.push(t.elapsed());
    Ok(v)
}

/// Runs every measurement with `n` bookings on a new kbase file in `dir`.
pub fn run(dir: &Path, n: usize) -> Result<Vec<Timing>> {
    let n = n.max(1);
    let path = dir.join("bench-kbase.sqlite");
    for ext in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{ext}", path.display()));
    }
    let mut store = Store::open_with(&path, StoreOptions::default())?;
    let mut results = vec![];

    let mut create = vec![];
    let mut ids = vec![];
    for i in 0..n {
        let t0 = i as i64 * 60_000;
        let req = CreateBooking {
            user: format!("user{}", i % 20),
            spec: TaskSpec::Transport {
                from: "7705".into(),
                to: "7005".into(),
                object: "a bottle of water".into(),
            },
            when: TimeRequest::Asap,
            window_start: SimTime(t0),
            window_end: SimTime(t0 + 3_600_000),
            schedule: Some(Assignment {
                robot: format!("cobot{}", i % 3),
                planned_start: SimTime(t0 + 60_000),
                planned_end: SimTime(t0 + 600_000),
            }),
            stamp: Some(SimTime(t0)),
        };
        ids.push(timed(&mut create, || store.create_booking(&req, SimTime(t0)))?.id);
    }
    results.push(Timing::of("create booking (durable)", create));

    let mut update = vec![];
    for (i, id) in ids.iter().enumerate() {
        let req = UpdateBooking {
            booking_id: *id,
            stamp: None,
            change: BookingChange::Executing {
                actual_start: SimTime(i as i64 * 60_000 + 60_000),
            },
        };
        timed(&mut update, || store.update_booking(&req, SimTime(0)))?;
    }
    results.push(Timing::of("update booking status (durable)", update));

    let mut get = vec![];
    for id in &ids {
        timed(&mut get, || store.booking_record(*id))?;
    }
    results.push(Timing::of("get booking with history", get));

    let mut list = vec![];
    for i in 0..50 {
        let q = ListBookings {
            user: Some(format!("user{}", i % 20)),
            filter: BookingFilter::Current,
            limit: None,
        };
        timed(&mut list, || store.list_bookings(&q))?;
    }
    results.push(Timing::of("list one user's current bookings", list));

    let mut states = vec![];
    for i in 0..(n * 10) {
        let s = RobotState {
            robot: "cobot1".into(),
            stamp: SimTime(i as i64 * 100),
            floor: 7,
            pose: Pose {
                x: i as f64 * 0.01,
                y: 0.0,
                theta: 0.0,
            },
            battery: 0.9,
            status: RobotStatus::Executing,
            booking_id: Some(1),
            step: None,
            progress: None,
            path: vec![],
        };
        timed(&mut states, || store.record_state(&s))?;
    }
    results.push(Timing::of(
        "record robot state at 10 Hz (1 in 10 stored)",
        states,
    ));

    for i in 0..FIT_WINDOW_LEGS {
        let d = 5.0 + (i % 90) as f64;
        store.record_leg(&NavLeg {
            robot: "cobot1".into(),
            booking_id: None,
            stamp: SimTime(i64::from(i)),
            distance_m: d,
            duration_s: 3.0 + d / 0.6 + if i % 7 == 0 { 90.0 } else { 0.0 },
            arrived: true,
        })?;
    }
    let core = crate::KbaseCore::new(store, crate::DEFAULT_NOMINAL_SPEED_MPS);
    let mut fit = vec![];
    for _ in 0..5 {
        timed(&mut fit, || {
            core.fits(&Default::default())
                .map_err(|e| crate::StoreError::Invalid {
                    what: "fit",
                    detail: e.to_string(),
                })
        })?;
    }
    results.push(Timing::of("fit travel time over 1000 legs", fit));

    let mut store = Store::open(&path)?;
    store.add_user("bench", "a password", false, false)?;
    let mut auth = vec![];
    for _ in 0..10 {
        timed(&mut auth, || store.authenticate("bench", "a password"))?;
    }
    results.push(Timing::of("authenticate (argon2id verify)", auth));
    drop(store);
    for ext in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{ext}", path.display()));
    }
    Ok(results)
}
