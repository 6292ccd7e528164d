//! How the scheduling core turns its state into an instance, solves it, times each robot's
//! sequence with its own travel table, places a request (`advice::place_request`), and picks
//! what to abandon when a schedule became impossible (`advice::fewest_to_abandon`).

use super::*;

impl SchedulingCore {
    /// Instance time 0: `now` rounded down to the whole second (ms). Instance times are whole
    /// seconds from it.
    fn base_ms(now: SimTime) -> i64 {
        now.0.div_euclid(1000) * 1000
    }

    /// A time in instance seconds, rounded down.
    pub(super) fn rel(now: SimTime, t: SimTime) -> i64 {
        (t.0 - Self::base_ms(now)).div_euclid(1000)
    }

    /// An instance time back as a time (exactly, for whole seconds).
    pub(super) fn abs(now: SimTime, s: i64) -> SimTime {
        SimTime(Self::base_ms(now) + s * 1000)
    }

    /// A window in instance seconds (its start rounded up, its end down); empty (end < start)
    /// once it has passed. An exact time on a whole second stays a window of one instant
    /// whatever the fraction of a second `now` is at.
    pub(super) fn rel_window(now: SimTime, w: (SimTime, SimTime)) -> (i64, i64) {
        let lo = ((w.0 .0 - Self::base_ms(now)).max(0) + 999).div_euclid(1000);
        (lo, Self::rel(now, w.1))
    }

    pub(super) fn booking_of(task_id: &str) -> Option<u64> {
        task_id.strip_prefix('b')?.parse().ok()
    }

    /// A task's duration with the travel times of `table` (`fallback` if its places are gone).
    pub(super) fn duration_on(&self, spec: &TaskSpec, table: &TravelTable, fallback: i64) -> i64 {
        tasks::shape(spec, table, &self.settings.durations)
            .map(|s| s.2)
            .unwrap_or(fallback)
    }

    /// The instance over every schedulable robot and every active booking not executing and
    /// not in `skip` (bookings whose window passed are left out: [`Self::replan`] abandons
    /// them), plus `extra`. Its travel matrix and durations are the slowest of its robots'.
    pub(super) fn build(
        &self,
        now: SimTime,
        extra: Option<&Candidate>,
        skip: &BTreeSet<u64>,
    ) -> Result<Built, String> {
        let slow = self.cal.slowest_of(
            self.robots
                .iter()
                .filter(|(_, info)| self.schedulable(info, now))
                .map(|(id, _)| id.as_str()),
        );
        let slow = &slow;
        let bm = &self.settings.battery;
        let mut robots = Vec::new();
        for (id, info) in &self.robots {
            if !self.schedulable(info, now) {
                continue;
            }
            let executing = self
                .active
                .values()
                .find(|a| a.executing_since.is_some() && a.robot.as_deref() == Some(id));
            let (location, available) = match executing {
                Some(a) => {
                    // Expected end: the plan, or a minute from now if it overran.
                    let end = a.planned_end().unwrap_or(now).max(now.plus_secs(60.0));
                    (a.end_loc, Self::rel(now, end).max(0))
                }
                None => (info.location, 0),
            };
            let battery = match info.battery {
                Some(charge) if bm.enabled => {
                    let charge =
                        (charge - bm.task_per_s * available as f64).clamp(0.0, bm.capacity);
                    // A robot already near its reserve may still drive to its dock to charge.
                    let to_dock = bm.drive_per_s * slow.secs(location, info.dock) as f64;
                    Some(Battery {
                        charge,
                        capacity: bm.capacity,
                        reserve: bm.reserve.min((charge - to_dock).max(0.0)),
                        drive_per_s: bm.drive_per_s,
                        task_per_s: bm.task_per_s,
                        charge_per_s: bm.charge_per_s,
                        dock: info.dock,
                    })
                }
                _ => None,
            };
            robots.push(Robot {
                id: id.clone(),
                location,
                available_s: available,
                battery,
            });
        }
        if robots.is_empty() {
            return Err("no robot is online".into());
        }
        let mut b = Built {
            table: slow.clone(),
            inst: Instance {
                name: None,
                locations: slow.names().to_vec(),
                travel_s: slow.matrix().to_vec(),
                robots: Some(robots),
                tasks: Vec::new(),
                objective: Objective::SumStart,
            },
            keys: Vec::new(),
            specs: Vec::new(),
        };
        for a in self.active.values() {
            if a.executing_since.is_some() || skip.contains(&a.id) {
                continue;
            }
            let (lo, hi) = Self::rel_window(now, a.window);
            if hi < lo {
                continue;
            }
            let d = self.duration_on(&a.spec, slow, a.duration_s);
            b.push(
                Key::Booking(a.id),
                [lo, hi],
                d,
                a.start_loc,
                a.end_loc,
                &a.spec,
            );
        }
        if let Some(c) = extra {
            let task = self.request_task(c, now, &b)?;
            b.push_request(task, &c.spec);
        }
        Ok(b)
    }

