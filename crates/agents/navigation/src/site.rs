//! What navigation knows of the building: the checked [`Building`], the planner's [`NavMap`]
//! built from it, and for each floor the [`LikelihoodField`] localization weighs scans with
//! (walls and the furniture parts the sensor sees). Built once and shared by every robot's core.

use std::collections::HashMap;

use umr_map::geometry::bounds_of;
use umr_map::{Building, Elevator, NavMap, PlannerConfig, Point, Pose, Rect, Shape};

use crate::config::{NavConfig, SensorChoice};
use crate::localize::LikelihoodField;

/// Heights the depth camera sees (sim default: 0.05–1.5 m) and the planar laser's plane.
pub const CAMERA_BAND_M: (f64, f64) = (0.05, 1.5);
pub const LASER_HEIGHT_M: f64 = 0.3;

/// The planner navigation drives by. Today it is the map's default (0.10 m margin from walls
/// and furniture): a 0.15 m margin was tried to stop robots brushing wall ends when turning,
/// but it left a robot stuck in a corridor; the one place to change it is here.
pub fn driving_planner() -> PlannerConfig {
    PlannerConfig {
        margin_m: 0.10,
        ..PlannerConfig::default()
    }
}

#[derive(Debug)]
pub struct Site {
    pub building: Building,
    pub nav: NavMap,
    fields: HashMap<i32, LikelihoodField>,
}

impl Site {
    /// Builds the planner (robot radius and height from `planner`) and the likelihood fields
    /// for the sensor `cfg` names.
    pub fn build(building: Building, planner: &PlannerConfig, cfg: &NavConfig) -> Site {
        let nav = NavMap::build(&building, planner);
        let mut fields = HashMap::new();
        for f in &building.floors {
            let shapes: Vec<Shape> = match cfg.sensor {
                SensorChoice::Scan => {
                    let mut s: Vec<Shape> = f
                        .walls
                        .iter()
                        .map(|w| Shape::Segment { a: w.a, b: w.b })
                        .collect();
                    for fu in &f.furniture {
                        for p in &fu.parts {
                            if p.band.overlaps(CAMERA_BAND_M.0, CAMERA_BAND_M.1) {
                                s.push(p.shape.clone());
                            }
                        }
                    }
                    s
                }
                SensorChoice::Laser => f.obstacles_at_height(LASER_HEIGHT_M),
            };
            let bounds = bounds_of(shapes.iter().flat_map(|s| {
                let r = s.bounds();
                [r.min, r.max]
            }))
            .unwrap_or(Rect::from_corners(
                Point::new(0.0, 0.0),
                Point::new(1.0, 1.0),
            ));
            fields.insert(
                f.level,
                LikelihoodField::build(&shapes, bounds, cfg.localization.field_cell_m, 1.0),
            );
        }
        Site {
            building,
            nav,
            fields,
        }
    }

    pub fn field(&self, floor: i32) -> Option<&LikelihoodField> {
        self.fields.get(&floor)
    }

    /// The elevator whose shaft holds `p` on floor `floor`, if it serves that floor.
    pub fn elevator_at(&self, floor: i32, p: Point) -> Option<&Elevator> {
        self.building
            .elevators
            .iter()
            .find(|e| e.shaft.contains(p) && e.stops.iter().any(|s| s.floor == floor))
    }

    /// Where a robot waits for `elevator` on `floor`.
    pub fn lobby(&self, elevator: &Elevator, floor: i32) -> Option<Pose> {
        let stop = elevator.stops.iter().find(|s| s.floor == floor)?;
        self.building.location(&stop.lobby).map(|l| l.pose)
    }
}
