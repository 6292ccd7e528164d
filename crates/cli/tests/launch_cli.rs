//! `umr launch` and `umr status` end to end: the real binary starts every agent of the default
//! config as its own process, on ports of this test's own, and is then stopped by Ctrl-C or
//! killed outright.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The default config with absolute paths and onboard screens on free ports. Its bus address
/// stays the default's: the launch gives its own with `--bus`.
fn config(dir: &Path) -> PathBuf {
    let screens = umr_scenario::run::free_ports(2).unwrap();
    write_config(dir, Some(screens))
}

/// The default config with absolute paths, its onboard screens on `screens` and the next
/// port, or where the default has them.
fn write_config(dir: &Path, screens: Option<u16>) -> PathBuf {
    let text = std::fs::read_to_string(root().join("config/default.toml")).unwrap();
    let map = root().join("maps/office.toml").canonicalize().unwrap();
    let mut text = text.replace(
        "map = \"../maps/office.toml\"",
        &format!("map = {:?}", map.display().to_string()),
    );
    assert!(
        text.contains("onboard_base_port = 8090"),
        "the default config changed shape"
    );
    if let Some(screens) = screens {
        text = text.replace(
            "onboard_base_port = 8090",
            &format!("onboard_base_port = {screens}"),
        );
    }
    let path = dir.join("umr.toml");
    std::fs::write(&path, text).unwrap();
    path
}

struct System {
    launcher: Child,
    data: PathBuf,
    config: PathBuf,
    bus: String,
    _dir: tempfile::TempDir,
}

impl Drop for System {
    fn drop(&mut self) {
        let _ = self.launcher.kill();
        let _ = self.launcher.wait();
    }
}

/// Starts `umr launch` on `config` with data folder `data`, on free ports; returns the
/// launcher and its bus address.
fn spawn_launcher(config: &Path, data: &Path) -> (Child, String) {
    spawn_launcher_with(config, data, &[])
}

/// [`spawn_launcher`] with `extra` arguments.
fn spawn_launcher_with(config: &Path, data: &Path, extra: &[String]) -> (Child, String) {
    let ports = umr_scenario::run::free_ports(2).unwrap();
    let bus = format!("127.0.0.1:{ports}");
    let web = format!("127.0.0.1:{}", ports + 1);
    let launcher = Command::new(env!("CARGO_BIN_EXE_umr"))
        .arg("launch")
        .arg(config)
        .arg("--data-dir")
        .arg(data)
        .args(["--bus", &bus, "--web", &web, "--rtf", "1"])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    (launcher, bus)
}

impl System {
    /// `umr status` with the config and data folder only: its exit code and what it printed.
    fn status(&self) -> (Option<i32>, String) {
        let out = Command::new(env!("CARGO_BIN_EXE_umr"))
            .arg("status")
            .arg(&self.config)
            .arg("--data-dir")
            .arg(&self.data)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    }

    /// Waits until the launcher says every process is up.
    fn wait_up(&mut self) {
        let deadline = Instant::now() + Duration::from_secs(240);
        while !self.data.join("launch.json").exists() {
            if let Some(st) = self.launcher.try_wait().unwrap() {
                panic!("the launcher exited before the system was up: {st}");
            }
            assert!(
                Instant::now() < deadline,
                "the system did not come up in 240 s"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Ctrl-C: waits for the launcher to exit; its exit status and what it printed.
    fn interrupt(&mut self) -> (std::process::ExitStatus, String) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.launcher.id() as i32, libc::SIGINT) };
        let deadline = Instant::now() + Duration::from_secs(60);
        let status = loop {
            if let Some(st) = self.launcher.try_wait().unwrap() {
                break st;
            }
            assert!(
                Instant::now() < deadline,
                "the launcher did not stop in 60 s"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        let mut stdout = String::new();
        self.launcher
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut stdout)
            .unwrap();
        (status, stdout)
    }
}

/// Launches the default system and waits until the launcher says every process is up.
fn launch() -> System {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let mut sys = start(config, dir, &[]);
    sys.wait_up();
    sys
}

/// Starts `umr launch` on `config` (in `dir`) with `extra` arguments; does not wait.
fn start(config: PathBuf, dir: tempfile::TempDir, extra: &[String]) -> System {
    let data = dir.path().join("data");
    let (launcher, bus) = spawn_launcher_with(&config, &data, extra);
    System {
        launcher,
        data,
        config,
        bus,
        _dir: dir,
    }
}

/// The pids the launcher recorded for its processes.
fn pids(data: &Path) -> Vec<i32> {
    let st: serde_json::Value =
        serde_json::from_slice(&std::fs::read(data.join("launch.json")).unwrap()).unwrap();
    st["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pid"].as_i64().expect("every process has a pid") as i32)
        .collect()
}

