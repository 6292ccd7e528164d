//! Elevator rides: a robot standing in a lobby leaves its floor when a ride is confirmed and,
//! the ride time later, stands in the lobby of the floor it went to, its odometry restarted
//! there.

use umr_msgs::{ElevatorRide, SimTime, Twist};

use super::colliders::robot_body;
use super::{SimOutput, World};
use crate::robot::Ride;
use crate::SimError;

impl World {
    /// Starts an elevator ride, once a person has confirmed it: the robot must stand in the
    /// lobby of `elevator` on its floor, and the elevator must serve `to_floor`. The robot
    /// leaves its floor at once and stands in the lobby of `to_floor` after the ride time
    /// (`ride_s_per_floor` per floor of difference; waiting for the car is the confirming
    /// person's part). Returns when it will arrive. Refusals are counted.
    pub fn ride_elevator(
        &mut self,
        robot: &str,
        elevator: &str,
        to_floor: i32,
    ) -> Result<SimTime, SimError> {
        let result = self.try_ride(robot, elevator, to_floor);
        if result.is_err() {
            self.refused += 1;
        }
        result
    }

    fn try_ride(
        &mut self,
        robot: &str,
        elevator: &str,
        to_floor: i32,
    ) -> Result<SimTime, SimError> {
        const LOBBY_RADIUS_M: f64 = 1.0;
        let ri = self
            .robot_index(robot)
            .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?;
        let ei = self
            .elevators
            .iter()
            .position(|e| e.name == elevator)
            .ok_or_else(|| SimError::UnknownElevator(elevator.to_string()))?;
        let r = &self.robots[ri];
        let refuse = |detail: String| SimError::ElevatorRefused {
            robot: robot.to_string(),
            detail,
        };
        if r.ride.is_some() {
            return Err(refuse("it is already riding".into()));
        }
        let e = &self.elevators[ei];
        let from_level = self.floors[r.floor].level;
        let Some(&(_, lobby)) = e.stops.iter().find(|(fi, _)| *fi == r.floor) else {
            return Err(refuse(format!(
                "elevator {elevator} does not stop at floor {from_level}"
            )));
        };
        let gap = (lobby.x - r.pose.x).hypot(lobby.y - r.pose.y);
        if gap > LOBBY_RADIUS_M {
            return Err(refuse(format!(
                "it is {gap:.2} m from the lobby of elevator {elevator} (must be within {LOBBY_RADIUS_M} m)"
            )));
        }
        let Some(&(to_fi, _)) = e
            .stops
            .iter()
            .find(|(fi, _)| self.floors[*fi].level == to_floor)
        else {
            return Err(refuse(format!(
                "elevator {elevator} does not stop at floor {to_floor}"
            )));
        };
        if to_fi == r.floor {
            return Err(refuse(format!("it is already on floor {to_floor}")));
        }
        let ride_s = e.ride_s_per_floor * f64::from((to_floor - from_level).abs());
        let steps = ((ride_s / self.cfg.physics_dt_s).round() as u64).max(1);
        self.remove_robot_body(ri);
        self.robots[ri].ride = Some(Ride {
            elevator: ei,
            to_floor: to_fi,
            arrive_step: self.step + steps,
        });
        Ok(SimTime(
            self.now().0 + (steps as f64 * self.cfg.physics_dt_s * 1000.0).round() as i64,
        ))
    }

    fn remove_robot_body(&mut self, ri: usize) {
        let r = &mut self.robots[ri];
        if let Some((bh, _)) = r.body.take() {
            let floor = &mut self.floors[r.floor];
            floor.phys.remove_body(bh);
            floor.movers -= 1;
        }
        r.touching.clear();
        r.velocity = (0.0, 0.0, 0.0);
    }

    pub(super) fn arrive(&mut self, ri: usize) {
        let Some(ride) = self.robots[ri].ride.take() else {
            return;
        };
        let e = &self.elevators[ride.elevator];
        let Some(&(fi, lobby)) = e.stops.iter().find(|(fi, _)| *fi == ride.to_floor) else {
            return;
        };
        let name = e.name.clone();
        let body = robot_body(&mut self.floors[fi], &self.cfg.robot, ri, lobby);
        let level = self.floors[fi].level;
        let r = &mut self.robots[ri];
        r.body = Some(body);
        r.floor = fi;
        r.pose = lobby;
        r.velocity = (0.0, 0.0, 0.0);
        r.touching.clear();
        // Odometry restarts from the lobby pose: the robot relocalises on the new floor.
        r.odom.pose = lobby;
        r.cmd = Twist::default();
        self.outbox.push(SimOutput::Elevator {
            robot: r.id.clone(),
            ride: ElevatorRide::Arrived {
                elevator: name,
                floor: level,
            },
        });
    }
}
