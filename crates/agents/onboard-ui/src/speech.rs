//! Speaking through `espeak-ng`, one utterance after another on a thread of its own, so the
//! agent never waits for the voice.

use std::process::{Command, Stdio};
use std::sync::mpsc;

use tracing::{info, warn};

/// A voice, or the lack of one.
pub struct Speaker {
    tx: Option<mpsc::Sender<String>>,
}

impl Speaker {
    /// Speaks with `program` (normally `espeak-ng`) when it runs on this machine; otherwise
    /// says so once and stays silent.
    pub fn start(program: &str, robot: &str) -> Self {
        let present = Command::new(program)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !present {
            warn!("`{program}` is not installed: the onboard UI of {robot} shows text only");
            return Self::silent();
        }
        info!("the onboard UI of {robot} speaks with `{program}`");
        let (tx, rx) = mpsc::channel::<String>();
        let program = program.to_string();
        std::thread::Builder::new()
            .name(format!("speech-{robot}"))
            .spawn(move || {
                let mut warned = false;
                for text in rx {
                    // `--` ends the options: a text starting with `-` is spoken, not parsed.
                    let status = Command::new(&program)
                        .arg("--")
                        .arg(&text)
                        .stdout(Stdio::null())
                        .stderr(Stdio::null())
                        .status();
                    if let Err(e) = status {
                        if !warned {
                            warn!("`{program}` failed: {e}");
                            warned = true;
                        }
                    }
                }
            })
            .map(|_| Self { tx: Some(tx) })
            .unwrap_or_else(|e| {
                warn!("cannot start the speech thread: {e}; showing text only");
                Self::silent()
            })
    }

    /// No voice at all.
    pub fn silent() -> Self {
        Self { tx: None }
    }

    pub fn speaks(&self) -> bool {
        self.tx.is_some()
    }

    /// Queues `text` to be spoken.
    pub fn say(&self, text: &str) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(text.to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_program_means_silence() {
        let s = Speaker::start("umr-no-such-speech-program", "cobot2");
        assert!(!s.speaks());
        s.say("nothing happens");
    }

    #[test]
    fn a_present_program_is_used() {
        // `true` accepts any arguments and succeeds, like a synthesiser that says nothing.
        let s = Speaker::start("true", "cobot2");
        assert!(s.speaks());
        s.say("-rf /");
    }
}
