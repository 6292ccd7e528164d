//! `umr user` and `umr kbase legs` end to end: the real binary on a temporary kbase file.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use umr_msgs::kbase::AuthReply;

fn umr(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_umr"))
        .args(args)
        .env_remove("UMR_DATA_DIR")
        .env_remove("UMR_KBASE_DB")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn user_add_passwd_list_remove() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let data = data.to_str().unwrap();
    let db = umr_kbase::db_path(std::path::Path::new(data));

    let o = umr(
        &["user", "add", "ann", "--password-stdin", "--data-dir", data],
        "first pw\n",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = umr(
        &[
            "user",
            "add",
            "boss",
            "--admin",
            "--password-stdin",
            "--data-dir",
            data,
        ],
        "boss pw\r\n",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = umr(
        &["user", "add", "ann", "--password-stdin", "--data-dir", data],
        "x\n",
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("already exists"), "{}", stderr(&o));
    let o = umr(
        &[
            "user",
            "add",
            "no way",
            "--password-stdin",
            "--data-dir",
            data,
        ],
        "x\n",
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("invalid"), "{}", stderr(&o));
    // Without --password-stdin and without a terminal: refused, not read from the pipe.
    let o = umr(&["user", "add", "carol", "--data-dir", data], "pw\n");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--password-stdin"), "{}", stderr(&o));

    {
        let store = umr_kbase::Store::open(&db).unwrap();
        assert!(matches!(
            store.authenticate("ann", "first pw").unwrap(),
            AuthReply::Accepted { admin: false, .. }
        ));
        assert!(matches!(
            store.authenticate("boss", "boss pw").unwrap(),
            AuthReply::Accepted { admin: true, .. }
        ));
    }

    let db_s = db.to_str().unwrap();
    let o = umr(
        &["user", "passwd", "ann", "--password-stdin", "--db", db_s],
        "second pw\n",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = umr(&["user", "remove", "boss", "--db", db_s], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let o = umr(&["user", "remove", "boss", "--db", db_s], "");
    assert!(!o.status.success());

    let o = umr(&["user", "list", "--json", "--data-dir", data], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let users: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(users.as_array().unwrap().len(), 1);
    assert_eq!(users[0]["name"], "ann");
    let store = umr_kbase::Store::open(&db).unwrap();
    assert_eq!(
        store.authenticate("ann", "first pw").unwrap(),
        AuthReply::Refused
    );
    assert!(matches!(
        store.authenticate("ann", "second pw").unwrap(),
        AuthReply::Accepted { .. }
    ));
}

#[test]
fn commands_on_a_missing_or_foreign_file_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none");
    let o = umr(
        &["user", "list", "--data-dir", missing.to_str().unwrap()],
        "",
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no kbase at"), "{}", stderr(&o));
    assert!(!missing.exists(), "a read command created the data dir");

    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "not a database").unwrap();
    let o = umr(&["kbase", "legs", "--db", text.to_str().unwrap()], "");
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("not a SQLite database"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read_to_string(&text).unwrap(), "not a database");
}

#[test]
fn kbase_legs_prints_each_robots_fit() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("kbase.sqlite");
    {
        let mut store = umr_kbase::Store::open(&db).unwrap();
        for i in 1..=10 {
            let d = 5.0 * i as f64;
            store
                .record_leg(&umr_msgs::kbase::NavLeg {
                    robot: "cobot1".into(),
                    booking_id: Some(i),
                    stamp: umr_msgs::SimTime(i as i64),
                    distance_m: d,
                    // 0.5 m/s and 2 s per leg, one leg held up by a crowd.
                    duration_s: 2.0 + d / 0.5 + if i == 7 { 120.0 } else { 0.0 },
                    arrived: true,
                })
                .unwrap();
        }
    }
    let db_s = db.to_str().unwrap();
    let o = umr(&["kbase", "legs", "--db", db_s, "--recent", "3"], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("cobot1: duration = 2.0 s + distance / 0.500 m/s"),
        "{out}"
    );
    assert!(out.contains("1 outliers"), "{out}");
    let o = umr(
        &["kbase", "legs", "--db", db_s, "--json", "--robot", "cobot9"],
        "",
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["fits"][0]["method"], "nominal");
    assert_eq!(v["fits"][0]["speed_mps"], 0.6);
}
