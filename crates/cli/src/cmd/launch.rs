//! `umr launch [CONFIG]`: the bus router and every agent, each as its own OS process, supervised
//! (restart policy per agent with back-off and a cap), each writing its log to its own file.
//! Ctrl-C (or SIGTERM) stops them all: each is asked to stop, then killed after a grace period.
//! A child whose launcher dies gets SIGTERM from the kernel (no orphans).
//!
//! The decisions are [`umr_launch::supervisor`]'s; this module only carries them out.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use serde::{Deserialize, Serialize};
use tokio::process::{Child, Command};
use tokio::sync::mpsc;
use umr_config::{AgentScope, SystemConfig, AGENTS};
use umr_launch::supervisor::{Action, ChildSpec, Exit, Limits, State, Supervisor};

use super::agent::{load_config, OverrideArgs, DEFAULT_CONFIG};

#[derive(Args, Debug)]
pub struct LaunchArgs {
    /// The system config.
    #[arg(default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    #[command(flatten)]
    pub overrides: OverrideArgs,
    /// How long each process may take to come up, seconds.
    #[arg(long, default_value_t = 60.0)]
    pub up_timeout: f64,
}

#[derive(Args, Debug)]
pub struct StatusArgs {
    /// The system config (for its data folder and bus address).
    #[arg(default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    #[command(flatten)]
    pub overrides: OverrideArgs,
}

/// What the launcher writes to `DATA_DIR/launch.json` for `umr status`.
#[derive(Debug, Serialize, Deserialize)]
struct LaunchStatus {
    launcher_pid: u32,
    web: String,
    bus: String,
    processes: Vec<ProcessStatus>,
}

#[derive(Debug, Serialize, Deserialize)]
struct ProcessStatus {
    label: String,
    pid: Option<u32>,
    state: String,
    restarts: usize,
    log: PathBuf,
}

/// The processes of a system: our TCP router first (none on the Zenoh backend: its router
/// runs inside the launcher), then the agents in start order.
pub fn children(cfg: &SystemConfig) -> Vec<ChildSpec> {
    let mut specs = Vec::new();
    if !cfg.bus.is_zenoh() {
        specs.push(ChildSpec {
            agent: "router".into(),
            instance: "main".into(),
            restart: umr_config::RestartPolicy::Always,
        });
    }
    for (name, scope) in AGENTS {
        let a = cfg.agent(name);
        if a.disabled {
            continue;
        }
        let instances: Vec<String> = match scope {
            AgentScope::Robot => cfg.robots.iter().map(|r| r.id.clone()).collect(),
            _ => vec!["main".into()],
        };
        for instance in instances {
            specs.push(ChildSpec {
                agent: name.to_string(),
                instance,
                restart: a.restart,
            });
        }
    }
    specs
}

/// Checks what needs the map and the machine: the map loads, every dock is on it, and every
/// port the system listens on is free.
fn preflight(cfg: &SystemConfig) -> anyhow::Result<()> {
    let building = umr_map::load(cfg.map_path())
        .map_err(|e| anyhow::anyhow!("{}: system.map: {e}", cfg.source.display()))?;
    let names: Vec<&str> = building.locations().map(|l| l.name.as_str()).collect();
    cfg.check_against_locations(names.iter().copied())?;
    let mut ports = vec![("web.listen", cfg.web.listen.clone())];
    if !cfg.bus.is_zenoh() {
        ports.push(("bus.address", cfg.bus.address.clone()));
    } else if cfg.bus.zenoh.router {
        for ep in &cfg.bus.zenoh.router_listen {
            let addr = ep.trim_start_matches("tcp/");
            if !addr.ends_with(":0") {
                ports.push(("bus.zenoh.router_listen", addr.to_string()));
            }
        }
    }
    let host = cfg
        .web
        .listen
        .rsplit_once(':')
        .map(|(h, _)| h.to_string())
        .unwrap_or_else(|| "127.0.0.1".into());
    for i in 0..cfg.robots.len() {
        let port = cfg.web.onboard_base_port as usize + i;
        ports.push(("an onboard screen", format!("{host}:{port}")));
    }
    for (what, addr) in ports {
        if let Err(e) = TcpListener::bind(&addr) {
            anyhow::bail!(
                "{}: {what} {addr}: port in use or not bindable ({e}); pass another with \
                 --bus/--web or change the config",
                cfg.source.display()
            );
        }
    }
    Ok(())
}

