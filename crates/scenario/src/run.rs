//! Runs a scenario against the whole system as separate processes: a fresh data folder and
//! free ports, `umr launch` on a config derived from the scenario's, the timeline driven through
//! the web API (bookings, cancels) and the bus (button presses, sim and launcher commands),
//! everything observed recorded, then the report and its figures written.

use std::collections::BTreeMap;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use umr_bus::Session;
use umr_msgs::kbase::{KbaseReply, NavLeg};
use umr_msgs::{keys, SimTime};

use crate::director::{Action, Director};
use crate::file::Scenario;
use crate::follow::{FollowLog, SseParser};
use crate::http;
use crate::record::{Ending, Recorder, Watch};
use crate::report::{self, BookResult, FinalBooking, Report};

/// The bus the run's system uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// Our router (`umr bus router`), as a child process of the launcher.
    Tcp,
    /// Zenoh: a Zenoh router inside the launcher's process, every agent (and the runner) a
    /// Zenoh client of it. Needs `umr` built with the `zenoh` feature.
    Zenoh,
}

impl Backend {
    pub fn as_str(self) -> &'static str {
        match self {
            Backend::Tcp => "tcp",
            Backend::Zenoh => "zenoh",
        }
    }

    /// The one a config names (`bus.backend`).
    pub fn of(cfg: &umr_config::SystemConfig) -> Backend {
        if cfg.bus.is_zenoh() {
            Backend::Zenoh
        } else {
            Backend::Tcp
        }
    }

    /// Refuses the Zenoh backend in a binary built without it, saying how to build it.
    pub fn check_built(self) -> anyhow::Result<()> {
        if self == Backend::Zenoh && !umr_bus::ZENOH_BUILT {
            bail!(
                "the Zenoh backend was asked for, but this umr was built without the `zenoh` \
                 feature (build it with `cargo build -p umr-cli --features zenoh`, or run on \
                 the TCP backend: --backend tcp)"
            );
        }
        Ok(())
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The `umr` binary (the launcher and every agent).
    pub umr: PathBuf,
    /// Where the run's config, data, logs, report and figures go (emptied of old data).
    pub out: PathBuf,
    /// Overrides the scenario's real-time factor.
    pub rtf: Option<f64>,
    /// Give up after this long (wall); default: the scenario's span at its rtf, × 3, + 3 min.
    pub wall_timeout: Option<Duration>,
    /// The bus backend; default: the scenario config's `bus.backend`.
    pub backend: Option<Backend>,
}

/// Ports the kernel does not hand out for outgoing connections. A port picked from the
/// ephemeral range (what binding port 0 gives) is free when picked but may be taken by one of
/// the dozen agents' outgoing connections before the process meant to listen on it starts.
fn unassigned_range() -> (u16, u16) {
    let ephemeral = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| {
            let mut it = s.split_whitespace().map(|v| v.parse::<u16>().ok());
            Some((it.next()??, it.next()??))
        })
        .unwrap_or((32768, 60999));
    if ephemeral.0 > 12000 {
        (10000, ephemeral.0 - 1)
    } else {
        (ephemeral.1.saturating_add(1).max(1024), 65535)
    }
}

/// A port p such that p..p+n are all free now, outside the ephemeral range.
pub fn free_ports(n: usize) -> anyhow::Result<u16> {
    let (lo, hi) = unassigned_range();
    let span = (hi as u64).saturating_sub(lo as u64 + n as u64).max(1);
    // Spread runs side by side over the range: the process id and the clock pick the start.
    let seed = std::process::id() as u64 * 7919
        + std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos() as u64)
            .unwrap_or(0);
    for k in 0..200u64 {
        let base = lo as u64 + (seed + k * 104_729) % span;
        let base = base as u16;
        let ok = (0..n).all(|i| TcpListener::bind(("127.0.0.1", base + i as u16)).is_ok());
        if ok {
            return Ok(base);
        }
    }
    bail!("could not find {n} consecutive free ports on 127.0.0.1 in {lo}..{hi}")
}

fn free_port() -> anyhow::Result<u16> {
    free_ports(1)
}

/// The system's addresses for this run.
#[derive(Debug, Clone)]
pub struct Addresses {
    /// The bus's backend.
    pub backend: Backend,
    /// Where the bus router listens, `HOST:PORT`: our router (`bus.address`), or the Zenoh
    /// router the launcher runs (`bus.zenoh.router_listen = ["tcp/HOST:PORT"]`).
    pub bus: String,
    pub web: String,
    pub onboard_base: u16,
}

