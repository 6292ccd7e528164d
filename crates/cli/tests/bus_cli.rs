//! `umr bus ...` end to end: a real router process, real client processes.

use std::future::IntoFuture;
use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use umr_bus::{open, Config};

fn umr() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_umr"));
    c.env("RUST_LOG", "warn").env_remove("UMR_BUS");
    c
}

/// A child process killed when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_router() -> (Proc, String) {
    let mut child = umr()
        .args(["bus", "router", "--listen", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the router");
    let stdout = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("router said {line:?}"))
        .to_string();
    (Proc(child), addr)
}

/// Waits for a child to exit (at most 60 s), returning its output.
fn finish(mut p: Proc) -> Output {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(status) = p.0.try_wait().unwrap() {
            let mut stdout = Vec::new();
            let mut stderr = Vec::new();
            if let Some(mut o) = p.0.stdout.take() {
                o.read_to_end(&mut stdout).unwrap();
            }
            if let Some(mut e) = p.0.stderr.take() {
                e.read_to_end(&mut stderr).unwrap();
            }
            return Output {
                status,
                stdout,
                stderr,
            };
        }
        assert!(Instant::now() < deadline, "child did not finish in time");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn spawn(args: &[&str]) -> Proc {
    Proc(
        umr()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn umr"),
    )
}

fn run(args: &[&str]) -> Output {
    finish(spawn(args))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn echo_prints_what_pub_publishes_and_list_shows_it() {
    let (_router, addr) = start_router();
    let echo = spawn(&[
        "bus",
        "echo",
        "test/echo/*",
        "--jsonl",
        "--count",
        "2",
        "--connect",
        &addr,
    ]);
    let out = run(&[
        "bus",
        "pub",
        "test/echo/a",
        r#"{"n": 1}"#,
        "--count",
        "2",
        "--rate",
        "20",
        "--wait-subscribers",
        "1",
        "--connect",
        &addr,
    ]);
    assert!(out.status.success(), "pub failed: {}", text(&out.stderr));
    let echoed = finish(echo);
    assert!(echoed.status.success(), "{}", text(&echoed.stderr));
    let lines: Vec<serde_json::Value> = text(&echoed.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    assert_eq!(lines.len(), 2);
    for l in &lines {
        assert_eq!(l["key"], "test/echo/a");
        assert_eq!(l["kind"], "put");
        assert_eq!(l["payload"]["n"], 1);
        assert!(l["timestamp_ns"].as_u64().unwrap() > 0);
        assert!(l["time"].as_str().unwrap().ends_with('Z'));
    }

    let list = run(&["bus", "list", "--connect", &addr]);
    assert!(list.status.success());
    let listing = text(&list.stdout);
    let row = listing
        .lines()
        .find(|l| l.starts_with("test/echo/a"))
        .unwrap_or_else(|| panic!("key not listed:\n{listing}"));
    assert!(row.contains("umr bus pub"), "{row}");

    let json = run(&["bus", "list", "--json", "--connect", &addr]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let entry = v
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["key"] == "test/echo/a")
        .unwrap();
    assert!(entry["messages"].as_u64().unwrap() >= 2);
}

#[test]
fn get_prints_every_reply_and_alive_lists_tokens() {
    let (_router, addr) = start_router();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let session = rt
        .block_on(open(Config::connect(&addr).name("test")))
        .unwrap();
    let _guard = rt.enter();
    let queryable = rt
        .block_on(session.declare_queryable("test/q/**").into_future())
        .unwrap();
    let _token = rt
        .block_on(
            session
                .liveliness()
                .declare_token("umr/alive/test/one")
                .into_future(),
        )
        .unwrap();
    rt.spawn(async move {
        while let Ok(q) = queryable.recv_async().await {
            let asked = String::from_utf8_lossy(q.payload().map(|p| p.as_ref()).unwrap_or(b"null"))
                .into_owned();
            let _ = q
                .reply("test/q/a", format!(r#"{{"asked": {asked}}}"#))
                .await;
            let _ = q.reply_err(r#""and an error""#).await;
        }
    });
    // The queryable may not be declared yet: ask until it answers.
    let deadline = Instant::now() + Duration::from_secs(30);
    let out = loop {
        let out = run(&[
            "bus",
            "get",
            "test/q/**",
            r#"{"x": 1}"#,
            "--timeout-s",
            "2",
            "--connect",
            &addr,
        ]);
        if out.status.success() || Instant::now() > deadline {
            break out;
        }
    };
    let printed = text(&out.stdout);
    assert!(out.status.success(), "{printed}{}", text(&out.stderr));
    assert!(printed.contains("test/q/a: {"), "{printed}");
    assert!(printed.contains("\"x\": 1"), "{printed}");
    assert!(printed.contains("error: \"and an error\""), "{printed}");

    let none = run(&[
        "bus",
        "get",
        "nobody/home",
        "--timeout-s",
        "0.5",
        "--connect",
        &addr,
    ]);
    assert!(!none.status.success());
    assert!(text(&none.stderr).contains("no replies"));

    let alive = run(&["bus", "alive", "--connect", &addr]);
    assert!(
        text(&alive.stdout)
            .lines()
            .any(|l| l == "umr/alive/test/one"),
        "{}",
        text(&alive.stdout)
    );
}

#[test]
fn record_then_replay_puts_the_same_messages_back() {
    let (_router, addr) = start_router();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("rec.mcap");
    let file_s = file.to_str().unwrap();
    let recorder = spawn(&[
        "bus",
        "record",
        "-o",
        file_s,
        "test/rec/**",
        "--count",
        "3",
        "--connect",
        &addr,
    ]);
    for (key, i) in [("test/rec/a", 1), ("test/rec/b", 2), ("test/rec/a", 3)] {
        let out = run(&[
            "bus",
            "pub",
            key,
            &format!(r#"{{"i": {i}}}"#),
            "--block",
            "--wait-subscribers",
            "1",
            "--connect",
            &addr,
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    let rec = finish(recorder);
    assert!(rec.status.success(), "{}", text(&rec.stderr));

    // A valid MCAP file with JSON channels.
    let bytes = std::fs::read(&file).unwrap();
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    assert_eq!(messages.len(), 3);
    for m in &messages {
        assert_eq!(m.channel.message_encoding, "json");
        let schema = m.channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "jsonschema");
    }
    let topics: Vec<&str> = messages.iter().map(|m| m.channel.topic.as_str()).collect();
    assert_eq!(topics, ["test/rec/a", "test/rec/b", "test/rec/a"]);

    let echo = spawn(&[
        "bus",
        "echo",
        "test/rec/**",
        "--jsonl",
        "--count",
        "3",
        "--connect",
        &addr,
    ]);
    let out = run(&[
        "bus",
        "replay",
        file_s,
        "--speed",
        "4",
        "--wait-subscribers",
        "1",
        "--connect",
        &addr,
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let echoed = finish(echo);
    let got: Vec<(String, i64)> = text(&echoed.stdout)
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (
                v["key"].as_str().unwrap().to_string(),
                v["payload"]["i"].as_i64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            ("test/rec/a".to_string(), 1),
            ("test/rec/b".to_string(), 2),
            ("test/rec/a".to_string(), 3)
        ]
    );

    let broken = dir.path().join("broken.mcap");
    std::fs::write(&broken, b"not an mcap file").unwrap();
    let out = run(&[
        "bus",
        "replay",
        broken.to_str().unwrap(),
        "--connect",
        &addr,
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("is not a readable MCAP file"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn hz_reports_the_rate() {
    let (_router, addr) = start_router();
    let _publisher = spawn(&[
        "bus",
        "pub",
        "test/hz",
        "1",
        "--rate",
        "50",
        "--wait-subscribers",
        "1",
        "--connect",
        &addr,
    ]);
    let out = run(&["bus", "hz", "test/hz", "--count", "5", "--connect", &addr]);
    let printed = text(&out.stdout);
    assert!(printed.contains("average rate:"), "{printed}");
    let out = run(&["bus", "bw", "test/hz", "--count", "5", "--connect", &addr]);
    assert!(
        text(&out.stdout).contains("/s from"),
        "{}",
        text(&out.stdout)
    );
}

#[test]
fn bad_arguments_get_clear_errors() {
    let (_router, addr) = start_router();
    let out = run(&["bus", "pub", "k", "not json", "--connect", &addr]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("not valid JSON"),
        "{}",
        text(&out.stderr)
    );
    let out = run(&["bus", "echo", "a//b", "--connect", &addr]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("empty chunk"),
        "{}",
        text(&out.stderr)
    );
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let nowhere = free.local_addr().unwrap().to_string();
    drop(free);
    let out = run(&["bus", "list", "--connect", &nowhere]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("is `umr bus router` running"),
        "{}",
        text(&out.stderr)
    );
}
