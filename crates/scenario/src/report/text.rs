//! The report as a few lines for the terminal: the totals, each robot's localization, each
//! booking and each expectation.

use super::model::Report;

impl Report {
    /// A human-readable summary for the terminal.
    pub fn text(&self) -> String {
        let mut o = self.totals_text();
        for r in &self.robots {
            if let Some(l) = &r.localization_error {
                o += &format!(
                    "{}: localization error while moving p50 {:.3} m, p95 {:.3} m, p99 {:.3} m, \
                     max {:.3} m, {:.2}% over 0.08 m ({} samples)\n",
                    r.robot,
                    l.p50_m,
                    l.p95_m,
                    l.p99_m,
                    l.max_m,
                    l.over_8cm_share * 100.0,
                    l.samples
                );
            }
        }
        for b in &self.bookings {
            let f = b.final_state.as_ref();
            o += &format!(
                "  {:<16} {:<6} {:<13} {:<8} {}\n",
                b.label,
                b.user,
                b.booked
                    .as_ref()
                    .map(|r| r.result.as_str())
                    .unwrap_or("not made"),
                f.map(|f| f.status.as_str()).unwrap_or("-"),
                f.and_then(|f| f.outcome.as_deref()).unwrap_or("")
            );
        }
        for e in &self.expectations {
            let mark = match (e.checked, e.ok) {
                (false, _) => "--",
                (true, true) => "ok",
                (true, false) => "FAIL",
            };
            o += &format!("  [{mark}] {} — {}\n", e.what, e.detail);
        }
        o
    }

    /// Whether it passed, and the run's totals.
    fn totals_text(&self) -> String {
        let s = &self.summary;
        let mut o = format!(
            "scenario {} ({}, {} bus): {} in {:.0} s wall, {:.1} simulated minutes at rtf {}\n",
            self.scenario,
            self.mode,
            self.bus,
            if self.passed { "PASSED" } else { "FAILED" },
            self.wall_s,
            self.sim_minutes,
            self.rtf
        );
        o += &format!(
            "bookings: {} requested, {} accepted: {} completed, {} failed, {} aborted, {} \
             cancelled, {} not over\n",
            s.requested, s.accepted, s.completed, s.failed, s.aborted, s.cancelled, s.not_final
        );
        if !s.outcomes.is_empty() {
            let why: Vec<String> = s
                .outcomes
                .iter()
                .map(|(k, v)| format!("{k}: {v}"))
                .collect();
            o += &format!("not successful: {}\n", why.join(", "));
        }
        o += &format!(
            "driven {:.2} km; {} navigation legs, {:.1} minutes navigating; {} collisions; {} \
             prompts, {} answered\n",
            s.km_driven,
            s.legs,
            s.navigation_minutes,
            s.collisions,
            s.prompts_seen,
            s.prompts_answered
        );
        o
    }
}
