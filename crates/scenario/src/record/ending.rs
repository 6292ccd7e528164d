//! When a run is over: at the scenario's end time, or once every booking is over and the
//! robots have been at rest for the settling time.

use umr_msgs::SimTime;

use super::watch::Watch;

/// When a run is over: the end time, or everything done and settled.
#[derive(Debug, Default)]
pub struct Ending {
    settled_at: Option<SimTime>,
}

impl Ending {
    /// `Some(why)` once the run should end.
    pub fn check(
        &mut self,
        now: SimTime,
        sc: &crate::file::Scenario,
        director: &crate::director::Director,
        watch: &Watch,
    ) -> Option<String> {
        if now >= sc.end {
            return Some(format!(
                "reached the end time {}",
                umr_interface::timefmt::format_rfc3339(sc.end)
            ));
        }
        let all_over = director.timeline_done()
            && director
                .accepted
                .values()
                .all(|id| watch.record.last_status(*id).is_some_and(|s| s.is_final()))
            && watch.robots_at_rest(now);
        if all_over {
            let t = *self.settled_at.get_or_insert(now);
            if now.secs_since(t) >= sc.settle_s {
                return Some("every booking is over and the robots are at rest".into());
            }
        } else {
            self.settled_at = None;
        }
        None
    }
}
