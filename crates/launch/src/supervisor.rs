//! Supervision decisions with no I/O: the runtime reports what happened (a child started,
//! exited, announced itself alive; time passed; stop was asked) and executes the returned
//! [`Action`]s. Time is a `Duration` since the launcher started, passed in.

use std::time::Duration;

use umr_config::RestartPolicy;

/// One supervised process.
#[derive(Debug, Clone, PartialEq)]
pub struct ChildSpec {
    /// The agent (`navigation`) and its instance (`cobot1`, or `main`).
    pub agent: String,
    pub instance: String,
    pub restart: RestartPolicy,
}

impl ChildSpec {
    pub fn label(&self) -> String {
        if self.instance == "main" {
            self.agent.clone()
        } else {
            format!("{}/{}", self.agent, self.instance)
        }
    }
}

/// How restarts are paced and capped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// The first restart waits this long; each further one twice as long, up to `backoff_max`.
    pub backoff_first: Duration,
    pub backoff_max: Duration,
    /// More than this many restarts within `window` and the supervisor gives up on the child.
    pub max_restarts: usize,
    pub window: Duration,
    /// How long a child asked to stop may take before it is killed.
    pub grace: Duration,
    /// A child running this long without failing has its back-off reset.
    pub healthy_after: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            backoff_first: Duration::from_millis(500),
            backoff_max: Duration::from_secs(30),
            max_restarts: 5,
            window: Duration::from_secs(60),
            grace: Duration::from_secs(5),
            healthy_after: Duration::from_secs(30),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum State {
    /// Not started yet.
    Pending,
    /// Started, not yet announced alive.
    Starting { since: Duration },
    /// Its liveliness token is up.
    Up { since: Duration },
    /// Exited; restarts at `at`.
    Backoff { at: Duration, last_exit: Exit },
    /// Exited and will not be restarted.
    Exited { exit: Exit, gave_up: bool },
    /// Asked to stop; killed at `deadline` if still running.
    Stopping { deadline: Duration },
}

/// How a child process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Exited with this code.
    Code(i32),
    /// Ended by a signal.
    Signal(i32),
}

impl Exit {
    pub fn success(self) -> bool {
        self == Exit::Code(0)
    }
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Exit::Code(c) => write!(f, "exit code {c}"),
            Exit::Signal(s) => write!(f, "signal {s}"),
        }
    }
}

/// What the runtime must do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Start child `i` (again).
    Spawn(usize),
    /// Ask child `i` to stop (SIGTERM).
    Terminate(usize),
    /// Kill child `i` (SIGKILL).
    Kill(usize),
    /// Tell the user something.
    Report(String),
}

#[derive(Debug, Clone)]
struct Child {
    spec: ChildSpec,
    state: State,
    /// Times of past restarts (within the window).
    restarts: Vec<Duration>,
    /// Consecutive failures, for the back-off.
    failures: u32,
    /// Whether the process is running now.
    running: bool,
}

#[derive(Debug, Clone)]
pub struct Supervisor {
    limits: Limits,
    children: Vec<Child>,
    stopping: bool,
}

impl Supervisor {
    pub fn new(specs: Vec<ChildSpec>, limits: Limits) -> Self {
        Supervisor {
            limits,
            children: specs
                .into_iter()
                .map(|spec| Child {
                    spec,
                    state: State::Pending,
                    restarts: Vec::new(),
                    failures: 0,
                    running: false,
                })
                .collect(),
            stopping: false,
        }
    }

    pub fn len(&self) -> usize {
        self.children.len()
    }

    pub fn is_empty(&self) -> bool {
        self.children.is_empty()
    }

    pub fn spec(&self, i: usize) -> &ChildSpec {
        &self.children[i].spec
    }

    pub fn state(&self, i: usize) -> &State {
        &self.children[i].state
    }

    pub fn restarts(&self, i: usize) -> usize {
        self.children[i].restarts.len()
    }

    /// Starts child `i` now (the launcher starts them in order, waiting for each to come up).
    pub fn start(&mut self, i: usize, now: Duration) -> Vec<Action> {
        if self.stopping {
            return vec![];
        }
        let c = &mut self.children[i];
        c.state = State::Starting { since: now };
        c.running = true;
        vec![Action::Spawn(i)]
    }

    /// Child `i`'s liveliness token appeared.
    pub fn alive(&mut self, i: usize, now: Duration) {
        let c = &mut self.children[i];
        if matches!(c.state, State::Starting { .. }) {
            c.state = State::Up { since: now };
        }
    }

    /// Whether child `i` is up.
    pub fn is_up(&self, i: usize) -> bool {
        matches!(self.children[i].state, State::Up { .. })
    }