/// The in-process Zenoh router, when the config has `bus.backend = "zenoh"` and
/// `bus.zenoh.router = true`. (Without the `zenoh` feature the config does not load.)
#[cfg(feature = "zenoh")]
async fn start_zenoh_router(cfg: &SystemConfig) -> anyhow::Result<Option<umr_bus::ZenohRouter>> {
    if !(cfg.bus.is_zenoh() && cfg.bus.zenoh.router) {
        return Ok(None);
    }
    let z = &cfg.bus.zenoh;
    let router = umr_bus::ZenohRouter::start(&z.router_listen, &z.router_connect)
        .await
        .with_context(|| format!("{}: bus.zenoh.router_listen", cfg.source.display()))?;
    println!(
        "  up: zenoh router {} on {}",
        router.zid(),
        router.listeners().join(", ")
    );
    Ok(Some(router))
}

#[cfg(not(feature = "zenoh"))]
async fn start_zenoh_router(cfg: &SystemConfig) -> anyhow::Result<Option<()>> {
    if cfg.bus.is_zenoh() {
        anyhow::bail!(
            "{}: bus.backend = \"zenoh\", but this umr was built without the `zenoh` feature",
            cfg.source.display()
        );
    }
    Ok(None)
}

fn log_path(logs: &Path, spec: &ChildSpec) -> PathBuf {
    let name = if spec.instance == "main" {
        spec.agent.clone()
    } else {
        format!("{}-{}", spec.agent, spec.instance)
    };
    logs.join(format!("{name}.log"))
}

fn spawn(
    exe: &Path,
    config: &Path,
    cfg: &SystemConfig,
    overrides: &OverrideArgs,
    spec: &ChildSpec,
    logs: &Path,
) -> anyhow::Result<Child> {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log_path(logs, spec))
        .with_context(|| format!("cannot open the log of {}", spec.label()))?;
    let mut cmd = Command::new(exe);
    if spec.agent == "router" {
        cmd.args(["bus", "router", "--listen", &cfg.bus.address]);
    } else {
        cmd.arg("agent")
            .arg(&spec.agent)
            .arg("--config")
            .arg(config);
        if spec.instance != "main" {
            cmd.args(["--instance", &spec.instance]);
        }
        cmd.args(overrides.overrides().to_args());
    }
    cmd.env("UMR_BUS", cfg.bus.endpoint())
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .kill_on_drop(true);
    // No orphans: the child goes when we go.
    umr_launch::child::dies_with_parent(cmd.as_std_mut());
    cmd.spawn()
        .with_context(|| format!("cannot start {}", spec.label()))
}

fn exit_of(status: std::io::Result<std::process::ExitStatus>) -> Exit {
    use std::os::unix::process::ExitStatusExt;
    match status {
        Ok(s) => match (s.code(), s.signal()) {
            (Some(c), _) => Exit::Code(c),
            (None, Some(sig)) => Exit::Signal(sig),
            _ => Exit::Code(-1),
        },
        Err(_) => Exit::Code(-1),
    }
}

fn signal(pid: Option<u32>, sig: i32) {
    if let Some(pid) = pid {
        // SAFETY: kill(2) on a pid we started; at worst it is gone already (ESRCH).
        unsafe {
            libc::kill(pid as i32, sig);
        }
    }
}

struct Running {
    pids: Vec<Option<u32>>,
}