    /// The request as a task of instance `b`.
    pub(super) fn request_task(
        &self,
        c: &Candidate,
        now: SimTime,
        b: &Built,
    ) -> Result<Task, String> {
        let (lo, hi) = Self::rel_window(now, c.window);
        if hi < lo {
            return Err("the requested time has passed".into());
        }
        Ok(Task {
            id: Key::New.id(),
            window_s: [lo, hi],
            duration_s: self.duration_on(&c.spec, &b.table, c.duration_s),
            start: c.start_loc,
            end: c.end_loc,
            fixed: None,
        })
    }

    /// Solves an instance (exact, then the heuristic if the exact one ran out of time).
    pub(super) fn solve_built(&self, now: SimTime, b: &Built, time_limit_s: f64) -> Fit {
        if b.inst.tasks.is_empty() {
            return Fit::Placed(Placement::default());
        }
        let limits = Limits::seconds(time_limit_s);
        let mut sol = umr_schedule::solve(&b.inst, SolverKind::Exact, limits);
        if matches!(&sol, Ok(s) if s.status == Status::Unknown) {
            sol = umr_schedule::solve(&b.inst, SolverKind::Heuristic, limits);
        }
        match sol {
            Ok(s) if matches!(s.status, Status::Optimal | Status::Feasible) => {
                Fit::Placed(self.place(now, b, &s.schedule, &s.charges))
            }
            Ok(s) if s.status == Status::Infeasible => {
                Fit::Impossible("no schedule fits every booking".into())
            }
            Ok(_) => Fit::Impossible("no schedule was found in time".into()),
            Err(e) => Fit::Impossible(format!("the scheduling problem was refused: {e}")),
        }
    }

    /// Solves for every active booking not in `skip`, plus `extra`.
    pub(super) fn solve(
        &self,
        now: SimTime,
        extra: Option<&Candidate>,
        skip: &BTreeSet<u64>,
        time_limit_s: f64,
    ) -> Fit {
        match self.build(now, extra, skip) {
            Ok(b) => self.solve_built(now, &b, time_limit_s),
            Err(why) => Fit::Impossible(why),
        }
    }

