//! The timeline's other entries: cancellations (`[[cancel]]`), how people answer the robots'
//! asks (`[[answer]]`), sim commands (`[[sim]]`) and process kills, stops and starts
//! (`[[process]]`), each checked against the config, the map and the bookings' labels.

use std::collections::BTreeSet;

use umr_msgs::{LaunchCommand, SimCommand};

use super::context::Context;
use super::raw::{RawAnswer, RawCancel, RawProcess, RawSim};
use super::scenario::{robot_processes, AnswerRule, Cancel, ProcessEvent, SimEvent, When};

/// A problem unless `label` names a booking.
fn check_label(what: &str, label: &str, labels: &BTreeSet<String>, p: &mut Vec<String>) {
    if !labels.contains(label) {
        p.push(format!("{what}.booking: no booking labelled {label:?}"));
    }
}

/// `[[cancel]]`: at a time, or when the booking reaches a status.
pub(super) fn cancels(
    raw: &[RawCancel],
    labels: &BTreeSet<String>,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Vec<Cancel> {
    let mut cancels = Vec::new();
    for (i, c) in raw.iter().enumerate() {
        let what = format!("cancel[{i}]");
        check_label(&what, &c.booking, labels, p);
        let on = Some((c.booking.as_str(), &c.on));
        if let Some(w) = cx.clock.when(&what, &c.at, c.after_s, on, p) {
            cancels.push(Cancel {
                booking: c.booking.clone(),
                when: w,
            });
        }
    }
    cancels
}

/// `[[answer]]`: the rules people near the robots answer by, in order.
pub(super) fn answers(
    raw: &[RawAnswer],
    labels: &BTreeSet<String>,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Vec<AnswerRule> {
    let mut answers = Vec::new();
    for (i, a) in raw.iter().enumerate() {
        let what = format!("answer[{i}]");
        if let Some(r) = &a.robot {
            cx.check_robot(&format!("{what}.robot"), r, p);
        }
        if let Some(b) = &a.booking {
            check_label(&what, b, labels, p);
        }
        let near = a.near.as_ref().and_then(|n| match cx.building.location(n) {
            Some(l) => Some((n.clone(), l.floor, l.pose.x, l.pose.y)),
            None => {
                p.push(format!("{what}.near: no location {n:?} on the map"));
                None
            }
        });
        if !(a.after_s.is_finite() && a.after_s >= 0.0) {
            p.push(format!("{what}.after_s must be >= 0"));
        }
        answers.push(AnswerRule {
            robot: a.robot.clone(),
            near,
            contains: a.contains.clone(),
            booking: a.booking.clone(),
            after_s: a.after_s,
            button: a.button.clone(),
            ignore: a.ignore,
        });
    }
    answers
}

/// `[[sim]]`: a sim command (checked as the sim decodes it), at a time or on a robot's task.
pub(super) fn sim_events(raw: &[RawSim], cx: &Context<'_>, p: &mut Vec<String>) -> Vec<SimEvent> {
    let mut sim = Vec::new();
    for (i, s) in raw.iter().enumerate() {
        let what = format!("sim[{i}]");
        let json = serde_json::to_vec(&s.command).unwrap_or_default();
        let command = match umr_msgs::decode::<SimCommand>(umr_msgs::keys::SIM_CONTROL, &json) {
            Ok(c) => c,
            Err(e) => {
                p.push(format!("{what}.command: {e}"));
                continue;
            }
        };
        let when = match &s.on_task_of {
            Some(robot) => on_task_of(&what, robot, s, cx, p),
            None if s.not_before.is_some() => {
                p.push(format!("{what}.not_before goes with `on_task_of`"));
                None
            }
            None => cx.clock.when(&what, &s.at, s.after_s, None, p),
        };
        if let Some(when) = when {
            sim.push(SimEvent { when, command });
        }
    }
    sim
}

/// When `robot` starts a task at `not_before` or later, `after_s` later.
fn on_task_of(
    what: &str,
    robot: &str,
    s: &RawSim,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Option<When> {
    if !cx.robots.iter().any(|r| r == robot) {
        p.push(format!(
            "{what}.on_task_of: no robot {robot:?} in the config"
        ));
        return None;
    }
    if s.at.is_some() {
        p.push(format!(
            "{what}: give either `on_task_of` (with `not_before`, `after_s`) or `at`"
        ));
        return None;
    }
    let not_before = match &s.not_before {
        Some(t) => cx.clock.time(&format!("{what}.not_before"), t, p)?,
        None => cx.clock.start,
    };
    let delay_s = s.after_s.unwrap_or(0.0);
    if !(delay_s.is_finite() && delay_s >= 0.0) {
        p.push(format!("{what}.after_s must be >= 0, got {delay_s}"));
        return None;
    }
    Some(When::OnTask {
        robot: robot.to_string(),
        not_before,
        delay_s,
    })
}

/// `[[process]]`: the launcher's command for one process, or for every process of a robot.
pub(super) fn process_events(
    raw: &[RawProcess],
    labels: &BTreeSet<String>,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Vec<ProcessEvent> {
    let mut processes = Vec::new();
    for (i, e) in raw.iter().enumerate() {
        let what = format!("process[{i}]");
        let Some(targets) = process_targets(&what, e, cx, p) else {
            continue;
        };
        let commands = targets
            .into_iter()
            .filter_map(|process| launch_command(&what, &e.action, process, p))
            .collect();
        let on = e.booking.as_deref().map(|b| (b, &e.on));
        if e.on.is_some() && e.booking.is_none() {
            p.push(format!("{what}: `on` needs `booking`"));
        }
        if let Some(b) = &e.booking {
            check_label(&what, b, labels, p);
        }
        if let Some(w) = cx.clock.when(&what, &e.at, e.after_s, on, p) {
            processes.push(ProcessEvent { when: w, commands });
        }
    }
    processes
}

/// The processes' labels a `[[process]]` entry names: its `process`, or its `robot`'s.
fn process_targets(
    what: &str,
    e: &RawProcess,
    cx: &Context<'_>,
    p: &mut Vec<String>,
) -> Option<Vec<String>> {
    match (&e.process, &e.robot) {
        (Some(pr), None) => Some(vec![pr.clone()]),
        (None, Some(r)) if cx.robots.contains(r) => Some(robot_processes(r)),
        (None, Some(r)) => {
            p.push(format!("{what}.robot: no robot {r:?} in the config"));
            None
        }
        _ => {
            p.push(format!("{what}: give `process` (a label) or `robot`"));
            None
        }
    }
}

/// The launcher's command `action` on `process` (a problem for each process when the action
/// is unknown).
fn launch_command(
    what: &str,
    action: &str,
    process: String,
    p: &mut Vec<String>,
) -> Option<LaunchCommand> {
    match action {
        "kill" => Some(LaunchCommand::Kill { process }),
        "stop" => Some(LaunchCommand::Stop { process }),
        "start" => Some(LaunchCommand::Start { process }),
        o => {
            p.push(format!(
                "{what}.action: {o:?} is not one of kill, stop, start"
            ));
            None
        }
    }
}
