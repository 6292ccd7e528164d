//! The launcher's runtime: it carries out the [`Supervisor`]'s decisions on real processes.
//! A launch is four steps: prepare (checks, the data and log folders, the first launch's
//! accounts), start every process in order (each once the previous is up), supervise until
//! asked to stop (restarts, control commands, liveliness), and stop (ask each to stop, then
//! kill what is left after the grace period).

use std::future::Future;
use std::path::PathBuf;
use std::pin::Pin;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use tokio::sync::mpsc;
use umr_config::SystemConfig;
use umr_msgs::keys;

use crate::ports::{self, OnboardPorts};
use crate::processes::{Ended, Processes};
use crate::spawn::{children, log_path, Spawner};
use crate::status::STATUS_FILE;
use crate::supervisor::{Action, Limits, State, Supervisor};
use crate::{accounts, bus, control, preflight, status};

/// What `umr launch` was asked for.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// The config file as given (passed on to every agent).
    pub config: PathBuf,
    /// That config, loaded, with the command line's overrides applied.
    pub cfg: SystemConfig,
    /// The overrides as command-line arguments, for every agent.
    pub override_args: Vec<String>,
    /// How long each process may take to come up.
    pub up_timeout: Duration,
    /// Where the onboard screens are served.
    pub onboard: OnboardPorts,
}

