//! Runs another agent's core against this KBase in one process, with no bus: every `get` the
//! core sends to `umr/kbase/...` is answered at once by a [`KbaseCore`] (its reply, then the
//! end of the request). The scheduling agent's and the executing manager's tests use it, so the
//! KBase they are tested against is the real one.

use std::collections::VecDeque;

use umr_agent::{Core, Input, Output, Outputs};
use umr_msgs::{keys, SimTime};

use crate::core::KbaseCore;

/// Feeds `input` to `core`, answers its KBase gets (and any they lead to) from `kbase`, and
/// returns every other output, in order.
pub fn drive(
    core: &mut impl Core,
    kbase: &mut KbaseCore,
    now: SimTime,
    input: Input,
) -> Vec<Output> {
    let prefix = format!("{}/", keys::KBASE_PREFIX);
    let mut inputs = VecDeque::from([input]);
    let mut rest = Vec::new();
    while let Some(i) = inputs.pop_front() {
        let mut out = Outputs::new();
        core.handle(now, i, &mut out);
        for o in out.take() {
            match o {
                Output::Get {
                    request,
                    selector,
                    payload,
                    ..
                } if selector.starts_with(&prefix) => {
                    let reply = kbase.handle_key(&selector, &payload, now);
                    inputs.push_back(Input::Reply {
                        request,
                        key: selector,
                        payload: reply,
                    });
                    inputs.push_back(Input::RequestDone { request });
                }
                other => rest.push(other),
            }
        }
    }
    rest
}
