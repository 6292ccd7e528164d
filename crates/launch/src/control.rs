//! `umr/launch/control`: an operator's (or a scenario's) list, stop, start or kill of one
//! process. A command is decoded and applied to the supervisor here, with no I/O; the runtime
//! sends the reply, then carries out the returned actions.

use std::time::Duration;

use umr_msgs::{keys, LaunchCommand, LaunchReply, ProcessInfo};

use crate::processes::Processes;
use crate::status::state_name;
use crate::supervisor::{Action, Supervisor};

/// The reply to the query with body `body`, and what the runtime must then do.
pub fn answer(
    sup: &mut Supervisor,
    procs: &Processes,
    body: &[u8],
    now: Duration,
) -> (LaunchReply, Vec<Action>) {
    match umr_msgs::decode::<LaunchCommand>(keys::LAUNCH_CONTROL, body) {
        Ok(cmd) => apply(sup, |i| procs.pid(i), cmd, now),
        Err(e) => refuse(e.to_string()),
    }
}

/// Carries out `cmd` on the supervisor; `pid` says which processes run.
pub fn apply(
    sup: &mut Supervisor,
    pid: impl Fn(usize) -> Option<u32>,
    cmd: LaunchCommand,
    now: Duration,
) -> (LaunchReply, Vec<Action>) {
    match cmd {
        LaunchCommand::List => (list(sup, pid), vec![]),
        LaunchCommand::Stop { process } => match find(sup, &process) {
            Ok(i) => done(format!("stopping {process}"), sup.stop_one(i, now)),
            Err(e) => refuse(e),
        },
        LaunchCommand::Start { process } => match find(sup, &process) {
            Ok(i) => match sup.start_again(i, now) {
                Some(actions) => done(format!("starting {process}"), actions),
                None => refuse(format!(
                    "{process} is {}; only a stopped process can be started",
                    state_name(sup.state(i))
                )),
            },
            Err(e) => refuse(e),
        },
        LaunchCommand::Kill { process } => match find(sup, &process) {
            Ok(i) if pid(i).is_some() => done(format!("killing {process}"), vec![Action::Kill(i)]),
            Ok(i) => refuse(format!(
                "{process} is {}; nothing to kill",
                state_name(sup.state(i))
            )),
            Err(e) => refuse(e),
        },
    }
}

/// Every process with its pid, state and restart count.
fn list(sup: &Supervisor, pid: impl Fn(usize) -> Option<u32>) -> LaunchReply {
    LaunchReply {
        ok: true,
        detail: format!("{} processes", sup.len()),
        processes: (0..sup.len())
            .map(|i| ProcessInfo {
                label: sup.spec(i).label(),
                pid: pid(i),
                state: state_name(sup.state(i)),
                restarts: sup.restarts(i) as u32,
            })
            .collect(),
    }
}

/// The process labelled `label`, or why there is none (naming the known ones).
fn find(sup: &Supervisor, label: &str) -> Result<usize, String> {
    sup.find(label).ok_or_else(|| {
        let known: Vec<String> = (0..sup.len()).map(|i| sup.spec(i).label()).collect();
        format!("no process `{label}` (known: {})", known.join(", "))
    })
}

fn done(detail: String, actions: Vec<Action>) -> (LaunchReply, Vec<Action>) {
    let reply = LaunchReply {
        ok: true,
        detail,
        processes: vec![],
    };
    (reply, actions)
}

fn refuse(detail: String) -> (LaunchReply, Vec<Action>) {
    let reply = LaunchReply {
        ok: false,
        detail,
        processes: vec![],
    };
    (reply, vec![])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::supervisor::{ChildSpec, Limits};
    use umr_config::RestartPolicy;

    /// A router and a navigation, both up; the navigation has pid 42.
    fn sup() -> Supervisor {
        let spec = |agent: &str, instance: &str| ChildSpec {
            agent: agent.into(),
            instance: instance.into(),
            restart: RestartPolicy::OnFailure,
        };
        let mut sup = Supervisor::new(
            vec![spec("router", "main"), spec("navigation", "cobot1")],
            Limits::default(),
        );
        for i in 0..2 {
            sup.start(i, Duration::ZERO);
            sup.alive(i, Duration::ZERO);
        }
        sup
    }

    fn pid(i: usize) -> Option<u32> {
        (i == 1).then_some(42)
    }

    fn cmd(c: LaunchCommand) -> (LaunchReply, Vec<Action>) {
        apply(&mut sup(), pid, c, Duration::from_secs(1))
    }

    #[test]
    fn list_gives_every_process() {
        let (reply, actions) = cmd(LaunchCommand::List);
        assert!(reply.ok && actions.is_empty());
        assert_eq!(reply.detail, "2 processes");
        let nav = &reply.processes[1];
        assert_eq!(
            (nav.label.as_str(), nav.pid, nav.state.as_str()),
            ("navigation/cobot1", Some(42), "up")
        );
    }

    #[test]
    fn stop_kill_and_start_say_what_they_do() {
        let process = "navigation/cobot1".to_string();
        let (reply, actions) = cmd(LaunchCommand::Stop {
            process: process.clone(),
        });
        assert_eq!((reply.ok, actions), (true, vec![Action::Terminate(1)]));
        let (reply, actions) = cmd(LaunchCommand::Kill {
            process: process.clone(),
        });
        assert_eq!((reply.ok, actions), (true, vec![Action::Kill(1)]));
        let (reply, actions) = cmd(LaunchCommand::Start { process });
        assert!(!reply.ok && actions.is_empty());
        assert_eq!(
            reply.detail,
            "navigation/cobot1 is up; only a stopped process can be started"
        );
    }

    #[test]
    fn refusals_name_the_known_processes_and_what_is_wrong() {
        let (reply, _) = cmd(LaunchCommand::Stop {
            process: "navigator".into(),
        });
        assert!(!reply.ok);
        assert_eq!(
            reply.detail,
            "no process `navigator` (known: router, navigation/cobot1)"
        );
        let (reply, _) = cmd(LaunchCommand::Kill {
            process: "router".into(),
        });
        assert_eq!(reply.detail, "router is up; nothing to kill");
        let mut s = sup();
        let procs = Processes::new(2).0;
        let (reply, _) = answer(&mut s, &procs, b"not a command", Duration::ZERO);
        assert!(!reply.ok);
    }
}
