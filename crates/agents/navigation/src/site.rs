//! What navigation knows of the building: the checked [`Building`], the planner's [`NavMap`]
//! built from it, and for each floor the [`LikelihoodField`] localization weighs scans with
//! (walls and the furniture parts the sensor sees). Built once and shared by every robot's core.

use std::collections::HashMap;

use umr_map::geometry::bounds_of;
use umr_map::{Building, Elevator, Floor, NavMap, PlannerConfig, Point, Pose, Rect, Shape};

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
    /// The laser plane's fields, for localizing with the laser while the sensor that feeds the
    /// safety layer is the depth camera (`localization.use_laser`); empty otherwise.
    laser_fields: HashMap<i32, LikelihoodField>,
    outlines: HashMap<i32, Outline>,
}

/// The outline of everything on a floor the robot's body can touch (walls, and the parts of
/// furniture within its height), as points every few centimetres, bucketed for a query
/// around the robot. The safety layer adds them (placed by the pose estimate) to what the
/// camera sees, so that it knows the walls beside and behind the robot — a wall end it turns
/// round, a door jamb — which the camera's 57° never showed it or which are nearer than its
/// 0.5 m minimum range.
#[derive(Debug, Default)]
pub struct Outline {
    cells: HashMap<(i64, i64), Vec<Point>>,
}

/// Spacing of the outline's points, and the side of its buckets, metres.
const OUTLINE_STEP_M: f64 = 0.04;
const OUTLINE_CELL_M: f64 = 0.5;

impl Outline {
    fn cell(p: Point) -> (i64, i64) {
        (
            (p.x / OUTLINE_CELL_M).floor() as i64,
            (p.y / OUTLINE_CELL_M).floor() as i64,
        )
    }

    fn add_segment(&mut self, a: Point, b: Point) {
        let n = (a.dist(b) / OUTLINE_STEP_M).ceil().max(1.0) as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let p = Point::new(a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t);
            self.cells.entry(Self::cell(p)).or_default().push(p);
        }
    }

    fn add_shape(&mut self, s: &Shape) {
        match s {
            Shape::Segment { a, b } => self.add_segment(*a, *b),
            Shape::Rect(r) => {
                let c = [
                    r.min,
                    Point::new(r.max.x, r.min.y),
                    r.max,
                    Point::new(r.min.x, r.max.y),
                ];
                for k in 0..4 {
                    self.add_segment(c[k], c[(k + 1) % 4]);
                }
            }
            Shape::Polygon(v) => {
                for k in 0..v.len() {
                    self.add_segment(v[k], v[(k + 1) % v.len()]);
                }
            }
            Shape::Circle { center, radius } => {
                let n = ((std::f64::consts::TAU * radius) / OUTLINE_STEP_M)
                    .ceil()
                    .max(8.0) as usize;
                for k in 0..n {
                    let a = std::f64::consts::TAU * k as f64 / n as f64;
                    let p = Point::new(center.x + radius * a.cos(), center.y + radius * a.sin());
                    self.cells.entry(Self::cell(p)).or_default().push(p);
                }
            }
        }
    }

    /// Calls `f` with every outline point within `r_m` of `at`.
    pub fn near(&self, at: Point, r_m: f64, mut f: impl FnMut(Point)) {
        let lo = Self::cell(Point::new(at.x - r_m, at.y - r_m));
        let hi = Self::cell(Point::new(at.x + r_m, at.y + r_m));
        for i in lo.0..=hi.0 {
            for j in lo.1..=hi.1 {
                if let Some(ps) = self.cells.get(&(i, j)) {
                    for p in ps {
                        if p.dist(at) <= r_m {
                            f(*p);
                        }
                    }
                }
            }
        }
    }
}

impl Site {
    /// Builds the planner (robot radius and height from `planner`) and the likelihood fields
    /// for the sensor `cfg` names.
    pub fn build(building: Building, planner: &PlannerConfig, cfg: &NavConfig) -> Site {
        let nav = NavMap::build(&building, planner);
        let mut fields = HashMap::new();
        let mut laser_fields = HashMap::new();
        let mut outlines = HashMap::new();
        for f in &building.floors {
            outlines.insert(f.level, floor_outline(f, planner.robot_height_m));
            let field = |shapes: Vec<Shape>| field_of(&shapes, cfg.localization.field_cell_m);
            let laser = || field(f.obstacles_at_height(LASER_HEIGHT_M));
            match cfg.sensor {
                SensorChoice::Scan => {
                    fields.insert(f.level, field(camera_shapes(f)));
                    if cfg.localization.use_laser {
                        laser_fields.insert(f.level, laser());
                    }
                }
                SensorChoice::Laser => {
                    fields.insert(f.level, laser());
                }
            }
        }
        Site {
            building,
            nav,
            fields,
            laser_fields,
            outlines,
        }
    }

    /// The field of the sensor that feeds the safety layer (`sensor`).
    pub fn field(&self, floor: i32) -> Option<&LikelihoodField> {
        self.fields.get(&floor)
    }

    /// The laser plane's field, when localization uses the laser beside the depth camera.
    pub fn laser_field(&self, floor: i32) -> Option<&LikelihoodField> {
        self.laser_fields.get(&floor)
    }

    /// What the robot's body can touch on `floor`, as outline points.
    pub fn outline(&self, floor: i32) -> Option<&Outline> {
        self.outlines.get(&floor)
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

/// The walls and the furniture in the robot's height band (`robot_height_m`) of floor `f`, as
/// the safety layer's outline.
fn floor_outline(f: &Floor, robot_height_m: f64) -> Outline {
    let mut o = Outline::default();
    for w in &f.walls {
        o.add_segment(w.a, w.b);
    }
    for fu in &f.furniture {
        for p in &fu.parts {
            if p.band.overlaps(0.0, robot_height_m) {
                o.add_shape(&p.shape);
            }
        }
    }
    o
}

/// What the depth camera sees of floor `f`: its walls and the furniture parts in the
/// camera's band.
fn camera_shapes(f: &Floor) -> Vec<Shape> {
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

/// A likelihood field of `shapes` over their bounds, in cells of `cell_m`.
fn field_of(shapes: &[Shape], cell_m: f64) -> LikelihoodField {
    let bounds = bounds_of(shapes.iter().flat_map(|s| {
        let r = s.bounds();
        [r.min, r.max]
    }))
    .unwrap_or(Rect::from_corners(
        Point::new(0.0, 0.0),
        Point::new(1.0, 1.0),
    ));
    LikelihoodField::build(shapes, bounds, cell_m, 1.0)
}