/// Runs the system until `stop` completes (Ctrl-C, SIGTERM) or a process fails to come up;
/// fails (before anything starts) when a check fails.
pub async fn run(
    mut opts: LaunchOptions,
    stop: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<ExitCode> {
    ports::settle_onboard_ports(&mut opts.cfg, opts.onboard)?;
    preflight::preflight(&opts.cfg)?;
    let mut launch = Launch::prepare(opts, Box::pin(stop))?;
    // On the Zenoh backend, the router runs here, in-process, before any agent.
    // (It stays up until the end, after every agent stopped.)
    let _zenoh_router = bus::start_zenoh_router(&launch.cfg).await?;
    launch.open_zenoh_session().await?;
    let failed_start = launch.start_in_order().await?;
    match &failed_start {
        Some(why) => eprintln!("launch: {why}; stopping everything"),
        None => {
            launch.announce();
            launch.supervise().await;
        }
    }
    println!("stopping…");
    launch.session = None;
    launch.stop_all().await;
    println!("stopped.");
    Ok(if failed_start.is_some() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// What wakes the launcher up while it supervises.
enum Event {
    Stop,
    Ended(Ended),
    Control(umr_bus::Query),
    Alive(umr_bus::Sample),
    Waited,
}

/// A launch under way.
struct Launch {
    cfg: SystemConfig,
    sup: Supervisor,
    procs: Processes,
    ended: mpsc::UnboundedReceiver<Ended>,
    spawner: Spawner,
    /// The launcher's session on the bus, once there is a bus to be on.
    session: Option<umr_bus::Session>,
    started: Instant,
    up_timeout: Duration,
    status_path: PathBuf,
    stop: Pin<Box<dyn Future<Output = ()> + Send>>,
}

impl Launch {
    /// The data and log folders, the first launch's accounts, and nothing started yet.
    fn prepare(
        opts: LaunchOptions,
        stop: Pin<Box<dyn Future<Output = ()> + Send>>,
    ) -> anyhow::Result<Launch> {
        let cfg = opts.cfg;
        let data = cfg.data_dir();
        let logs = data.join("logs");
        std::fs::create_dir_all(&logs)
            .with_context(|| format!("cannot create {}", logs.display()))?;
        accounts::first_launch_accounts(&cfg)?;
        let spawner = Spawner {
            exe: std::env::current_exe().context("cannot find the umr binary")?,
            config: opts.config,
            override_args: opts.override_args,
            env: vec![
                (umr_bus::ROUTER_ENV.into(), cfg.bus.endpoint()),
                (
                    umr_config::ONBOARD_BASE_ENV.into(),
                    cfg.web.onboard_base_port.to_string(),
                ),
            ],
            bus_address: cfg.bus.address.clone(),
            logs,
        };
        let specs = children(&cfg);
        let (procs, ended) = Processes::new(specs.len());
        Ok(Launch {
            sup: Supervisor::new(specs, Limits::default()),
            procs,
            ended,
            spawner,
            session: None,
            started: Instant::now(),
            up_timeout: opts.up_timeout,
            status_path: data.join(STATUS_FILE),
            stop,
            cfg,
        })
    }

    /// Time since the launch, as the supervisor counts it.
    fn now(&self) -> Duration {
        self.started.elapsed()
    }

    /// On the Zenoh backend there is a bus before any process: the launcher joins it first.
    async fn open_zenoh_session(&mut self) -> anyhow::Result<()> {
        if self.cfg.bus.is_zenoh() {
            let s = bus::open(&self.cfg).await.with_context(|| {
                format!("launch: cannot open the bus {}", self.cfg.bus.endpoint())
            })?;
            self.session = Some(s);
        }
        Ok(())
    }

    fn spawn(&mut self, i: usize) -> anyhow::Result<()> {
        let child = self.spawner.spawn(self.sup.spec(i))?;
        self.procs.started(i, child);
        Ok(())
    }

    /// Once the system runs, a process that cannot be started again is told, not fatal.
    fn spawn_or_report(&mut self, i: usize) {
        if let Err(e) = self.spawn(i) {
            eprintln!("launch: {e:#}");
        }
    }

    /// Takes note of an exit; `false` for an exit of a run already replaced.
    fn on_ended(&mut self, e: Ended) -> bool {
        if !self.procs.ended(&e) {
            return false;
        }
        for a in self.sup.exited(e.index, e.exit, self.now()) {
            if let Action::Report(r) = a {
                eprintln!("launch: {r}");
            }
        }
        true
    }

    fn write_status(&self) {
        let st = status::snapshot(
            &self.sup,
            &self.procs,
            &self.spawner.logs,
            &self.cfg.web.listen,
            &self.cfg.bus.endpoint(),
            self.onboard_urls(),
        );
        status::write(&self.status_path, &st);
    }

    /// How long until the supervisor has something to do (`idle` when nothing is due).
    fn until_next_deadline(&self, idle: Duration) -> Duration {
        self.sup
            .next_deadline()
            .map(|d| d.saturating_sub(self.now()))
            .unwrap_or(idle)
    }
}

/// Starting: every process in order, each once the previous is up.
impl Launch {
    /// Why the start failed, if it did (a process exited or did not come up in time, or the
    /// launcher was asked to stop); an error when a process could not be started at all.
    async fn start_in_order(&mut self) -> anyhow::Result<Option<String>> {
        for i in 0..self.sup.len() {
            if let Some(why) = self.start_one(i).await? {
                return Ok(Some(why));
            }
        }
        Ok(None)
    }

    async fn start_one(&mut self, i: usize) -> anyhow::Result<Option<String>> {
        let actions = self.sup.start(i, self.now());
        self.spawn_each(actions)?;
        let deadline = Instant::now() + self.up_timeout;
        loop {
            if self.came_up(i).await {
                self.sup.alive(i, self.now());
                println!("  up: {}", self.sup.spec(i).label());
                return Ok(None);
            }
            if let Some(why) = self.wait_while_starting(i).await {
                return Ok(Some(why));
            }
            let due = self.sup.tick(self.now());
            self.spawn_each(due)?;
            if Instant::now() > deadline {
                return Ok(Some(format!(
                    "{} did not come up within {:.0} s; see {}",
                    self.sup.spec(i).label(),
                    self.up_timeout.as_secs_f64(),
                    self.log_of(i).display()
                )));
            }
        }
    }

    fn spawn_each(&mut self, actions: Vec<Action>) -> anyhow::Result<()> {
        for a in actions {
            if let Action::Spawn(j) = a {
                self.spawn(j)?;
            }
        }
        Ok(())
    }

    /// Whether process `i` is up: our router once the launcher can connect to it (its
    /// session is then the launcher's), an agent once its liveliness token is on the bus.
    async fn came_up(&mut self, i: usize) -> bool {
        if self.sup.spec(i).agent == "router" {
            match bus::open(&self.cfg).await {
                Ok(s) => {
                    self.session = Some(s);
                    true
                }
                Err(_) => false,
            }
        } else {
            bus::is_alive(self.session.as_ref(), self.sup.spec(i)).await
        }
    }

    /// Waits a little for process `i`, taking note of exits; why the start failed, if it did.
    async fn wait_while_starting(&mut self, i: usize) -> Option<String> {
        let ended = tokio::select! {
            _ = &mut self.stop => return Some("stopped while starting".to_string()),
            Some(e) = self.ended.recv() => e,
            _ = tokio::time::sleep(Duration::from_millis(200)) => return None,
        };
        let current = self.on_ended(ended);
        if current && ended.index == i && matches!(self.sup.state(i), State::Exited { .. }) {
            return Some(format!(
                "{} exited ({}) while starting; see {}",
                self.sup.spec(i).label(),
                ended.exit,
                self.log_of(i).display()
            ));
        }
        None
    }

    fn log_of(&self, i: usize) -> PathBuf {
        log_path(&self.spawner.logs, self.sup.spec(i))
    }

    /// Everything is up: the table, where the web UI is, and the first status file.
    fn announce(&self) {
        print!(
            "\n{}",
            status::table(&self.sup, &self.procs, &self.spawner.logs)
        );
        println!(
            "\nUMR is running. Web UI: http://{}/   (Ctrl-C stops everything)",
            self.cfg.web.listen
        );
        println!("Onboard screens: {}", self.onboard_urls().join(", "));
        self.write_status();
    }

    /// Each robot's onboard screen: `ROBOT http://HOST:PORT/`.
    fn onboard_urls(&self) -> Vec<String> {
        let robots = self.cfg.robots.iter();
        robots
            .zip(ports::onboard_screens(&self.cfg))
            .map(|(r, addr)| format!("{} http://{addr}/", r.id))
            .collect()
    }
}

/// Supervising: restarts, control commands and liveliness, until asked to stop.
impl Launch {
    async fn supervise(&mut self) {
        let alive = self.declare_alive_subscriber().await;
        let control = self.declare_control().await;
        loop {
            match self.next_event(alive.as_ref(), control.as_ref()).await {
                Event::Stop => break,
                Event::Control(q) => self.on_control(q).await,
                Event::Ended(e) => {
                    if self.on_ended(e) {
                        self.write_status();
                    }
                }
                Event::Alive(s) => self.on_alive(&s),
                Event::Waited => {}
            }
            self.restart_due();
            self.reconnect_to_router().await;
        }
    }

    /// Liveliness of every agent (with history: the tokens already up), to see restarts up.
    async fn declare_alive_subscriber(&self) -> Option<umr_bus::Subscriber> {
        let s = self.session.as_ref()?;
        s.liveliness()
            .declare_subscriber(keys::ALL_ALIVE)
            .history(true)
            .await
            .ok()
    }

    async fn declare_control(&self) -> Option<umr_bus::Queryable> {
        let s = self.session.as_ref()?;
        s.declare_queryable(keys::LAUNCH_CONTROL).await.ok()
    }

    async fn next_event(
        &mut self,
        alive: Option<&umr_bus::Subscriber>,
        control: Option<&umr_bus::Queryable>,
    ) -> Event {
        let wait = self.until_next_deadline(Duration::from_secs(3600));
        tokio::select! {
            _ = &mut self.stop => Event::Stop,
            q = async { match control { Some(c) => c.recv_async().await.ok(), None => std::future::pending().await } } => {
                q.map_or(Event::Waited, Event::Control)
            }
            Some(e) = self.ended.recv() => Event::Ended(e),
            s = async { match alive { Some(sub) => sub.recv_async().await.ok(), None => std::future::pending().await } } => {
                s.map_or(Event::Waited, Event::Alive)
            }
            _ = tokio::time::sleep(wait) => Event::Waited,
        }
    }

    /// Answers a control command, then carries it out.
    async fn on_control(&mut self, q: umr_bus::Query) {
        let body = q.payload().map(|b| b.to_vec()).unwrap_or_default();
        let now = self.now();
        let (reply, after) = control::answer(&mut self.sup, &self.procs, &body, now);
        let _ = q
            .reply(keys::LAUNCH_CONTROL, umr_msgs::encode(&reply))
            .await;
        drop(q);
        for a in after {
            match a {
                Action::Spawn(j) => self.spawn_or_report(j),
                Action::Terminate(j) => self.procs.signal(j, libc::SIGTERM),
                Action::Kill(j) => {
                    // Give the reply a moment to leave before a killed router takes the
                    // connection with it.
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    self.procs.signal(j, libc::SIGKILL);
                }
                Action::Report(r) => eprintln!("launch: {r}"),
            }
        }
        self.write_status();
    }

    /// A liveliness token appeared: the process it names is up (again).
    fn on_alive(&mut self, s: &umr_bus::Sample) {
        if s.kind() != umr_bus::SampleKind::Put {
            return;
        }
        let key = s.key_expr().as_str();
        if let Some(i) = (0..self.sup.len()).find(|&i| bus::alive_key(self.sup.spec(i)) == key) {
            self.sup.alive(i, self.now());
            self.write_status();
        }
    }

    /// Restarts whose back-off is over.
    fn restart_due(&mut self) {
        for a in self.sup.tick(self.now()) {
            if let Action::Spawn(j) = a {
                self.spawn_or_report(j);
            }
        }
    }

    /// Without a session while our router runs (it was restarted), the launcher connects
    /// again.
    async fn reconnect_to_router(&mut self) {
        let has_router = !self.sup.is_empty() && self.sup.spec(0).agent == "router";
        if has_router && self.session.is_none() {
            self.session = umr_bus::open(umr_bus::Config::connect(self.cfg.bus.endpoint()))
                .await
                .ok();
        }
    }
}

/// Stopping: each process is asked to stop (last started first), then killed after the
/// grace period.
impl Launch {
    async fn stop_all(&mut self) {
        for a in self.sup.stop_all(self.now()) {
            if let Action::Terminate(i) = a {
                self.procs.signal(i, libc::SIGTERM);
            }
        }
        while !self.sup.all_ended() {
            let wait = self.until_next_deadline(Duration::from_millis(100));
            let ended = tokio::select! {
                Some(e) = self.ended.recv() => Some(e),
                _ = tokio::time::sleep(wait) => None,
            };
            if let Some(e) = ended {
                self.on_ended(e);
            }
            self.kill_overdue();
        }
        self.write_status();
    }

    /// Kills what did not stop within the grace period.
    fn kill_overdue(&mut self) {
        for a in self.sup.tick(self.now()) {
            if let Action::Kill(i) = a {
                eprintln!(
                    "launch: {} did not stop in time; killing it",
                    self.sup.spec(i).label()
                );
                self.procs.signal(i, libc::SIGKILL);
            }
        }
    }
}
