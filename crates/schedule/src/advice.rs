//! Answers a booking system needs beyond "optimal" or "infeasible".
//!
//! - [`place_request`]: a new request either fits with every accepted task (all rescheduled as
//!   needed, none dropped), or the answer names the accepted tasks it collides with (a minimal
//!   set: without any one of them it would fit) and proposes the earliest start times at which it
//!   would fit, for the user to choose.
//! - [`fewest_to_abandon`]: when execution overran and the accepted tasks no longer fit, the
//!   fewest tasks to abandon (the rest scheduled as soon as possible); fixed tasks (being
//!   executed) are never among them.

use std::time::Instant;

use serde::Serialize;

use crate::exact::{self, Config};
use crate::outcome::Weights;
use crate::problem::{Instance, InvalidInstance, Objective, Problem, Task};
use crate::solution::{Plan, Status};

/// How many start times a non-fitting request gets proposed, and how far apart they are.
pub const PROPOSALS: usize = 3;
pub const PROPOSAL_SPACING_S: i64 = 900;

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "answer", rename_all = "snake_case")]
pub enum RequestAnswer {
    /// It fits; `plan` schedules every accepted task and the request (Σ starts minimal).
    Fits {
        #[serde(skip)]
        plan: Plan,
        start_s: i64,
    },
    DoesNotFit {
        /// Accepted tasks it collides with: together with them it cannot be scheduled, and
        /// without any single one of them it could.
        collides_with: Vec<String>,
        /// Earliest start times (each as an exact time) at which it would fit, ascending.
        proposals_s: Vec<i64>,
    },
    /// Could not decide within the time limit.
    Undecided,
}

#[derive(Debug, thiserror::Error)]
pub enum AdviceError {
    #[error(transparent)]
    Invalid(#[from] InvalidInstance),
    #[error("the accepted tasks alone cannot all be scheduled: find what to abandon first")]
    AcceptedInfeasible,
    #[error("undecided within the time limit")]
    Undecided,
}

fn with_request(accepted: &Instance, request: &Task, keep: &[bool]) -> Instance {
    let mut inst = accepted.clone();
    inst.tasks = accepted
        .tasks
        .iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(t, _)| t.clone())
        .collect();
    inst.tasks.push(request.clone());
    inst.objective = Objective::Feasible;
    inst
}

/// The exact DP over every task under weights `w`, with no incumbent.
fn run_all(p: &Problem, w: &Weights, deadline: Instant) -> exact::DpResult {
    exact::run(
        p,
        &Config {
            weights: w,
            incumbent: None,
            partial: false,
            required: u64::MAX,
        },
        deadline,
    )
}

fn feasible(p: &Problem, deadline: Instant) -> Option<bool> {
    let w = Weights::for_objective(p.n, Objective::Feasible);
    let r = run_all(p, &w, deadline);
    match r.status {
        Status::Optimal | Status::Feasible => Some(true),
        Status::Infeasible => Some(false),
        Status::Unknown => None,
    }
}

/// Earliest start of the last task (the request) at or after `from`, keeping all others.
fn earliest_start(
    p: &Problem,
    request: usize,
    from: i64,
    deadline: Instant,
) -> Option<Option<(i64, Plan)>> {
    let mut p = p.clone();
    p.s[request] = p.s[request].max(from);
    if p.s[request] > p.e[request] {
        return Some(None);
    }
    let mut start = vec![0; p.n];
    start[request] = 1;
    let w = Weights { start, travel: 0 };
    let r = run_all(&p, &w, deadline);
    match r.status {
        Status::Optimal => {
            let plan = r.plan.expect("optimal has a plan");
            let t = plan.starts(p.n)[request].expect("request scheduled").1;
            Some(Some((t, plan)))
        }
        Status::Infeasible => Some(None),
        _ => None,
    }
}