    /// Times each robot's tasks and charge stops, in the solved order, with the robot's own
    /// travel table: each task as early as its window and the robot allow, each charge stop
    /// as long as solved. Since a robot's table is never slower than the instance's, nothing
    /// starts later than solved.
    pub(super) fn place(
        &self,
        now: SimTime,
        b: &Built,
        schedule: &[umr_schedule::Assignment],
        charges: &[ChargeStop],
    ) -> Placement {
        #[derive(Clone, Copy)]
        enum Item {
            Task(usize),
            Charge(i64, i64),
        }
        let robots = b.inst.robots.as_deref().unwrap_or(&[]);
        let mut per: BTreeMap<String, Vec<(i64, Item)>> = BTreeMap::new();
        for asg in schedule {
            let Some(i) = b.inst.tasks.iter().position(|t| t.id == asg.task) else {
                continue;
            };
            let Some(robot) = asg
                .robot
                .clone()
                .or_else(|| robots.first().map(|r| r.id.clone()))
            else {
                continue;
            };
            per.entry(robot)
                .or_default()
                .push((asg.start_s, Item::Task(i)));
        }
        for c in charges {
            per.entry(c.robot.clone())
                .or_default()
                .push((c.start_s, Item::Charge(c.start_s, c.end_s)));
        }
        let names = self.cal.nominal().names();
        let mut out = Placement::default();
        for (robot_id, mut items) in per {
            // A charge stop comes before a task solved at the same time.
            items.sort_by_key(|(t, item)| (*t, matches!(item, Item::Task(_))));
            let Some(r) = robots.iter().find(|r| r.id == robot_id) else {
                continue;
            };
            let table = self.cal.robot(&robot_id);
            let dock = self.robots.get(&robot_id).map_or(r.location, |i| i.dock);
            let (mut at, mut free) = (r.location, r.available_s);
            for (solved, item) in items {
                match item {
                    Item::Task(i) => {
                        let task = &b.inst.tasks[i];
                        let d = self
                            .duration_on(&b.specs[i], table, task.duration_s)
                            .min(task.duration_s);
                        let start = task.window_s[0]
                            .max(free + table.secs(at, task.start))
                            .min(solved);
                        out.tasks
                            .insert(b.keys[i], (robot_id.clone(), Self::abs(now, start), d));
                        free = start + d;
                        at = task.end;
                    }
                    Item::Charge(s, e) => {
                        let start = (free + table.secs(at, dock)).min(s);
                        let end = start + (e - s);
                        out.charges
                            .entry(robot_id.clone())
                            .or_default()
                            .push(PlannedCharge {
                                start: Self::abs(now, start),
                                end: Self::abs(now, end),
                                dock: names[dock].clone(),
                            });
                        free = end;
                        at = dock;
                    }
                }
            }
        }
        out
    }

    /// The moves of active bookings that a placement implies.
    pub(super) fn moves(&self, placed: &Placement) -> Vec<Move> {
        placed
            .tasks
            .iter()
            .filter_map(|(k, (robot, start, d))| match k {
                Key::Booking(id) => {
                    let a = self.active.get(id)?;
                    let same = a.robot.as_deref() == Some(robot.as_str())
                        && a.planned_start == Some(*start)
                        && a.duration_s == *d;
                    (!same).then(|| Move {
                        booking_id: *id,
                        robot: robot.clone(),
                        start: *start,
                        duration_s: *d,
                    })
                }
                Key::New => None,
            })
            .collect()
    }

    pub(super) fn candidate(
        &self,
        req: &BookingRequest,
        now: SimTime,
    ) -> Result<Candidate, String> {
        let (start_loc, end_loc, duration_s) =
            tasks::shape(&req.spec, self.cal.slowest(), &self.settings.durations)
                .map_err(|r| r.0)?;
        let window = tasks::window(
            &req.when,
            now,
            self.settings.lead_s,
            self.settings.asap_horizon_s,
        )
        .map_err(|r| r.0)?;
        Ok(Candidate {
            spec: req.spec.clone(),
            window,
            duration_s,
            start_loc,
            end_loc,
        })
    }

    pub(super) fn deadline(&self) -> Instant {
        Instant::now() + Duration::from_secs_f64(self.settings.solve_time_limit_s)
    }

