//! Following a robot live, as a booking's owner does on the web's Monitor page: what she saw on
//! the page's feed (`GET /api/events`, server-sent events, read with her own login), and the
//! check of `followed_live`. Cores with no I/O: the SSE parser, the log of what she saw, the
//! robot's true trajectory with times, and the check against it.

mod check;
mod feed;
mod sse;
mod truth;

pub use check::{check, task_text, FollowReport, Followed, Limits};
pub use feed::{FollowLog, Seen};
pub use sse::SseParser;
pub use truth::{Truth, TruthPoint};