/// Creates the first-launch accounts here, so that a generated admin password is printed once
/// on the launcher's console (the kbase agent then finds them made).
fn first_launch_accounts(cfg: &SystemConfig) -> anyhow::Result<()> {
    let ac = umr_kbase::agent::AgentConfig::from_system(cfg).map_err(anyhow::Error::msg)?;
    if let Some(dir) = ac.db.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut store = umr_kbase::store::Store::open(&ac.db)?;
    for account in store.ensure_accounts(&ac.demo_users, ac.admin_user.as_deref())? {
        match &account.generated_password {
            Some(pw) => println!(
                "created admin account {:?} with password {pw} (shown once; change it with \
                 `umr user passwd {}`)",
                account.name, account.name
            ),
            None => println!(
                "created demo account {:?} (its password is its name)",
                account.name
            ),
        }
    }
    Ok(())
}

pub async fn run(args: LaunchArgs) -> anyhow::Result<ExitCode> {
    let cfg = load_config(&args.config, &args.overrides)?;
    preflight(&cfg)?;
    let data = cfg.data_dir();
    let logs = data.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    first_launch_accounts(&cfg)?;
    let exe = std::env::current_exe().context("cannot find the umr binary")?;
    let specs = children(&cfg);
    let mut sup = Supervisor::new(specs.clone(), Limits::default());
    let started = Instant::now();
    let (exit_tx, mut exit_rx) = mpsc::unbounded_channel::<(usize, u32, Exit)>();
    let mut running = Running {
        pids: vec![None; specs.len()],
    };
    let mut generation: Vec<u32> = vec![0; specs.len()];

    let do_spawn =
        |i: usize, running: &mut Running, generation: &mut Vec<u32>| -> anyhow::Result<()> {
            let mut child = spawn(&exe, &args.config, &cfg, &args.overrides, &specs[i], &logs)?;
            running.pids[i] = child.id();
            generation[i] += 1;
            let gen = generation[i];
            let tx = exit_tx.clone();
            tokio::spawn(async move {
                let status = child.wait().await;
                let _ = tx.send((i, gen, exit_of(status)));
            });
            Ok(())
        };

    let stop = umr_runtime::shutdown_signal();
    tokio::pin!(stop);

    // On the Zenoh backend, the router runs here, in-process, before any agent.
    let zenoh_router = start_zenoh_router(&cfg).await?;
    // Start in order, each once the previous is up.
    let up_timeout = Duration::from_secs_f64(args.up_timeout);
    let mut session: Option<umr_bus::Session> = None;
    if cfg.bus.is_zenoh() {
        let s = umr_bus::open(umr_bus::Config::connect(cfg.bus.endpoint()).name("launcher"))
            .await
            .with_context(|| format!("launch: cannot open the bus {}", cfg.bus.endpoint()))?;
        session = Some(s);
    }
    let mut failed_start = None;
    'start: for (i, spec) in specs.iter().enumerate() {
        for a in sup.start(i, started.elapsed()) {
            if let Action::Spawn(i) = a {
                do_spawn(i, &mut running, &mut generation)?;
            }
        }
        let deadline = Instant::now() + up_timeout;
        loop {
            let up = if spec.agent == "router" {
                match umr_bus::open(umr_bus::Config::connect(cfg.bus.endpoint()).name("launcher"))
                    .await
                {
                    Ok(s) => {
                        session = Some(s);
                        true
                    }
                    Err(_) => false,
                }
            } else {
                is_alive(session.as_ref(), spec).await
            };
            if up {
                sup.alive(i, started.elapsed());
                println!("  up: {}", spec.label());
                break;
            }
            tokio::select! {
                _ = &mut stop => { failed_start = Some("stopped while starting".to_string()); break 'start; }
                Some((j, gen, exit)) = exit_rx.recv() => {
                    if gen == generation[j] {
                        running.pids[j] = None;
                        for a in sup.exited(j, exit, started.elapsed()) {
                            if let Action::Report(r) = a { eprintln!("launch: {r}"); }
                        }
                        if j == i && matches!(sup.state(i), State::Exited { .. }) {
                            failed_start = Some(format!(
                                "{} exited ({exit}) while starting; see {}",
                                spec.label(),
                                log_path(&logs, spec).display()
                            ));
                            break 'start;
                        }
                    }
                }
                _ = tokio::time::sleep(Duration::from_millis(200)) => {}
            }
            for a in sup.tick(started.elapsed()) {
                if let Action::Spawn(j) = a {
                    do_spawn(j, &mut running, &mut generation)?;
                }
            }
            if Instant::now() > deadline {
                failed_start = Some(format!(
                    "{} did not come up within {:.0} s; see {}",
                    spec.label(),
                    up_timeout.as_secs_f64(),
                    log_path(&logs, spec).display()
                ));
                break 'start;
            }
        }
    }

    let write_status = |sup: &Supervisor, running: &Running| {
        let status = LaunchStatus {
            launcher_pid: std::process::id(),
            web: cfg.web.listen.clone(),
            bus: cfg.bus.endpoint(),
            processes: (0..sup.len())
                .map(|i| ProcessStatus {
                    label: sup.spec(i).label(),
                    pid: running.pids[i],
                    state: state_name(sup.state(i)),
                    restarts: sup.restarts(i),
                    log: log_path(&logs, sup.spec(i)),
                })
                .collect(),
        };
        let _ = std::fs::write(
            data.join("launch.json"),
            serde_json::to_vec_pretty(&status).unwrap_or_default(),
        );
    };

    if let Some(why) = &failed_start {
        eprintln!("launch: {why}; stopping everything");
    } else {
        print_table(&sup, &running, &logs);
        println!(
            "\nUMR is running. Web UI: http://{}/   (Ctrl-C stops everything)",
            cfg.web.listen
        );
        write_status(&sup, &running);
        // Supervise until asked to stop.
        let mut alive_rx = match &session {
            Some(s) => s
                .liveliness()
                .declare_subscriber("umr/alive/**")
                .history(true)
                .await
                .ok(),
            None => None,
        };
        let control = match &session {
            Some(s) => s
                .declare_queryable(umr_msgs::keys::LAUNCH_CONTROL)
                .await
                .ok(),
            None => None,
        };
        loop {
            let wait = sup
                .next_deadline()
                .map(|d| d.saturating_sub(started.elapsed()))
                .unwrap_or(Duration::from_secs(3600));
            tokio::select! {
                _ = &mut stop => break,
                q = async { match &control { Some(c) => c.recv_async().await.ok(), None => std::future::pending().await } } => {
                    if let Some(q) = q {
                        let (reply, after) = control_command(&mut sup, &running, &q, started.elapsed());
                        let _ = q.reply(umr_msgs::keys::LAUNCH_CONTROL, umr_msgs::encode(&reply)).await;
                        drop(q);
                        for a in after {
                            match a {
                                Action::Spawn(j) => {
                                    if let Err(e) = do_spawn(j, &mut running, &mut generation) {
                                        eprintln!("launch: {e:#}");
                                    }
                                }
                                Action::Terminate(j) => signal(running.pids[j], libc::SIGTERM),
                                Action::Kill(j) => {
                                    // Give the reply a moment to leave before a killed router
                                    // takes the connection with it.
                                    tokio::time::sleep(Duration::from_millis(50)).await;
                                    signal(running.pids[j], libc::SIGKILL);
                                }
                                Action::Report(r) => eprintln!("launch: {r}"),
                            }
                        }
                        write_status(&sup, &running);
                    }
                }
                Some((j, gen, exit)) = exit_rx.recv() => {
                    if gen == generation[j] {
                        running.pids[j] = None;
                        for a in sup.exited(j, exit, started.elapsed()) {
                            if let Action::Report(r) = a { eprintln!("launch: {r}"); }
                        }
                        write_status(&sup, &running);
                    }
                }
                s = async { match &mut alive_rx { Some(sub) => sub.recv_async().await.ok(), None => std::future::pending().await } } => {
                    if let Some(s) = s {
                        if s.kind() == umr_bus::SampleKind::Put {
                            let key = s.key_expr().as_str().to_string();
                            if let Some(i) = (0..specs.len()).find(|&i| alive_key(&specs[i]) == key) {
                                sup.alive(i, started.elapsed());
                                write_status(&sup, &running);
                            }
                        }
                    }
                }
                _ = tokio::time::sleep(wait) => {}
            }
            for a in sup.tick(started.elapsed()) {
                if let Action::Spawn(j) = a {
                    if let Err(e) = do_spawn(j, &mut running, &mut generation) {
                        eprintln!("launch: {e:#}");
                    }
                }
            }
            if specs[0].agent == "router" && session.is_none() {
                session = umr_bus::open(umr_bus::Config::connect(cfg.bus.endpoint()))
                    .await
                    .ok();
            }
        }
    }

    // Stop: ask each (last started first), then kill after the grace period.
    println!("stopping…");
    drop(session);
    let _zenoh_router = zenoh_router;
    for a in sup.stop_all(started.elapsed()) {
        if let Action::Terminate(i) = a {
            signal(running.pids[i], libc::SIGTERM);
        }
    }
    while !sup.all_ended() {
        let wait = sup
            .next_deadline()
            .map(|d| d.saturating_sub(started.elapsed()))
            .unwrap_or(Duration::from_millis(100));
        tokio::select! {
            Some((j, gen, exit)) = exit_rx.recv() => {
                if gen == generation[j] {
                    running.pids[j] = None;
                    sup.exited(j, exit, started.elapsed());
                }
            }
            _ = tokio::time::sleep(wait) => {}
        }
        for a in sup.tick(started.elapsed()) {
            if let Action::Kill(i) = a {
                eprintln!(
                    "launch: {} did not stop in time; killing it",
                    specs[i].label()
                );
                signal(running.pids[i], libc::SIGKILL);
            }
        }
    }
    write_status(&sup, &running);
    println!("stopped.");
    Ok(if failed_start.is_some() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// Carries out one `umr/launch/control` command on the supervisor; returns the reply and what
/// the runtime must then do.
fn control_command(
    sup: &mut Supervisor,
    running: &Running,
    q: &umr_bus::Query,
    now: Duration,
) -> (umr_msgs::LaunchReply, Vec<Action>) {
    use umr_msgs::{LaunchCommand, LaunchReply, ProcessInfo};
    let refuse = |detail: String| {
        (
            LaunchReply {
                ok: false,
                detail,
                processes: vec![],
            },
            vec![],
        )
    };
    let body = q.payload().map(|b| b.to_vec()).unwrap_or_default();
    let cmd: LaunchCommand = match umr_msgs::decode(umr_msgs::keys::LAUNCH_CONTROL, &body) {
        Ok(c) => c,
        Err(e) => return refuse(e.to_string()),
    };
    let find = |label: &str| {
        sup.find(label).ok_or_else(|| {
            let known: Vec<String> = (0..sup.len()).map(|i| sup.spec(i).label()).collect();
            format!("no process `{label}` (known: {})", known.join(", "))
        })
    };
    let ok = |detail: String, actions: Vec<Action>| {
        (
            LaunchReply {
                ok: true,
                detail,
                processes: vec![],
            },
            actions,
        )
    };
    match cmd {
        LaunchCommand::List => (
            LaunchReply {
                ok: true,
                detail: format!("{} processes", sup.len()),
                processes: (0..sup.len())
                    .map(|i| ProcessInfo {
                        label: sup.spec(i).label(),
                        pid: running.pids[i],
                        state: state_name(sup.state(i)),
                        restarts: sup.restarts(i) as u32,
                    })
                    .collect(),
            },
            vec![],
        ),
        LaunchCommand::Stop { process } => match find(&process) {
            Ok(i) => ok(format!("stopping {process}"), sup.stop_one(i, now)),
            Err(e) => refuse(e),
        },
        LaunchCommand::Start { process } => match find(&process) {
            Ok(i) => match sup.start_again(i, now) {
                Some(actions) => ok(format!("starting {process}"), actions),
                None => refuse(format!(
                    "{process} is {}; only a stopped process can be started",
                    state_name(sup.state(i))
                )),
            },
            Err(e) => refuse(e),
        },
        LaunchCommand::Kill { process } => match find(&process) {
            Ok(i) if running.pids[i].is_some() => {
                ok(format!("killing {process}"), vec![Action::Kill(i)])
            }
            Ok(i) => refuse(format!(
                "{process} is {}; nothing to kill",
                state_name(sup.state(i))
            )),
            Err(e) => refuse(e),
        },
    }
}

fn alive_key(spec: &ChildSpec) -> String {
    umr_msgs::keys::alive(&spec.agent, &spec.instance)
}

async fn is_alive(session: Option<&umr_bus::Session>, spec: &ChildSpec) -> bool {
    let Some(s) = session else { return false };
    let Ok(replies) = s
        .liveliness()
        .get(alive_key(spec).as_str())
        .timeout(Duration::from_millis(500))
        .await
    else {
        return false;
    };
    let mut found = false;
    while let Ok(r) = replies.recv_async().await {
        found |= r.result().is_ok();
    }
    found
}

fn state_name(s: &State) -> String {
    match s {
        State::Pending => "pending".into(),
        State::Starting { .. } => "starting".into(),
        State::Up { .. } => "up".into(),
        State::Backoff { last_exit, .. } => format!("restarting ({last_exit})"),
        State::Exited { exit, gave_up } => {
            if *gave_up {
                format!("failed ({exit}), gave up")
            } else {
                format!("exited ({exit})")
            }
        }
        State::Stopping { .. } => "stopping".into(),
    }
}

fn print_table(sup: &Supervisor, running: &Running, logs: &Path) {
    println!("\n{:<28} {:>8}  {:<12} log", "process", "pid", "state");
    for i in 0..sup.len() {
        let pid = running.pids[i]
            .map(|p| p.to_string())
            .unwrap_or_else(|| "-".into());
        println!(
            "{:<28} {:>8}  {:<12} {}",
            sup.spec(i).label(),
            pid,
            state_name(sup.state(i)),
            log_path(logs, sup.spec(i)).display()
        );
    }
}

/// `umr status`: what the launcher of this config's data folder runs, and which agents the
/// bus sees alive.
pub async fn status(args: StatusArgs) -> anyhow::Result<ExitCode> {
    let cfg = load_config(&args.config, &args.overrides)?;
    let path = cfg.data_dir().join("launch.json");
    let launcher_alive;
    // The bus to ask: the one the running launcher uses (it may have been given `--bus`),
    // unless this command names one itself.
    let mut bus = cfg.bus.endpoint();
    match std::fs::read(&path) {
        Ok(bytes) => {
            let st: LaunchStatus = serde_json::from_slice(&bytes)
                .with_context(|| format!("{} is not a launch status file", path.display()))?;
            // SAFETY: signal 0 only checks that the process exists.
            launcher_alive = unsafe { libc::kill(st.launcher_pid as i32, 0) } == 0;
            println!(
                "launcher pid {} ({}), web http://{}/, bus {}",
                st.launcher_pid,
                if launcher_alive {
                    "running"
                } else {
                    "not running"
                },
                st.web,
                st.bus
            );
            if launcher_alive && args.overrides.bus.is_none() {
                bus = st.bus.clone();
            }
            println!(
                "{:<28} {:>8}  {:<24} {:>8}",
                "process", "pid", "state", "restarts"
            );
            for p in st.processes {
                println!(
                    "{:<28} {:>8}  {:<24} {:>8}",
                    p.label,
                    p.pid.map(|p| p.to_string()).unwrap_or_else(|| "-".into()),
                    p.state,
                    p.restarts
                );
            }
        }
        Err(_) => {
            launcher_alive = false;
            println!(
                "no launcher has run with the data folder {}",
                cfg.data_dir().display()
            );
        }
    }
    match umr_bus::open(umr_bus::Config::connect(bus.clone()).name("status")).await {
        Ok(s) => {
            let replies = s
                .liveliness()
                .get("umr/alive/**")
                .timeout(Duration::from_secs(1))
                .await?;
            let mut alive = Vec::new();
            while let Ok(r) = replies.recv_async().await {
                if let Ok(sample) = r.result() {
                    alive.push(sample.key_expr().as_str().to_string());
                }
            }
            alive.sort();
            println!("\nalive on the bus at {bus}:");
            for a in &alive {
                println!("  {a}");
            }
        }
        Err(e) => println!("\nthe bus at {bus} does not answer: {e}"),
    }
    Ok(if launcher_alive {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