/// Tries to add `request` to the accepted tasks of `accepted` (which must fit together).
pub fn place_request(
    accepted: &Instance,
    request: &Task,
    deadline: Instant,
) -> Result<RequestAnswer, AdviceError> {
    let n = accepted.tasks.len();
    let all = vec![true; n];
    let alone = accepted.validate()?;
    match feasible(&alone, deadline) {
        Some(true) => {}
        Some(false) => return Err(AdviceError::AcceptedInfeasible),
        None => return Err(AdviceError::Undecided),
    }
    let joint = with_request(accepted, request, &all).validate()?;
    match earliest_start(&joint, n, i64::MIN, deadline) {
        Some(Some((_, _))) => return schedule_with_request(accepted, request, deadline),
        Some(None) => {}
        None => return Ok(RequestAnswer::Undecided),
    }
    let Some(collides_with) = collisions(accepted, request, deadline)? else {
        return Ok(RequestAnswer::Undecided);
    };
    let proposals_s = proposals(accepted, request, deadline)?;
    Ok(RequestAnswer::DoesNotFit {
        collides_with,
        proposals_s,
    })
}

/// It fits: everything scheduled as soon as possible, with the instance's own objective.
fn schedule_with_request(
    accepted: &Instance,
    request: &Task,
    deadline: Instant,
) -> Result<RequestAnswer, AdviceError> {
    let n = accepted.tasks.len();
    let mut inst = with_request(accepted, request, &vec![true; n]);
    inst.objective = accepted.objective;
    let p = inst.validate()?;
    let out = exact::solve(&p, deadline);
    Ok(match out.plan {
        Some(plan) if out.status == Status::Optimal || out.status == Status::Feasible => {
            let start_s = plan.starts(p.n)[n].expect("request scheduled").1;
            RequestAnswer::Fits { plan, start_s }
        }
        _ => RequestAnswer::Undecided,
    })
}

/// Deletion filter: drops each accepted task the conflict does not need; the ids left form a
/// minimal set the request collides with. None if undecided in time.
fn collisions(
    accepted: &Instance,
    request: &Task,
    deadline: Instant,
) -> Result<Option<Vec<String>>, AdviceError> {
    let mut keep = vec![true; accepted.tasks.len()];
    for k in 0..keep.len() {
        keep[k] = false;
        let p = with_request(accepted, request, &keep).validate()?;
        match feasible(&p, deadline) {
            Some(true) => keep[k] = true, // needed for the conflict
            Some(false) => {}
            None => return Ok(None),
        }
    }
    Ok(Some(
        accepted
            .tasks
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(t, _)| t.id.clone())
            .collect(),
    ))
}

/// Up to [`PROPOSALS`] start times, [`PROPOSAL_SPACING_S`] apart at least, at which the same
/// request (its window opened to any later time) would fit.
fn proposals(
    accepted: &Instance,
    request: &Task,
    deadline: Instant,
) -> Result<Vec<i64>, AdviceError> {
    let n = accepted.tasks.len();
    let mut open = request.clone();
    let latest_end = accepted
        .tasks
        .iter()
        .map(|t| t.window_s[1] + t.duration_s)
        .max()
        .unwrap_or(0);
    let slack: i64 = accepted.tasks.iter().map(|t| t.duration_s).sum::<i64>()
        + accepted
            .travel_s
            .iter()
            .flatten()
            .copied()
            .max()
            .unwrap_or(0)
            * (n as i64 + 1);
    open.window_s[1] =
        open.window_s[1].max(latest_end + slack + PROPOSALS as i64 * PROPOSAL_SPACING_S);
    let joint_open = with_request(accepted, &open, &vec![true; n]).validate()?;
    let mut proposals_s = Vec::new();
    let mut from = request.window_s[0];
    while proposals_s.len() < PROPOSALS {
        match earliest_start(&joint_open, n, from, deadline) {
            Some(Some((t, _))) => {
                proposals_s.push(t);
                from = t + PROPOSAL_SPACING_S;
            }
            Some(None) => break,
            None => break,
        }
    }
    Ok(proposals_s)
}

/// Which tasks to give up so that the rest fit.
#[derive(Clone, Debug, PartialEq)]
pub struct Abandonment {
    /// Ids of the tasks to abandon (none if everything still fits).
    pub abandon: Vec<String>,
    /// The schedule of the remaining tasks (indices of the original instance).
    pub plan: Plan,
    /// True if the count is proven minimal (the exact DP finished).
    pub proven: bool,
}