/// A process is gone when it no longer exists or is a zombie nobody reaped yet.
fn gone(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(stat) => stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
    }
}

fn wait_gone(pids: &[i32], within: Duration) -> Vec<i32> {
    let deadline = Instant::now() + within;
    loop {
        let left: Vec<i32> = pids.iter().copied().filter(|p| !gone(*p)).collect();
        if left.is_empty() || Instant::now() > deadline {
            return left;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn launch_status_and_ctrl_c_stop_every_process() {
    let mut sys = launch();
    let pids = pids(&sys.data);
    // The router, kbase, sim, scheduling, executing manager, interface, and four per robot.
    assert_eq!(pids.len(), 14, "{pids:?}");
    assert!(pids.iter().all(|p| !gone(*p)), "{pids:?}");

    // `umr status` with only the config and data folder finds the bus the launch was given.
    let (code, text) = sys.status();
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("(running)"), "{text}");
    assert!(
        text.contains(&format!("alive on the bus at {}:", sys.bus)),
        "{text}"
    );
    for agent in [
        "kbase/main",
        "sim/main",
        "scheduling/main",
        "executing-manager/main",
        "interface/main",
        "navigation/cobot1",
        "behavior-planner/cobot2",
        "robot-manager/cobot2",
        "onboard-ui/cobot1",
    ] {
        assert!(
            text.contains(&format!("umr/alive/{agent}")),
            "{agent}: {text}"
        );
    }

    // Ctrl-C: every process is asked to stop and the launcher exits cleanly.
    let (status, stdout) = sys.interrupt();
    assert!(status.success(), "{status}: {stdout}");
    assert!(
        stdout.contains("UMR is running. Web UI: http://127.0.0.1:"),
        "{stdout}"
    );
    assert!(
        stdout.contains("created admin account \"admin\" with password"),
        "{stdout}"
    );
    assert!(stdout.contains("stopped."), "{stdout}");
    // The status table: a row per process, each up, with its log file.
    let rows: Vec<&str> = stdout
        .lines()
        .skip_while(|l| !l.starts_with("process "))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .collect();
    assert_eq!(rows.len(), 14, "{stdout}");
    for row in &rows {
        let cols: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cols.len(), 4, "{row}");
        assert_eq!(cols[2], "up", "{row}");
        assert!(cols[3].ends_with(".log"), "{row}");
    }
    assert_eq!(wait_gone(&pids, Duration::from_secs(5)), Vec::<i32>::new());
    // Each process logged to its own file, in plain text, and said it stopped.
    for name in [
        "router",
        "kbase",
        "sim",
        "scheduling",
        "executing-manager",
        "interface",
        "navigation-cobot1",
        "navigation-cobot2",
        "onboard-ui-cobot1",
        "onboard-ui-cobot2",
        "behavior-planner-cobot1",
        "behavior-planner-cobot2",
        "robot-manager-cobot1",
        "robot-manager-cobot2",
    ] {
        let log = sys.data.join("logs").join(format!("{name}.log"));
        let text =
            std::fs::read_to_string(&log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
        assert!(!text.trim().is_empty(), "{} is empty", log.display());
        // Plain text: no terminal colour codes in a file.
        assert!(
            !text.contains('\u{1b}'),
            "{} has ANSI escapes: {text}",
            log.display()
        );
    }

    // Now nothing runs: `umr status` says so and exits 3.
    let (code, text) = sys.status();
    assert_eq!(code, Some(3), "{text}");
    assert!(text.contains("(not running)"), "{text}");
}

#[test]
fn a_killed_launcher_takes_every_process_with_it() {
    let mut sys = launch();
    let pids = pids(&sys.data);
    assert_eq!(pids.len(), 14, "{pids:?}");
    // SIGKILL: the launcher cannot ask anything to stop; its children must go by themselves.
    sys.launcher.kill().unwrap();
    sys.launcher.wait().unwrap();
    assert_eq!(wait_gone(&pids, Duration::from_secs(10)), Vec::<i32>::new());

    // Launched again on the same data folder, it comes up with the accounts it made: the admin
    // password is not made (nor printed) again.
    std::fs::remove_file(sys.data.join("launch.json")).unwrap();
    let (launcher, bus) = spawn_launcher(&sys.config, &sys.data);
    sys.launcher = launcher;
    sys.bus = bus;
    sys.wait_up();
    let (status, stdout) = sys.interrupt();
    assert!(status.success(), "{status}: {stdout}");
    assert!(stdout.contains("UMR is running."), "{stdout}");
    assert!(!stdout.contains("password"), "{stdout}");
    assert!(!stdout.contains("created"), "{stdout}");
}

/// A port that is taken is refused before anything starts, naming the setting; an agent name
/// that does not exist is refused naming the known ones.
#[test]
fn a_port_in_use_and_an_unknown_agent_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let port = umr_scenario::run::free_ports(2).unwrap();
    let _taken = std::net::TcpListener::bind(("127.0.0.1", port)).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_umr"))
        .arg("launch")
        .arg(&config)
        .arg("--data-dir")
        .arg(dir.path().join("data"))
        .args(["--web", &format!("127.0.0.1:{port}")])
        .args(["--bus", &format!("127.0.0.1:{}", port + 1)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains(&format!("web.listen 127.0.0.1:{port}: port in use")),
        "{err}"
    );
    assert!(
        !dir.path().join("data/launch.json").exists(),
        "nothing was started"
    );

    let out = Command::new(env!("CARGO_BIN_EXE_umr"))
        .args(["agent", "navigator", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("navigator"), "{err}");
    assert!(
        err.contains("navigation"),
        "the known agents are named: {err}"
    );
}

/// The onboard screens' ports printed after `prefix` (`ROBOT http://HOST:PORT/, ...`).
fn onboard_ports(text: &str, prefix: &str) -> Vec<u16> {
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix(prefix))
        .unwrap_or_else(|| panic!("no {prefix:?} in {text}"));
    line.split(", ")
        .map(|screen| {
            let port = screen.rsplit(':').next().unwrap().trim_end_matches('/');
            port.parse().unwrap_or_else(|e| panic!("{screen:?}: {e}"))
        })
        .collect()
}

fn port_of(addr: &str) -> u16 {
    addr.rsplit(':').next().unwrap().parse().unwrap()
}

/// Two systems of the default config side by side, each with its own `--web` and `--bus`:
/// one names its onboard screens' ports (`--onboard-base`), the other has them picked free.
/// Neither uses the config's (8090, 8091), both come up with every screen served, and they
/// share no port.
#[test]
fn two_systems_side_by_side_share_no_port() {
    let named = umr_scenario::run::free_ports(2).unwrap();
    let mut systems: Vec<System> = [
        vec!["--onboard-base".to_string(), named.to_string()],
        vec![],
    ]
    .iter()
    .map(|extra| {
        let dir = tempfile::tempdir().unwrap();
        let config = write_config(dir.path(), None);
        start(config, dir, extra)
    })
    .collect();
    let mut used = std::collections::BTreeSet::new();
    for (i, sys) in systems.iter_mut().enumerate() {
        sys.wait_up();
        assert_eq!(pids(&sys.data).len(), 14);
        let (code, text) = sys.status();
        assert_eq!(code, Some(0), "{text}");
        let screens = onboard_ports(&text, "onboard screens: ");
        assert_eq!(screens.len(), 2, "{text}");
        if i == 0 {
            assert_eq!(screens, [named, named + 1], "{text}");
        }
        assert!(
            !screens.contains(&8090) && !screens.contains(&8091),
            "{text}"
        );
        for port in &screens {
            assert!(
                std::net::TcpStream::connect(("127.0.0.1", *port)).is_ok(),
                "nothing serves the onboard screen on {port}: {text}"
            );
        }
        let st: serde_json::Value =
            serde_json::from_slice(&std::fs::read(sys.data.join("launch.json")).unwrap()).unwrap();
        let web = port_of(st["web"].as_str().unwrap());
        for port in screens.into_iter().chain([port_of(&sys.bus), web]) {
            assert!(used.insert(port), "port {port} used twice: {text}");
        }
    }
    for sys in &mut systems {
        let (status, stdout) = sys.interrupt();
        assert!(status.success(), "{status}: {stdout}");
        assert_eq!(
            onboard_ports(&stdout, "Onboard screens: ").len(),
            2,
            "{stdout}"
        );
    }
}