impl Addresses {
    /// The endpoint the agents' sessions (and the runner's) open, as `umr_bus::Config::connect`
    /// reads it.
    pub fn bus_endpoint(&self) -> String {
        match self.backend {
            Backend::Tcp => self.bus.clone(),
            Backend::Zenoh => format!("zenoh:tcp/{}", self.bus),
        }
    }
}

/// Writes the run's config: the scenario's config with its map path made absolute, and the
/// run's data folder, ports, start time, rtf, seed, people and batteries. The bus is the one of
/// `addr`: on TCP, our router at `addr.bus`; on Zenoh, the launcher's in-process Zenoh router
/// listening at `tcp/{addr.bus}` with every agent a client of it (whatever `[bus.zenoh]` the
/// scenario's config had: a run is one machine, on its own free port).
pub fn derived_config(
    sc: &Scenario,
    rtf: f64,
    data: &Path,
    addr: &Addresses,
) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(&sc.config)
        .with_context(|| format!("cannot read {}", sc.config.display()))?;
    let mut t: toml::Table =
        toml::from_str(&text).with_context(|| format!("{} is not TOML", sc.config.display()))?;
    let dir = sc.config.parent().unwrap_or(Path::new("."));
    let section = |t: &mut toml::Table, name: &str| -> anyhow::Result<toml::Table> {
        match t.remove(name) {
            None => Ok(toml::Table::new()),
            Some(toml::Value::Table(s)) => Ok(s),
            Some(_) => bail!("{}: [{name}] is not a table", sc.config.display()),
        }
    };
    let mut system = section(&mut t, "system")?;
    if let Some(toml::Value::String(map)) = system.get("map") {
        let abs = dir.join(map);
        let abs = abs.canonicalize().unwrap_or(abs);
        system.insert("map".into(), abs.display().to_string().into());
    }
    system.insert("data_dir".into(), data.display().to_string().into());
    system.insert(
        "start_time".into(),
        umr_interface::timefmt::format_rfc3339(sc.start).into(),
    );
    system.insert("rtf".into(), rtf.into());
    t.insert("system".into(), system.into());
    let mut bus = section(&mut t, "bus")?;
    bus.insert("backend".into(), addr.backend.as_str().into());
    match addr.backend {
        Backend::Tcp => {
            bus.insert("address".into(), addr.bus.clone().into());
        }
        Backend::Zenoh => {
            let ep = toml::Value::Array(vec![format!("tcp/{}", addr.bus).into()]);
            let mut z = toml::Table::new();
            z.insert("mode".into(), "client".into());
            z.insert("connect".into(), ep.clone());
            z.insert("listen".into(), toml::Value::Array(Vec::new()));
            z.insert("router".into(), true.into());
            z.insert("router_listen".into(), ep);
            z.insert("router_connect".into(), toml::Value::Array(Vec::new()));
            bus.insert("zenoh".into(), z.into());
        }
    }
    t.insert("bus".into(), bus.into());
    let mut web = section(&mut t, "web")?;
    web.insert("listen".into(), addr.web.clone().into());
    web.insert(
        "onboard_base_port".into(),
        (addr.onboard_base as i64).into(),
    );
    t.insert("web".into(), web.into());
    let mut sim = section(&mut t, "sim")?;
    if let Some(seed) = sc.seed {
        sim.insert("seed".into(), (seed as i64).into());
    }
    if let Some(p) = sc.people {
        sim.insert("people".into(), (p as i64).into());
    }
    t.insert("sim".into(), sim.into());
    if let Some(toml::Value::Array(robots)) = t.get_mut("robot") {
        for r in robots.iter_mut() {
            if let toml::Value::Table(r) = r {
                let id = r
                    .get("id")
                    .and_then(|v| v.as_str())
                    .unwrap_or("")
                    .to_string();
                if let Some(b) = sc.robot_battery.get(&id) {
                    r.insert("battery".into(), (*b).into());
                }
                if let Some(c) = sc.robot_battery_capacity.get(&id) {
                    r.insert("battery_capacity".into(), (*c).into());
                }
            }
        }
    }
    Ok(format!(
        "# Written by `umr scenario run` for scenario {:?} from {}.\n{}",
        sc.name,
        sc.config.display(),
        toml::to_string(&t)?
    ))
}

struct Launcher {
    child: tokio::process::Child,
}