    /// Child `i` exited.
    pub fn exited(&mut self, i: usize, exit: Exit, now: Duration) -> Vec<Action> {
        let limits = self.limits;
        let stopping = self.stopping;
        let c = &mut self.children[i];
        c.running = false;
        let label = c.spec.label();
        if stopping || matches!(c.state, State::Stopping { .. }) {
            c.state = State::Exited {
                exit,
                gave_up: false,
            };
            return vec![];
        }
        // A child that ran healthily for a while starts its back-off afresh.
        let ran_for = match c.state {
            State::Up { since } | State::Starting { since } => now.saturating_sub(since),
            _ => Duration::ZERO,
        };
        if ran_for >= limits.healthy_after {
            c.failures = 0;
        }
        let restart = match c.spec.restart {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => !exit.success(),
            RestartPolicy::Always => true,
        };
        if !restart {
            c.state = State::Exited {
                exit,
                gave_up: false,
            };
            return vec![Action::Report(format!(
                "{label} exited ({exit}); not restarted"
            ))];
        }
        c.restarts
            .retain(|t| now.saturating_sub(*t) < limits.window);
        if c.restarts.len() >= limits.max_restarts {
            c.state = State::Exited {
                exit,
                gave_up: true,
            };
            return vec![Action::Report(format!(
                "{label} exited ({exit}) {} times within {:?}; giving up on it",
                limits.max_restarts + 1,
                limits.window
            ))];
        }
        let backoff = limits
            .backoff_first
            .saturating_mul(2u32.saturating_pow(c.failures))
            .min(limits.backoff_max);
        c.failures += 1;
        c.state = State::Backoff {
            at: now + backoff,
            last_exit: exit,
        };
        vec![Action::Report(format!(
            "{label} exited ({exit}); restarting in {:.1} s",
            backoff.as_secs_f64()
        ))]
    }

    /// Time passed: restarts that are due, kills whose grace ran out.
    pub fn tick(&mut self, now: Duration) -> Vec<Action> {
        let mut actions = Vec::new();
        for (i, c) in self.children.iter_mut().enumerate() {
            match c.state {
                State::Backoff { at, .. } if now >= at && !self.stopping => {
                    c.restarts.push(now);
                    c.state = State::Starting { since: now };
                    c.running = true;
                    actions.push(Action::Spawn(i));
                }
                State::Stopping { deadline } if now >= deadline && c.running => {
                    actions.push(Action::Kill(i));
                    // Killed for good: the next exit report ends it.
                    c.state = State::Stopping {
                        deadline: Duration::MAX,
                    };
                }
                _ => {}
            }
        }
        actions
    }

    /// The earliest time [`Supervisor::tick`] has something to do.
    pub fn next_deadline(&self) -> Option<Duration> {
        self.children
            .iter()
            .filter_map(|c| match c.state {
                State::Backoff { at, .. } => Some(at),
                State::Stopping { deadline } if c.running && deadline != Duration::MAX => {
                    Some(deadline)
                }
                _ => None,
            })
            .min()
    }

    /// Stop everything: running children are asked to stop (in reverse start order), then
    /// killed after the grace period; nothing is restarted any more.
    pub fn stop_all(&mut self, now: Duration) -> Vec<Action> {
        self.stopping = true;
        let grace = self.limits.grace;
        let mut actions = Vec::new();
        for (i, c) in self.children.iter_mut().enumerate().rev() {
            if c.running {
                c.state = State::Stopping {
                    deadline: now + grace,
                };
                actions.push(Action::Terminate(i));
            } else if !matches!(c.state, State::Exited { .. }) {
                c.state = State::Exited {
                    exit: Exit::Code(0),
                    gave_up: false,
                };
            }
        }
        actions
    }

    /// Stop child `i` alone and keep it stopped (an operator's or a scenario's `stop`): it is
    /// asked to stop, killed after the grace period, and not restarted until
    /// [`Supervisor::start_again`].
    pub fn stop_one(&mut self, i: usize, now: Duration) -> Vec<Action> {
        let grace = self.limits.grace;
        let c = &mut self.children[i];
        if c.running {
            c.state = State::Stopping {
                deadline: now + grace,
            };
            vec![Action::Terminate(i)]
        } else {
            if !matches!(c.state, State::Exited { .. }) {
                c.state = State::Exited {
                    exit: Exit::Code(0),
                    gave_up: false,
                };
            }
            vec![]
        }
    }

    /// Start child `i` again after it stopped, was stopped, or was given up on; `false` (and
    /// nothing done) when it is running or about to restart anyway.
    pub fn start_again(&mut self, i: usize, now: Duration) -> Option<Vec<Action>> {
        let c = &mut self.children[i];
        if c.running || self.stopping || !matches!(c.state, State::Exited { .. }) {
            return None;
        }
        c.failures = 0;
        c.restarts.clear();
        Some(self.start(i, now))
    }

    /// The child whose label ([`ChildSpec::label`]) is `label`.
    pub fn find(&self, label: &str) -> Option<usize> {
        self.children.iter().position(|c| c.spec.label() == label)
    }

