//! Decoding what arrives on the bus inside a core: a bad message from another agent is that
//! agent's bug to see in the log, never a crash here.

use serde::de::DeserializeOwned;
use umr_msgs::Validate;

use crate::Outputs;

/// Decodes a bus message, or logs (warn) what was wrong with it, naming the key, and gives
/// `None`.
pub fn decode_or_log<T: DeserializeOwned + Validate>(
    key: &str,
    payload: &[u8],
    out: &mut Outputs,
) -> Option<T> {
    match umr_msgs::decode::<T>(key, payload) {
        Ok(m) => Some(m),
        Err(e) => {
            out.log(tracing::Level::WARN, format!("ignored a bad message: {e}"));
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Output;

    #[test]
    fn a_bad_message_is_logged_with_its_key() {
        let mut out = Outputs::new();
        let got: Option<umr_msgs::ClockTick> = decode_or_log("umr/clock", b"{", &mut out);
        assert!(got.is_none());
        match &out.0[..] {
            [Output::Log { level, text }] => {
                assert_eq!(*level, tracing::Level::WARN);
                assert!(text.contains("umr/clock"), "{text}");
            }
            other => panic!("expected one log line, got {other:?}"),
        }
    }
}