    /// Places a request among the accepted bookings (`advice::place_request`): where it and
    /// every booking go, or why it does not fit — the bookings it collides with, and start
    /// times on the proposal grid from the earliest one at which it would fit.
    pub(super) fn evaluate(
        &self,
        req: &BookingRequest,
        now: SimTime,
    ) -> Result<(Candidate, Placement), Refused> {
        let c = self
            .candidate(req, now)
            .map_err(|error| Refused::Reply(QuoteReply::Invalid { error }))?;
        if !self.robots.values().any(|r| self.schedulable(r, now)) {
            return Err(Refused::Reply(QuoteReply::DoesNotFit {
                reason: "no robot is online to take it".into(),
                conflicts: Vec::new(),
                proposals: Vec::new(),
            }));
        }
        let none = BTreeSet::new();
        let refuse = |why: String| Refused::Reply(self.does_not_fit(&c, now, why));
        let accepted = self.build(now, None, &none).map_err(refuse)?;
        let request = self.request_task(&c, now, &accepted).map_err(refuse)?;
        match advice::place_request(&accepted.inst, &request, self.deadline()) {
            Ok(RequestAnswer::Fits { plan, .. }) => {
                let mut joint = accepted;
                joint.push_request(request, &c.spec);
                let (schedule, charges) = plan.to_assignments(&joint.inst);
                let placed = self.place(now, &joint, &schedule, &charges);
                Ok((c, placed))
            }
            Ok(RequestAnswer::DoesNotFit {
                collides_with,
                proposals_s,
            }) => {
                let conflicts: Vec<u64> = collides_with
                    .iter()
                    .filter_map(|id| Self::booking_of(id))
                    .collect();
                let reason = Self::reason(
                    &conflicts,
                    "a robot cannot get there and do it within the requested time",
                );
                let proposals = match proposals_s.first() {
                    Some(&s) => self.grid_proposals(&c, now, Self::abs(now, s)),
                    None => Vec::new(),
                };
                Err(Refused::Reply(QuoteReply::DoesNotFit {
                    reason,
                    conflicts,
                    proposals,
                }))
            }
            Err(AdviceError::AcceptedInfeasible) => Err(Refused::NeedsReplan),
            Ok(RequestAnswer::Undecided) | Err(AdviceError::Undecided) => {
                // Undecided in time: one solve with the request (exact, then heuristic).
                match self.solve(now, Some(&c), &none, self.settings.solve_time_limit_s) {
                    Fit::Placed(placed) => Ok((c, placed)),
                    Fit::Impossible(why) => Err(refuse(why)),
                }
            }
            Err(AdviceError::Invalid(e)) => {
                Err(refuse(format!("the scheduling problem was refused: {e}")))
            }
        }
    }

    /// [`Self::evaluate`], rescheduling first if the accepted bookings no longer fit together
    /// (an overrun or a lost robot not yet acted on).
    pub(super) fn evaluate_now(
        &mut self,
        req: &BookingRequest,
        now: SimTime,
        out: &mut Outputs,
    ) -> Result<(Candidate, Placement), QuoteReply> {
        let first = match self.evaluate(req, now) {
            Err(Refused::NeedsReplan) => {
                self.replan(now, "the accepted bookings no longer fit together", out);
                self.evaluate(req, now)
            }
            other => other,
        };
        first.map_err(|r| match r {
            Refused::Reply(reply) => reply,
            Refused::NeedsReplan => QuoteReply::DoesNotFit {
                reason: "the accepted bookings no longer fit together and are being \
                         rescheduled; ask again in a moment"
                    .into(),
                conflicts: Vec::new(),
                proposals: Vec::new(),
            },
        })
    }

    pub(super) fn reason(conflicts: &[u64], otherwise: &str) -> String {
        if conflicts.is_empty() {
            return format!("it cannot fit in the requested time ({otherwise})");
        }
        let list: Vec<String> = conflicts.iter().map(|id| format!("#{id}")).collect();
        format!(
            "every robot is busy then: it collides with booking{} {}",
            if list.len() == 1 { "" } else { "s" },
            list.join(", ")
        )
    }

    /// A does-not-fit answer when the advice could not decide: the bookings planned within
    /// the request's reach, and grid proposals from its window's start.
    pub(super) fn does_not_fit(&self, c: &Candidate, now: SimTime, why: String) -> QuoteReply {
        let reach_end = c.window.1.plus_secs(c.duration_s as f64);
        let conflicts: Vec<u64> = self
            .active
            .values()
            .filter(|a| match (a.planned_start, a.planned_end()) {
                (Some(s), Some(e)) => s < reach_end && c.window.0 < e,
                _ => false,
            })
            .map(|a| a.id)
            .collect();
        let online = self.robots.values().any(|r| self.schedulable(r, now));
        if !online {
            return QuoteReply::DoesNotFit {
                reason: "no robot is online to take it".into(),
                conflicts,
                proposals: Vec::new(),
            };
        }
        QuoteReply::DoesNotFit {
            reason: Self::reason(&conflicts, &why),
            conflicts,
            proposals: self.grid_proposals(c, now, c.window.0),
        }
    }

