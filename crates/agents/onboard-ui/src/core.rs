//! The onboard UI's core: what the screen shows, what is to be spoken, and which presses are
//! valid. No I/O: the runtime serves the screen and runs the speech synthesiser.

use serde::Serialize;
use tracing::Level;
use umr_agent::{Core, Declarations, Input, Outputs};
use umr_msgs::{decode, keys, ExcuseMe, SimTime, UiPress, UiShow};

/// What the touch screen shows now.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Screen {
    pub robot: String,
    /// Bumped on every change (the page waits for a newer one).
    pub version: u64,
    /// The prompt on screen (0 before the first).
    pub prompt_id: u64,
    pub text: String,
    pub buttons: Vec<String>,
    /// The button pressed for this prompt, once someone has.
    pub answered: Option<String>,
}

/// Why a press from the screen was not passed on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PressError {
    #[error("prompt {got} is no longer on screen (showing prompt {current})")]
    Stale { current: u64, got: u64 },
    #[error("prompt {prompt_id} offers no button `{button}` (it offers {offered:?})")]
    NotOffered {
        prompt_id: u64,
        button: String,
        offered: Vec<String>,
    },
    #[error("prompt {prompt_id} was already answered with `{button}`")]
    Answered { prompt_id: u64, button: String },
}

/// One robot's screen and voice.
pub struct OnboardUi {
    show_key: String,
    press_key: String,
    excuse_key: String,
    screen: Screen,
    speech: Vec<String>,
}

impl OnboardUi {
    pub fn new(robot: &str) -> Self {
        Self {
            show_key: keys::robot_ui_show(robot),
            press_key: keys::robot_ui_press(robot),
            excuse_key: keys::robot_nav_excuse(robot),
            screen: Screen {
                robot: robot.to_string(),
                version: 0,
                prompt_id: 0,
                text: String::new(),
                buttons: vec![],
                answered: None,
            },
            speech: vec![],
        }
    }

    pub fn screen(&self) -> &Screen {
        &self.screen
    }

    /// Texts to speak, oldest first (and forgets them).
    pub fn take_speech(&mut self) -> Vec<String> {
        std::mem::take(&mut self.speech)
    }

    fn show(&mut self, msg: UiShow) {
        if msg.speak && !msg.text.trim().is_empty() {
            self.speech.push(msg.text.clone());
        }
        self.screen = Screen {
            robot: std::mem::take(&mut self.screen.robot),
            version: self.screen.version + 1,
            prompt_id: msg.prompt_id,
            text: msg.text,
            buttons: msg.buttons,
            answered: None,
        };
    }

    /// A press on the screen: checked against what is shown, then published for the planner.
    pub fn press(
        &mut self,
        prompt_id: u64,
        button: &str,
        out: &mut Outputs,
    ) -> Result<(), PressError> {
        let s = &self.screen;
        if prompt_id != s.prompt_id {
            return Err(PressError::Stale {
                current: s.prompt_id,
                got: prompt_id,
            });
        }
        if let Some(done) = &s.answered {
            return Err(PressError::Answered {
                prompt_id,
                button: done.clone(),
            });
        }
        if !s.buttons.iter().any(|b| b == button) {
            return Err(PressError::NotOffered {
                prompt_id,
                button: button.to_string(),
                offered: s.buttons.clone(),
            });
        }
        out.publish(
            self.press_key.clone(),
            &UiPress {
                prompt_id,
                button: button.to_string(),
            },
        );
        self.answered(button);
        Ok(())
    }

    fn answered(&mut self, button: &str) {
        self.screen.answered = Some(button.to_string());
        self.screen.version += 1;
    }

    /// A press seen on the bus (ours, echoed, or a scripted person's).
    fn press_seen(&mut self, press: UiPress) {
        let s = &self.screen;
        if press.prompt_id == s.prompt_id
            && s.answered.is_none()
            && s.buttons.contains(&press.button)
        {
            self.answered(&press.button);
        }
    }
}

impl Core for OnboardUi {
    fn name(&self) -> (&str, &str) {
        ("onboard-ui", &self.screen.robot)
    }

    fn declarations(&self) -> Declarations {
        Declarations {
            subscriptions: vec![
                self.show_key.clone(),
                self.press_key.clone(),
                self.excuse_key.clone(),
            ],
            ..Declarations::default()
        }
    }