impl Launcher {
    async fn stop(mut self) {
        if let Some(pid) = self.child.id() {
            // SAFETY: kill(2) on our own child.
            unsafe {
                libc::kill(pid as i32, libc::SIGTERM);
            }
        }
        if tokio::time::timeout(Duration::from_secs(30), self.child.wait())
            .await
            .is_err()
        {
            let _ = self.child.kill().await;
        }
    }
}

fn tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let v: Vec<&str> = text.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

/// Runs the scenario; the report is returned (and written to `OUT/report.json`), with its
/// pictures in OUT. An error means the run itself could not be made (the system did not come
/// up, the launcher died); failed expectations are in the report.
pub async fn run(sc: Scenario, opts: RunOptions) -> anyhow::Result<Report> {
    let wall0 = Instant::now();
    let rtf = opts.rtf.unwrap_or(sc.rtf);
    let cfg = umr_config::SystemConfig::load(&sc.config).map_err(|e| anyhow::anyhow!("{e}"))?;
    let backend = opts.backend.unwrap_or_else(|| Backend::of(&cfg));
    // Before anything is touched.
    backend.check_built()?;
    let out = &opts.out;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = out.canonicalize()?;
    let data = out.join("data");
    if data.exists() {
        std::fs::remove_dir_all(&data)
            .with_context(|| format!("cannot empty the old data folder {}", data.display()))?;
    }
    let building = umr_map::load(cfg.map_path()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let addr = Addresses {
        backend,
        bus: format!("127.0.0.1:{}", free_port()?),
        web: format!("127.0.0.1:{}", free_port()?),
        onboard_base: free_ports(sc.robots.len().max(1))?,
    };
    let cfg_path = out.join("config.toml");
    // The system comes up at real time (so that start-up takes little simulated time); the
    // scenario's rate is set once everything is up.
    std::fs::write(&cfg_path, derived_config(&sc, 1.0, &data, &addr)?)?;
    let log_path = out.join("launch.log");
    let log = std::fs::File::create(&log_path)?;
    let mut cmd = tokio::process::Command::new(&opts.umr);
    cmd.arg("launch")
        .arg(&cfg_path)
        .args(["--up-timeout", "120"])
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .kill_on_drop(true);
    // The launcher (and through it every agent) goes when we go.
    umr_launch::child::dies_with_parent(cmd.as_std_mut());
    let child = cmd
        .spawn()
        .with_context(|| format!("cannot start {}", opts.umr.display()))?;
    let mut launcher = Launcher { child };
    eprintln!(
        "scenario {}: launching the system (web http://{}/, bus {}, logs {})",
        sc.name,
        addr.web,
        addr.bus_endpoint(),
        data.join("logs").display()
    );
    // Up once the launcher has written its status (after every process came up).
    let up_deadline = Instant::now() + Duration::from_secs(300);
    loop {
        if let Some(status) = launcher.child.try_wait()? {
            bail!(
                "the launcher exited ({status}) before the system was up; its log ends:\n{}",
                tail(&log_path, 20)
            );
        }
        if data.join("launch.json").exists() {
            break;
        }
        if Instant::now() > up_deadline {
            launcher.stop().await;
            bail!(
                "the system did not come up within 5 minutes; the launcher's log ends:\n{}",
                tail(&log_path, 20)
            );
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let result = drive(
        &sc,
        &opts,
        rtf,
        &addr,
        &out,
        &building,
        &mut launcher,
        wall0,
    )
    .await;
    launcher.stop().await;
    let mut report = result?;
    write_outputs(&mut report, &building, &out)?;
    Ok(report)
}

/// Writes the report's pictures and `report.json` into `out`.
pub fn write_outputs(
    report: &mut Report,
    building: &umr_map::Building,
    out: &Path,
) -> anyhow::Result<()> {
    let mut rec = Recorder::default();
    for (robot, t) in &report.trajectory_data {
        rec.trajectories.insert(robot.clone(), t.clone());
    }
    for (floor, svg) in crate::figures::trajectories(building, &rec) {
        let p = out.join(format!("trajectories-floor-{floor}.svg"));
        std::fs::write(&p, svg)?;
        report.figures.push(p.display().to_string());
    }
    let nominal = umr_map::PlannerConfig::default().speed_m_s;
    match crate::figures::legs(&report.legs, nominal) {
        Ok(svg) => {
            let p = out.join("legs.svg");
            std::fs::write(&p, svg)?;
            report.figures.push(p.display().to_string());
        }
        Err(e) => eprintln!("scenario: cannot draw the legs figure: {e}"),
    }
    std::fs::write(out.join("report.json"), serde_json::to_vec_pretty(&report)?)?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
async fn drive(
    sc: &Scenario,
    opts: &RunOptions,
    rtf: f64,
    addr: &Addresses,
    out: &Path,
    building: &umr_map::Building,
    launcher: &mut Launcher,
    wall0: Instant,
) -> anyhow::Result<Report> {
    let _ = building;
    let endpoint = addr.bus_endpoint();
    let session = umr_bus::open(umr_bus::Config::connect(endpoint.clone()).name("scenario"))
        .await
        .with_context(|| format!("cannot connect to the system's bus at {endpoint}"))?;
    // Every watched key, merged into one stream (each subscriber forwards into the channel).
    let (tx, mut samples) = tokio::sync::mpsc::channel::<(String, Vec<u8>)>(16_384);
    let mut subscribers = Vec::new();
    for key in crate::record::WATCHED {
        let sub = session.declare_subscriber(key).capacity(8192).await?;
        let tx = tx.clone();
        subscribers.push(tokio::spawn(async move {
            while let Ok(s) = sub.recv_async().await {
                let item = (s.key_expr().as_str().to_string(), s.payload().to_vec());
                if tx.send(item).await.is_err() {
                    break;
                }
            }
        }));
    }
    drop(tx);

    // Log in every user who books.
    let mut client = http::Client::new(&addr.web);
    for u in &sc.users {
        client.login(u).await?;
    }

    // The owners of the bookings followed live open the Monitor page's feed, each with a login
    // of their own (as a second browser tab would).
    let followers = followers(sc);
    let (follow_tx, mut follow_rx) = tokio::sync::mpsc::channel::<Followed>(16_384);
    let mut follow_logs: BTreeMap<String, FollowLog> = BTreeMap::new();
    let mut follow_tasks = Vec::new();
    for u in &followers {
        follow_logs.insert(u.clone(), FollowLog::new(u));
        follow_tasks.push(tokio::spawn(follow(
            addr.web.clone(),
            u.clone(),
            follow_tx.clone(),
        )));
    }
    drop(follow_tx);
    let mut following = !followers.is_empty();
    // When the bus brought each robot state (to tell how late the feed brought it).
    let mut bus_states: std::collections::HashMap<(String, SimTime), Instant> = Default::default();

    let mut watch = Watch::default();
    watch.truth = following.then(Default::default);
    let set_rtf = umr_msgs::SimCommand::SetRtf { rtf };
    match ask(&session, keys::SIM_CONTROL, umr_msgs::encode(&set_rtf)).await {
        Ok(r) => watch.log += &format!("start: rtf {rtf}: {r}\n"),
        Err(e) => bail!("cannot set the sim's real-time factor to {rtf}: {e}"),
    }
    let mut director = Director::new(sc.clone());
    let mut booked: Vec<Option<BookResult>> = vec![None; sc.bookings.len()];
    let mut now = SimTime(0);
    let span_s = sc.end.secs_since(sc.start);
    let wall_timeout = opts
        .wall_timeout
        .unwrap_or_else(|| Duration::from_secs_f64(span_s / rtf * 3.0 + 180.0));
    let mut ending = Ending::default();
    let ended_why;
    let mut last_clock_wall = Instant::now();
    loop {
        tokio::select! {
            item = samples.recv() => {
                if let Some((key, payload)) = item {
                    if following && key.ends_with("/state") {
                        if let Ok(st) = umr_msgs::decode::<umr_msgs::RobotState>(&key, &payload) {
                            if bus_states.len() > 50_000 {
                                bus_states.retain(|_, at| at.elapsed() < Duration::from_secs(60));
                            }
                            bus_states.insert((st.robot, st.stamp), Instant::now());
                        }
                    }
                    if let Some(t) = watch.sample(now, &key, &payload, &mut director) {
                        now = t;
                        last_clock_wall = Instant::now();
                    }
                }
            }
            m = follow_rx.recv(), if following => match m {
                Some(Followed::Connected { user }) => {
                    if let Some(l) = follow_logs.get_mut(&user) {
                        l.connects += 1;
                    }
                    watch.log += &format!("{} {user} opens the Monitor feed\n", fmt(now));
                }
                Some(Followed::Event { user, event, data }) => {
                    let seen = follow_logs.get_mut(&user).and_then(|l| l.event(now, &event, &data));
                    if let Some(s) = seen {
                        // How long after the bus carried it, in simulated seconds.
                        if let Some(at) = bus_states.get(&(s.robot.clone(), s.stamp)) {
                            s.late_s = Some(at.elapsed().as_secs_f64() * rtf);
                        }
                    }
                }
                Some(Followed::Broke { user, why }) => {
                    watch.log += &format!("{} {user}'s Monitor feed: {why}\n", fmt(now));
                    if let Some(l) = follow_logs.get_mut(&user) {
                        l.errors.push(format!("{}: {why}", fmt(now)));
                    }
                }
                None => following = false,
            },
            st = launcher.child.wait() => {
                bail!("the launcher exited ({st:?}) during the run; its log ends:\n{}",
                    tail(&out.join("launch.log"), 20));
            }
            _ = tokio::time::sleep(Duration::from_millis(50)) => {}
        }
        if now == SimTime(0) {
            continue;
        }
        for action in director.poll(now) {
            let line = execute(
                &session,
                sc,
                &mut client,
                &mut director,
                &mut booked,
                now,
                action,
            )
            .await;
            eprintln!("  {}", line);
            watch.log += &format!("{line}\n");
        }
        if let Some(why) = ending.check(now, sc, &director, &watch) {
            ended_why = why;
            break;
        }
        if wall0.elapsed() > wall_timeout {
            ended_why = format!(
                "wall-clock limit {:.0} s reached",
                wall_timeout.as_secs_f64()
            );
            break;
        }
        if last_clock_wall.elapsed() > Duration::from_secs(60) {
            ended_why = "the sim clock stopped for 60 s".into();
            break;
        }
    }
    eprintln!("scenario {}: {ended_why} at {}", sc.name, fmt(now));
    watch.log += &format!("{} end: {ended_why}\n", fmt(now));
    for s in subscribers {
        s.abort();
    }
    for t in follow_tasks {
        t.abort();
    }
    for (u, l) in &follow_logs {
        std::fs::write(
            out.join(format!("followed-{u}.json")),
            serde_json::to_vec_pretty(l)?,
        )?;
    }

    // The final state of every booking, as their owners see it.
    let (finals, finals_read) = read_finals(&mut client, 10).await;
    let legs = read_legs(&session).await.unwrap_or_else(|e| {
        eprintln!("scenario: cannot read the navigation legs: {e}");
        Vec::new()
    });
    std::fs::write(out.join("events.log"), &watch.log)?;
    session.close().await;
    let mut report = report::build(report::Inputs {
        scenario: sc,
        mode: "processes",
        wall_s: wall0.elapsed().as_secs_f64(),
        booked: &booked,
        finals: &finals,
        finals_read,
        legs: &legs,
        record: &watch.record,
        prompts_seen: director.prompts_seen,
        prompts_answered: director.prompts_answered,
        follows: &follow_logs,
        truth: watch.truth.as_ref(),
    });
    report.ended = ended_why;
    report.rtf = rtf;
    report.bus = addr.backend.as_str().into();
    report.trajectory_data = std::mem::take(&mut watch.record.trajectories)
        .into_iter()
        .collect();
    Ok(report)
}

fn fmt(t: SimTime) -> String {
    umr_interface::timefmt::format_rfc3339(t)
}

/// What a user's Monitor feed brought.
enum Followed {
    Connected {
        user: String,
    },
    Event {
        user: String,
        event: String,
        data: String,
    },
    Broke {
        user: String,
        why: String,
    },
}

/// A user with the Monitor page open: logs in, reads `/api/events` and passes on each event;
/// opens it again (logging in again) when it breaks, as the page's `EventSource` does.
async fn follow(web: String, user: String, tx: tokio::sync::mpsc::Sender<Followed>) {
    loop {
        let mut client = http::Client::new(&web);
        let why = match client.login(&user).await {
            Err(e) => e.to_string(),
            Ok(()) => {
                let token = client.token(&user).unwrap_or_default().to_string();
                let (chunks_tx, mut chunks) = tokio::sync::mpsc::channel::<String>(1024);
                let web2 = web.clone();
                let reader = tokio::spawn(async move {
                    http::stream(&web2, "/api/events", &token, &chunks_tx).await
                });
                let mut parser = SseParser::default();
                let mut connected = false;
                while let Some(chunk) = chunks.recv().await {
                    if !connected {
                        connected = true;
                        let _ = tx.send(Followed::Connected { user: user.clone() }).await;
                    }
                    for (event, data) in parser.push(&chunk) {
                        let ev = Followed::Event {
                            user: user.clone(),
                            event,
                            data,
                        };
                        if tx.send(ev).await.is_err() {
                            reader.abort();
                            return;
                        }
                    }
                }
                match reader.await {
                    Ok(Ok(())) => "the stream ended".to_string(),
                    Ok(Err(e)) => e.to_string(),
                    Err(e) => e.to_string(),
                }
            }
        };
        if tx
            .send(Followed::Broke {
                user: user.clone(),
                why,
            })
            .await
            .is_err()
        {
            return;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
}

async fn read_legs(session: &Session) -> anyhow::Result<Vec<NavLeg>> {
    let key = keys::kbase(umr_msgs::kbase::LEGS_LIST);
    let replies = session
        .get(&key)
        .payload(serde_json::to_vec(&serde_json::json!({}))?)
        .timeout(Duration::from_secs(10))
        .await?;
    let mut legs = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(s) = r.into_result() {
            let reply: KbaseReply<Vec<NavLeg>> = umr_msgs::decode(&key, s.payload())?;
            legs = reply.into_result()?;
        }
    }
    legs.reverse(); // oldest first
    Ok(legs)
}

#[allow(clippy::too_many_arguments)]
async fn execute(
    session: &Session,
    sc: &Scenario,
    client: &mut http::Client,
    director: &mut Director,
    booked: &mut [Option<BookResult>],
    now: SimTime,
    action: Action,
) -> String {
    let at = fmt(now);
    match action {
        Action::Book(i) => {
            let b = &sc.bookings[i];
            let res = book_on_web(client, b, &at).await;
            director.booked(now, i, res.booking_id);
            let line = book_line(&at, b, &res);
            booked[i] = Some(res);
            line
        }
        Action::Cancel {
            label,
            user,
            booking_id,
        } => cancel_on_web(client, &label, &user, booking_id, &at).await,
        Action::Press { robot, press } => {
            let r = session
                .put(keys::robot_ui_press(&robot), umr_msgs::encode(&press))
                .await;
            format!(
                "{at} a person presses {:?} on {robot} (prompt {}){}",
                press.button,
                press.prompt_id,
                r.err().map(|e| format!(": {e}")).unwrap_or_default()
            )
        }
        Action::Sim(cmd) => {
            let what = format!("{cmd:?}");
            match ask(session, keys::SIM_CONTROL, umr_msgs::encode(&cmd)).await {
                Ok(body) => format!("{at} sim {what}: {body}"),
                Err(e) => format!("{at} sim {what}: {e}"),
            }
        }
        Action::Process(cmd) => {
            let what = format!("{cmd:?}");
            match ask(session, keys::LAUNCH_CONTROL, umr_msgs::encode(&cmd)).await {
                Ok(body) => format!("{at} launcher {what}: {body}"),
                Err(e) => format!("{at} launcher {what}: {e}"),
            }
        }
    }
}

/// The owners of the bookings followed live: each opens the Monitor page's feed, with a login
/// of their own (as a second browser tab would).
pub(crate) fn followers(sc: &Scenario) -> std::collections::BTreeSet<String> {
    sc.expects
        .iter()
        .filter(|x| x.followed_live)
        .filter_map(|x| sc.bookings.iter().find(|b| b.label == x.booking))
        .map(|b| b.user.clone())
        .collect()
}

/// Books `b` through the web API as its user, as the booking page's script does.
pub(crate) async fn book_on_web(
    client: &mut http::Client,
    b: &crate::file::Booking,
    at: &str,
) -> BookResult {
    let r = client
        .call(
            &b.user,
            "POST",
            "/api/bookings",
            Some(&b.request),
            Duration::from_secs(20),
        )
        .await;
    match r {
        Ok(r) => {
            let s = |k: &str| r.body[k].as_str().map(String::from);
            let result = match r.status {
                201 => "fits".to_string(),
                409 if r.body["error"] == "does_not_fit" => "does_not_fit".into(),
                400 => "refused".into(),
                other => format!("error: HTTP {other}"),
            };
            BookResult {
                result,
                http_status: r.status,
                booking_id: r.body["booking_id"].as_u64().filter(|_| r.status == 201),
                detail: s("detail").or_else(|| s("reason")),
                planned_robot: s("robot"),
                planned_start: s("start"),
                planned_end: s("end"),
                requested_at: at.to_string(),
            }
        }
        Err(e) => BookResult {
            result: format!("error: {e}"),
            http_status: 0,
            booking_id: None,
            detail: None,
            planned_robot: None,
            planned_start: None,
            planned_end: None,
            requested_at: at.to_string(),
        },
    }
}

/// The events-log line of a booking made.
pub(crate) fn book_line(at: &str, b: &crate::file::Booking, res: &BookResult) -> String {
    format!(
        "{at} book {} ({}) by {}: {}{}{}",
        b.label,
        b.request["kind"].as_str().unwrap_or("?"),
        b.user,
        res.result,
        res.booking_id
            .map(|id| format!(" #{id}"))
            .unwrap_or_default(),
        res.planned_robot
            .as_ref()
            .map(|r| format!(" on {r} at {}", res.planned_start.as_deref().unwrap_or("?")))
            .unwrap_or_else(|| res
                .detail
                .as_ref()
                .map(|d| format!(" ({d})"))
                .unwrap_or_default())
    )
}

/// Cancels a booking through the web API as its user (View Bookings' Cancel button).
pub(crate) async fn cancel_on_web(
    client: &mut http::Client,
    label: &str,
    user: &str,
    booking_id: Option<u64>,
    at: &str,
) -> String {
    let Some(id) = booking_id else {
        return format!("{at} cancel {label}: it was never accepted; nothing to cancel");
    };
    match client
        .call(
            user,
            "DELETE",
            &format!("/api/bookings/{id}"),
            None,
            Duration::from_secs(20),
        )
        .await
    {
        Ok(r) => format!("{at} cancel {label} (#{id}): HTTP {} {}", r.status, r.body),
        Err(e) => format!("{at} cancel {label} (#{id}): {e}"),
    }
}

/// Every booking as its owner sees it on View Bookings (`GET /api/bookings`), for each user
/// the client has logged in; `false` when some user's could not be read in `attempts` tries.
pub(crate) async fn read_finals(
    client: &mut http::Client,
    attempts: usize,
) -> (BTreeMap<u64, FinalBooking>, bool) {
    let mut finals = BTreeMap::new();
    let mut finals_read = true;
    for u in client.users() {
        let mut got = None;
        for i in 0..attempts {
            if i > 0 {
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
            match client
                .call(&u, "GET", "/api/bookings", None, Duration::from_secs(10))
                .await
            {
                Ok(r) if r.status == 200 => {
                    got = Some(r.body);
                    break;
                }
                Ok(r) => eprintln!("scenario: {u}'s bookings: HTTP {} {}", r.status, r.body),
                Err(e) => eprintln!("scenario: {u}'s bookings: {e}"),
            }
        }
        match got {
            Some(body) => {
                for b in body["bookings"].as_array().cloned().unwrap_or_default() {
                    if let Ok(f) = serde_json::from_value::<FinalBooking>(b) {
                        finals.insert(f.id, f);
                    }
                }
            }
            None => {
                finals_read = false;
                eprintln!("scenario: cannot read {u}'s bookings at the end");
            }
        }
    }
    (finals, finals_read)
}

/// One `get`; the first reply's payload as text.
async fn ask(session: &Session, key: &str, payload: Vec<u8>) -> anyhow::Result<String> {
    let replies = session
        .get(key)
        .payload(payload)
        .timeout(Duration::from_secs(10))
        .await?;
    let mut out = None;
    while let Ok(r) = replies.recv_async().await {
        if out.is_none() {
            out = Some(match r.into_result() {
                Ok(s) => String::from_utf8_lossy(s.payload()).into_owned(),
                Err(e) => format!("error: {}", String::from_utf8_lossy(e.payload())),
            });
        }
    }
    out.ok_or_else(|| anyhow::anyhow!("no answer on {key}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn alice_water() -> Scenario {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        crate::load(&root.join("scenarios/alice-water.toml")).expect("alice-water loads")
    }

    fn addresses(backend: Backend) -> Addresses {
        Addresses {
            backend,
            bus: "127.0.0.1:17001".into(),
            web: "127.0.0.1:17002".into(),
            onboard_base: 17010,
        }
    }

    #[test]
    fn the_derived_config_puts_the_bus_on_the_run_s_port() {
        let sc = alice_water();
        let data = Path::new("/tmp/umr-run-test-data");
        let text = derived_config(&sc, 1.0, data, &addresses(Backend::Tcp)).unwrap();
        let cfg = umr_config::SystemConfig::parse(&text, &sc.config).unwrap();
        assert!(!cfg.bus.is_zenoh());
        assert_eq!(cfg.bus.endpoint(), "127.0.0.1:17001");
        assert_eq!(addresses(Backend::Tcp).bus_endpoint(), "127.0.0.1:17001");
        assert_eq!(cfg.web.listen, "127.0.0.1:17002");
        assert_eq!(cfg.web.onboard_base_port, 17010);
    }

    #[test]
    fn on_zenoh_every_agent_is_a_client_of_the_launcher_s_router_on_the_run_s_port() {
        let sc = alice_water();
        let data = Path::new("/tmp/umr-run-test-data");
        let addr = addresses(Backend::Zenoh);
        let text = derived_config(&sc, 1.0, data, &addr).unwrap();
        let t: toml::Table = toml::from_str(&text).unwrap();
        let bus = t["bus"].as_table().unwrap();
        assert_eq!(bus["backend"].as_str(), Some("zenoh"));
        let z = bus["zenoh"].as_table().unwrap();
        assert_eq!(z["mode"].as_str(), Some("client"));
        assert_eq!(z["router"].as_bool(), Some(true));
        for key in ["connect", "router_listen"] {
            assert_eq!(
                z[key].as_array().unwrap(),
                &vec![toml::Value::from("tcp/127.0.0.1:17001")],
                "{key}"
            );
        }
        assert_eq!(addr.bus_endpoint(), "zenoh:tcp/127.0.0.1:17001");
        match (
            umr_config::SystemConfig::parse(&text, &sc.config),
            umr_bus::ZENOH_BUILT,
        ) {
            (Ok(cfg), true) => {
                assert_eq!(
                    cfg.bus.endpoint(),
                    "zenoh:client;connect=tcp/127.0.0.1:17001"
                );
                assert_eq!(cfg.bus.zenoh.router_listen, ["tcp/127.0.0.1:17001"]);
            }
            (Err(e), false) => assert!(e.to_string().contains("`zenoh` feature"), "{e}"),
            (result, built) => panic!("zenoh built: {built}, but parsing gave {result:?}"),
        }
    }

    /// The whole derived config of a scenario that sets batteries, on each backend, pinned (the
    /// repository's folder written ROOT).
    #[test]
    fn the_derived_config_is_pinned() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let sc = crate::load(&root.join("scenarios/low-battery.toml")).expect("low-battery loads");
        assert!(!sc.robot_battery.is_empty());
        let data = Path::new("/tmp/umr-run-test-data");
        let root = root.canonicalize().unwrap().display().to_string();
        let mut got = String::new();
        for backend in [Backend::Tcp, Backend::Zenoh] {
            let text = derived_config(&sc, 2.5, data, &addresses(backend)).unwrap();
            got += &text.replace(&root, "ROOT");
        }
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("src/run/testdata/derived-low-battery.toml");
        if std::env::var_os("UMR_PIN_WRITE").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &got).unwrap();
        }
        let want = std::fs::read_to_string(&path).unwrap();
        assert!(got == want, "the derived config changed; got:\n{got}");
    }

    #[test]
    fn the_zenoh_backend_is_refused_clearly_where_it_is_not_built() {
        assert!(Backend::Tcp.check_built().is_ok());
        match (Backend::Zenoh.check_built(), umr_bus::ZENOH_BUILT) {
            (Ok(()), true) => {}
            (Err(e), false) => {
                let text = e.to_string();
                assert!(text.contains("`zenoh` feature"), "{text}");
                assert!(text.contains("--features zenoh"), "{text}");
            }
            (result, built) => panic!("zenoh built: {built}, but the check gave {result:?}"),
        }
    }

    #[test]
    fn ports_are_picked_free_and_outside_the_ephemeral_range() {
        let (lo, hi) = unassigned_range();
        assert!(lo >= 1024 && lo < hi, "{lo}..{hi}");
        let base = free_ports(3).unwrap();
        assert!((lo..=hi).contains(&base), "{base} outside {lo}..{hi}");
        for i in 0..3 {
            TcpListener::bind(("127.0.0.1", base + i)).expect("still free");
        }
        if let Ok(s) = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range") {
            let v: Vec<u16> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
            assert!(
                base + 2 < v[0] || base > v[1],
                "{base} in the ephemeral {v:?}"
            );
        }
    }
}