    /// The earliest start times on the proposal grid, from `from` on, at which the request
    /// would fit as an exact time.
    pub(super) fn grid_proposals(
        &self,
        c: &Candidate,
        now: SimTime,
        from: SimTime,
    ) -> Vec<SimTime> {
        let step_ms = self.settings.proposal_step_s.max(60) * 1000;
        let earliest = now
            .plus_secs(self.settings.lead_s as f64)
            .max(c.window.0)
            .max(from);
        let mut t = SimTime((earliest.0 + step_ms - 1).div_euclid(step_ms) * step_ms);
        let last = now.plus_secs(self.settings.proposal_horizon_s as f64);
        let mut found = Vec::new();
        while t <= last && found.len() < self.settings.proposals {
            let probe = Candidate {
                window: (t, t),
                ..c.clone()
            };
            let limit = (self.settings.solve_time_limit_s / 5.0).max(0.05);
            if let Fit::Placed(_) = self.solve(now, Some(&probe), &BTreeSet::new(), limit) {
                found.push(t);
            }
            t = SimTime(t.0 + step_ms);
        }
        found
    }

    /// Reschedules every active booking. Bookings whose window passed unstarted are
    /// abandoned; when no schedule fits the rest, the fewest bookings are abandoned
    /// (`advice::fewest_to_abandon`) and their owners told why.
    /// `cause` (what changed: "booking #3 ran over its planned end") is what an abandoned
    /// booking's owner is told.
    pub(super) fn replan(&mut self, now: SimTime, cause: &str, out: &mut Outputs) {
        if !self.robots.values().any(|r| self.schedulable(r, now)) {
            // No robot at all: keep every booking as it is until one comes back (or its window
            // passes, which the next replan with a robot will tell its owner).
            self.publish_plans(now, out);
            return;
        }
        let passed: Vec<u64> = self
            .active
            .values()
            .filter(|a| a.executing_since.is_none())
            .filter(|a| {
                let (lo, hi) = Self::rel_window(now, a.window);
                hi < lo
            })
            .map(|a| a.id)
            .collect();
        for id in passed {
            self.abandon(
                id,
                "its time window passed before a robot could start it",
                now,
                out,
            );
        }
        let none = BTreeSet::new();
        let placed = match self.build(now, None, &none) {
            Ok(b) => match self.solve_built(now, &b, self.settings.solve_time_limit_s) {
                Fit::Placed(p) => p,
                Fit::Impossible(why) => {
                    let (dropped, placed) = self.fewest_to_abandon(now, &b);
                    let why = format!("{cause}, and the bookings no longer all fit ({why})");
                    for id in dropped {
                        self.abandon(id, &why, now, out);
                    }
                    placed
                }
            },
            Err(_) => Placement::default(),
        };
        self.charges = placed.charges.clone();
        let moves = self.moves(&placed);
        self.apply(moves, now, out);
        self.publish_plans(now, out);
    }

    /// The fewest bookings to give up so that the rest fit, and where the rest go. Exact by
    /// `advice::fewest_to_abandon` (ties: Σ starts); if that is undecided in time, the newest
    /// bookings go first until the rest fit.
    pub(super) fn fewest_to_abandon(&self, now: SimTime, b: &Built) -> (Vec<u64>, Placement) {
        if let Ok(ab) = advice::fewest_to_abandon(&b.inst, self.deadline()) {
            let (schedule, charges) = ab.plan.to_assignments(&b.inst);
            let dropped = ab
                .abandon
                .iter()
                .filter_map(|id| Self::booking_of(id))
                .collect();
            return (dropped, self.place(now, b, &schedule, &charges));
        }
        let limit = (self.settings.solve_time_limit_s / 4.0).max(0.05);
        let mut ids: Vec<u64> = b
            .keys
            .iter()
            .filter_map(|k| match k {
                Key::Booking(id) => Some(*id),
                Key::New => None,
            })
            .collect();
        ids.reverse(); // newest first
        let mut skip = BTreeSet::new();
        for &a in &ids {
            skip.insert(a);
            if let Fit::Placed(p) = self.solve(now, None, &skip, limit) {
                return (skip.into_iter().collect(), p);
            }
        }
        (ids, Placement::default())
    }
}