    fn handle(&mut self, _now: SimTime, input: Input, out: &mut Outputs) {
        let Input::Message { key, payload } = input else {
            return;
        };
        let result = if key == self.show_key {
            decode(&key, &payload).map(|m| self.show(m))
        } else if key == self.press_key {
            decode(&key, &payload).map(|m| self.press_seen(m))
        } else if key == self.excuse_key {
            // Navigation asks to be let by: said aloud, the screen stays as it is.
            decode::<ExcuseMe>(&key, &payload).map(|m| self.speech.push(m.text))
        } else {
            Ok(())
        };
        if let Err(e) = result {
            out.log(Level::WARN, e.to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Delivers `payload` on `key` to the UI; what it put out.
    fn deliver(ui: &mut OnboardUi, key: String, payload: Vec<u8>) -> Outputs {
        let mut out = Outputs::new();
        ui.handle(SimTime(0), Input::Message { key, payload }, &mut out);
        out
    }

    fn show(ui: &mut OnboardUi, prompt_id: u64, text: &str, speak: bool, buttons: &[&str]) {
        let msg = UiShow {
            prompt_id,
            text: text.into(),
            speak,
            buttons: buttons.iter().map(|b| b.to_string()).collect(),
        };
        let out = deliver(ui, keys::robot_ui_show("cobot2"), umr_msgs::encode(&msg));
        assert!(out.is_empty(), "{out:?}");
    }

    #[test]
    fn an_excuse_me_is_spoken_and_leaves_the_screen_as_it_is() {
        let mut ui = OnboardUi::new("cobot2");
        show(&mut ui, 1, "Going to 7705", false, &[]);
        let before = ui.screen().clone();
        let ask = umr_msgs::ExcuseMe {
            stamp: SimTime(0),
            floor: 7,
            text: "Excuse me, may I pass?".into(),
            path: vec![[1.0, 2.0], [3.0, 2.0]],
        };
        let out = deliver(
            &mut ui,
            keys::robot_nav_excuse("cobot2"),
            umr_msgs::encode(&ask),
        );
        assert!(out.is_empty(), "{out:?}");
        assert_eq!(ui.take_speech(), vec!["Excuse me, may I pass?".to_string()]);
        assert_eq!(ui.screen(), &before);
        // A malformed one is logged, not spoken.
        let out = deliver(
            &mut ui,
            keys::robot_nav_excuse("cobot2"),
            br#"{"stamp":0,"floor":7,"text":"","path":[]}"#.to_vec(),
        );
        assert!(ui.take_speech().is_empty());
        assert!(!out.is_empty());
    }

    #[test]
    fn every_message_is_shown_and_spoken_with_its_buttons() {
        let mut ui = OnboardUi::new("cobot2");
        show(&mut ui, 1, "Going to 7705", true, &[]);
        show(
            &mut ui,
            2,
            "Please place a bottle of water on me to deliver",
            true,
            &["Done"],
        );
        show(&mut ui, 3, "Riding elevator A", false, &[]);
        assert_eq!(
            ui.take_speech(),
            [
                "Going to 7705",
                "Please place a bottle of water on me to deliver"
            ]
        );
        assert!(ui.take_speech().is_empty());
        let s = ui.screen();
        assert_eq!(
            (s.version, s.prompt_id, s.text.as_str()),
            (3, 3, "Riding elevator A")
        );
    }

    #[test]
    fn presses_are_checked_then_published() {
        let mut ui = OnboardUi::new("cobot2");
        show(
            &mut ui,
            5,
            "Please press 'Done' to release me from my task",
            true,
            &["Done"],
        );
        let mut out = Outputs::new();
        assert!(matches!(
            ui.press(4, "Done", &mut out),
            Err(PressError::Stale { current: 5, got: 4 })
        ));
        assert!(matches!(
            ui.press(5, "Yes", &mut out),
            Err(PressError::NotOffered { .. })
        ));
        assert!(out.is_empty());
        ui.press(5, "Done", &mut out).unwrap();
        assert_eq!(
            out.published::<UiPress>(&keys::robot_ui_press("cobot2")),
            [UiPress {
                prompt_id: 5,
                button: "Done".into()
            }]
        );
        assert_eq!(ui.screen().answered.as_deref(), Some("Done"));
        let err = ui.press(5, "Done", &mut Outputs::new()).unwrap_err();
        assert_eq!(err.to_string(), "prompt 5 was already answered with `Done`");
    }

    #[test]
    fn a_scripted_press_on_the_bus_marks_the_prompt_answered() {
        let mut ui = OnboardUi::new("cobot2");
        show(&mut ui, 7, "Please press the down button", true, &["Done"]);
        let v = ui.screen().version;
        let mut out = Outputs::new();
        for (prompt_id, button) in [(6, "Done"), (7, "Nope"), (7, "Done")] {
            let press = UiPress {
                prompt_id,
                button: button.into(),
            };
            ui.handle(
                SimTime(0),
                Input::Message {
                    key: keys::robot_ui_press("cobot2"),
                    payload: umr_msgs::encode(&press),
                },
                &mut out,
            );
        }
        assert_eq!(ui.screen().answered.as_deref(), Some("Done"));
        assert_eq!(ui.screen().version, v + 1);
        // A malformed show is logged, and the screen keeps what it had.
        ui.handle(
            SimTime(0),
            Input::Message {
                key: keys::robot_ui_show("cobot2"),
                payload: b"{\"text\": 3}".to_vec(),
            },
            &mut out,
        );
        assert_eq!(out.0.len(), 1);
        assert_eq!(ui.screen().prompt_id, 7);
    }
}