    /// Whether every child has ended (after [`Supervisor::stop_all`]).
    pub fn all_ended(&self) -> bool {
        self.children.iter().all(|c| !c.running)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_child_stopped_stays_stopped_until_started_again() {
        let mut sv = sup(RestartPolicy::Always);
        sv.start(0, s(0));
        sv.alive(0, s(100));
        assert_eq!(sv.find("scheduling"), Some(0));
        assert_eq!(sv.stop_one(0, s(1000)), vec![Action::Terminate(0)]);
        assert!(sv.exited(0, Exit::Signal(15), s(1200)).is_empty());
        assert!(
            sv.tick(s(60_000)).is_empty(),
            "a stopped child is not restarted"
        );
        assert!(matches!(sv.state(0), State::Exited { .. }));
        assert_eq!(sv.start_again(0, s(61_000)), Some(vec![Action::Spawn(0)]));
        assert_eq!(sv.start_again(0, s(61_001)), None, "already running");
    }

    #[test]
    fn a_stopped_child_that_ignores_sigterm_is_killed() {
        let mut sv = sup(RestartPolicy::Always);
        sv.start(0, s(0));
        sv.stop_one(0, s(0));
        assert_eq!(sv.tick(s(10_000)), vec![Action::Kill(0)]);
    }

    fn s(ms: u64) -> Duration {
        Duration::from_millis(ms)
    }

    fn sup(policy: RestartPolicy) -> Supervisor {
        Supervisor::new(
            vec![ChildSpec {
                agent: "scheduling".into(),
                instance: "main".into(),
                restart: policy,
            }],
            Limits::default(),
        )
    }

    #[test]
    fn on_failure_restarts_failures_only_with_growing_backoff() {
        let mut sv = sup(RestartPolicy::OnFailure);
        assert_eq!(sv.start(0, s(0)), vec![Action::Spawn(0)]);
        sv.alive(0, s(100));
        assert!(sv.is_up(0));
        sv.exited(0, Exit::Signal(9), s(1_000));
        assert_eq!(sv.next_deadline(), Some(s(1_500)));
        assert!(sv.tick(s(1_499)).is_empty());
        assert_eq!(sv.tick(s(1_500)), vec![Action::Spawn(0)]);
        sv.exited(0, Exit::Code(1), s(2_000));
        // Second consecutive failure: twice the wait.
        assert_eq!(sv.next_deadline(), Some(s(3_000)));
        assert_eq!(sv.tick(s(3_000)), vec![Action::Spawn(0)]);
        // A clean exit is not restarted under on-failure.
        sv.exited(0, Exit::Code(0), s(4_000));
        assert!(matches!(sv.state(0), State::Exited { gave_up: false, .. }));
        assert_eq!(sv.next_deadline(), None);
        assert_eq!(sv.restarts(0), 2);
    }

    #[test]
    fn never_is_never_restarted_and_always_is_even_after_success() {
        let mut sv = sup(RestartPolicy::Never);
        sv.start(0, s(0));
        sv.exited(0, Exit::Code(3), s(10));
        assert!(sv.tick(s(100_000)).is_empty());
        let mut sv = sup(RestartPolicy::Always);
        sv.start(0, s(0));
        sv.exited(0, Exit::Code(0), s(10));
        assert_eq!(sv.tick(s(10_000)), vec![Action::Spawn(0)]);
    }

    #[test]
    fn gives_up_after_the_cap_within_the_window() {
        let mut sv = sup(RestartPolicy::Always);
        sv.start(0, s(0));
        let mut t = 0;
        for _ in 0..5 {
            t += 10;
            sv.exited(0, Exit::Code(1), s(t));
            let at = sv.next_deadline().unwrap();
            assert_eq!(sv.tick(at), vec![Action::Spawn(0)]);
            t = at.as_millis() as u64;
        }
        let actions = sv.exited(0, Exit::Code(1), s(t + 10));
        assert!(matches!(sv.state(0), State::Exited { gave_up: true, .. }));
        assert!(matches!(&actions[0], Action::Report(r) if r.contains("giving up")));
    }

    #[test]
    fn a_healthy_run_resets_the_backoff() {
        let mut sv = sup(RestartPolicy::Always);
        sv.start(0, s(0));
        sv.exited(0, Exit::Code(1), s(10));
        sv.tick(s(510));
        sv.alive(0, s(600));
        // Ran for over healthy_after: the next restart waits the first back-off again.
        sv.exited(0, Exit::Code(1), s(60_000));
        assert_eq!(sv.next_deadline(), Some(s(60_500)));
    }

    #[test]
    fn stop_all_terminates_then_kills_after_grace_and_never_restarts() {
        let mut sv = Supervisor::new(
            ["a", "b"]
                .iter()
                .map(|a| ChildSpec {
                    agent: a.to_string(),
                    instance: "main".into(),
                    restart: RestartPolicy::Always,
                })
                .collect(),
            Limits::default(),
        );
        sv.start(0, s(0));
        sv.start(1, s(0));
        // Reverse start order.
        assert_eq!(
            sv.stop_all(s(1_000)),
            vec![Action::Terminate(1), Action::Terminate(0)]
        );
        assert!(sv.start(0, s(1_001)).is_empty(), "no starts while stopping");
        sv.exited(1, Exit::Signal(15), s(1_200));
        assert!(!sv.all_ended());
        assert_eq!(sv.tick(s(6_000)), vec![Action::Kill(0)]);
        assert!(sv.tick(s(7_000)).is_empty(), "killed once");
        sv.exited(0, Exit::Signal(9), s(6_010));
        assert!(sv.all_ended());
    }
}
