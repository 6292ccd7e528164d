//! The running processes: each one's pid, and their exits reported on one channel. Every start
//! of a process is a new generation, so that a late exit of an earlier run is told apart from
//! an exit of the current one.

use tokio::process::Child;
use tokio::sync::mpsc;

use crate::supervisor::Exit;

/// Process `index` (of the [`crate::supervisor::Supervisor`]'s list) ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ended {
    pub index: usize,
    generation: u32,
    pub exit: Exit,
}

/// The launcher's children as started, by index.
#[derive(Debug)]
pub struct Processes {
    pids: Vec<Option<u32>>,
    generation: Vec<u32>,
    ended_tx: mpsc::UnboundedSender<Ended>,
}

impl Processes {
    /// Room for `n` processes, none running; the receiver gets every exit.
    pub fn new(n: usize) -> (Processes, mpsc::UnboundedReceiver<Ended>) {
        let (ended_tx, ended_rx) = mpsc::unbounded_channel();
        let procs = Processes {
            pids: vec![None; n],
            generation: vec![0; n],
            ended_tx,
        };
        (procs, ended_rx)
    }

    /// Process `i` was started as `child`: its exit is reported when it comes.
    pub fn started(&mut self, i: usize, mut child: Child) {
        self.pids[i] = child.id();
        self.generation[i] += 1;
        let generation = self.generation[i];
        let tx = self.ended_tx.clone();
        tokio::spawn(async move {
            let status = child.wait().await;
            let _ = tx.send(Ended {
                index: i,
                generation,
                exit: exit_of(status),
            });
        });
    }

    /// Takes note of an exit; `false` for a run that was already replaced (nothing to do).
    pub fn ended(&mut self, e: &Ended) -> bool {
        if e.generation != self.generation[e.index] {
            return false;
        }
        self.pids[e.index] = None;
        true
    }

    /// The pid of process `i`, while it runs.
    pub fn pid(&self, i: usize) -> Option<u32> {
        self.pids[i]
    }

    /// Sends `sig` to process `i`, if it runs.
    pub fn signal(&self, i: usize, sig: i32) {
        if let Some(pid) = self.pids[i] {
            // SAFETY: kill(2) on a pid we started; at worst it is gone already (ESRCH).
            unsafe {
                libc::kill(pid as i32, sig);
            }
        }
    }
}

/// How a wait for a child ended, as the supervisor counts it.
pub fn exit_of(status: std::io::Result<std::process::ExitStatus>) -> Exit {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn an_exit_of_a_replaced_run_is_ignored() {
        let (mut procs, mut ended) = Processes::new(1);
        let sh = |code: &str| {
            tokio::process::Command::new("sh")
                .args(["-c", &format!("exit {code}")])
                .spawn()
                .unwrap()
        };
        procs.started(0, sh("3"));
        let first = ended.recv().await.unwrap();
        assert_eq!(first.exit, Exit::Code(3));
        procs.started(0, sh("0"));
        assert!(!procs.ended(&first), "the first run was replaced");
        let second = ended.recv().await.unwrap();
        assert!(procs.ended(&second));
        assert_eq!(procs.pid(0), None);
    }

    #[test]
    fn a_signal_ends_as_a_signal() {
        use std::os::unix::process::ExitStatusExt;
        let killed = std::process::ExitStatus::from_raw(libc::SIGKILL);
        assert_eq!(exit_of(Ok(killed)), Exit::Signal(libc::SIGKILL));
        assert_eq!(exit_of(Err(std::io::Error::other("gone"))), Exit::Code(-1));
    }
}