/// The fewest non-fixed tasks to abandon so that the remaining ones can all be scheduled
/// (ties broken by Σ starts). Exact up to [`exact::MAX_TASKS`] tasks within the time limit.
pub fn fewest_to_abandon(inst: &Instance, deadline: Instant) -> Result<Abandonment, AdviceError> {
    let p = inst.validate()?;
    let required = (0..p.n)
        .filter(|&i| inst.tasks[i].fixed.is_some())
        .fold(0u64, |m, i| m | (1 << i));
    let w = Weights::for_objective(p.n, Objective::SumStart);
    let r = exact::run(
        &p,
        &Config {
            weights: &w,
            incumbent: None,
            partial: true,
            required,
        },
        deadline,
    );
    let Some(plan) = r.plan else {
        return Err(if r.status == Status::Unknown {
            AdviceError::Undecided
        } else {
            AdviceError::AcceptedInfeasible
        });
    };
    let served = plan.starts(p.n);
    let abandon = (0..p.n)
        .filter(|&i| served[i].is_none())
        .map(|i| inst.tasks[i].id.clone())
        .collect();
    Ok(Abandonment {
        abandon,
        plan,
        proven: r.status == Status::Optimal,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn soon() -> Instant {
        Instant::now() + Duration::from_secs(5)
    }

    fn accepted() -> Instance {
        // One robot at a; two accepted tasks at exact times 100 and 400 at b, 100 s each.
        Instance::from_json(
            r#"{"locations":["a","b"],"travel_s":[[0,50],[50,0]],
                "robots":[{"id":"r0","location":0,"available_s":0}],
                "tasks":[{"id":"meet","window_s":[100,100],"duration_s":100,"start":1,"end":1},
                         {"id":"mail","window_s":[400,400],"duration_s":100,"start":1,"end":1}],
                "objective":"sum_start"}"#,
        )
        .unwrap()
    }

    fn request(window: [i64; 2], duration: i64) -> Task {
        Task {
            id: "new".into(),
            window_s: window,
            duration_s: duration,
            start: 0,
            end: 0,
            fixed: None,
        }
    }

    #[test]
    fn a_fitting_request_keeps_every_accepted_task() {
        // At a (50 s from b): after "meet" ends at 200 it can start at 250, done by 300, back at b by 350.
        match place_request(&accepted(), &request([0, 1000], 50), soon()).unwrap() {
            RequestAnswer::Fits { plan, start_s } => {
                assert_eq!(plan.starts(3).iter().filter(|s| s.is_some()).count(), 3);
                // Before "meet": 0..50 at a, then 50 s to b by 100 — fits first.
                assert_eq!(start_s, 0);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_colliding_request_names_the_collisions_and_proposes_times() {
        // 150 s at a in [150, 260]: it would have to run inside "meet" (100..200) or push "mail".
        match place_request(&accepted(), &request([150, 260], 150), soon()).unwrap() {
            RequestAnswer::DoesNotFit {
                collides_with,
                proposals_s,
            } => {
                assert_eq!(collides_with, vec!["meet".to_string(), "mail".to_string()]);
                // After "mail" ends at 500 at b: 50 s to a, so 550 is the earliest fit.
                assert_eq!(proposals_s, vec![550, 1450, 2350]);
                assert!(proposals_s
                    .windows(2)
                    .all(|w| w[1] >= w[0] + PROPOSAL_SPACING_S));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn overrun_abandons_the_fewest_tasks() {
        let mut inst = accepted();
        // The robot is late: free only at 150 at a, so "meet" (exact 100) is lost, "mail" is fine.
        inst.robots.as_mut().unwrap()[0].available_s = 150;
        let a = fewest_to_abandon(&inst, soon()).unwrap();
        assert_eq!(a.abandon, vec!["meet".to_string()]);
        assert!(a.proven);
        inst.robots.as_mut().unwrap()[0].available_s = 0;
        assert!(fewest_to_abandon(&inst, soon()).unwrap().abandon.is_empty());
    }
}
