//! The building as the rest of the system reads it: floors with walls, doors, named locations
//! and furniture, elevators joining floors. These are the *validated* types: a [`Building`]
//! only exists after [`crate::load`] (or [`Building::from_toml_str`]) has checked it, so every
//! name it refers to exists and every number is finite.
//!
//! Units: metres, seconds, radians. Frame: each floor has the same map frame (x east, y north,
//! θ counter-clockwise from +x), so an elevator shaft has the same coordinates on every floor.
//!
//! Heights: furniture is described per *height band*: a part occupies its footprint from
//! `bottom_m` to `top_m` above the floor. A sensor or a robot at height h is blocked by the
//! parts whose band contains h (see [`HeightBand::contains`]); a robot of height H cannot
//! pass through any part whose band overlaps [0, H] (see [`HeightBand::overlaps`]). So a table
//! is four *legs* (band 0–0.71 m, small squares) and a *top* (band 0.71–0.75 m, the whole
//! rectangle): a planar laser at 0.3 m sees only the legs, a depth camera seeing 0–1.5 m sees
//! the top as well, and a 1 m tall robot cannot drive under the top.

use serde::Serialize;

use crate::geometry::{Point, Pose, Rect, Shape};

/// A building: its floors and the elevators between them.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Building {
    /// A human name for the building.
    pub name: String,
    /// Floors, in increasing level.
    pub floors: Vec<Floor>,
    /// Elevators joining floors.
    pub elevators: Vec<Elevator>,
    /// A hand-made navigation graph, if the file has one: the planner then uses it instead of
    /// the roadmap it derives from the walls.
    pub navigation: Option<NavGraph>,
}

/// A hand-made navigation graph (the file's `[navigation]`). Named locations are nodes of it
/// too, by name; elevators join their lobbies as always.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NavGraph {
    pub nodes: Vec<NavNode>,
    /// Each edge joins two nodes of one floor, by node id or location name.
    pub edges: Vec<NavEdge>,
}

/// A node of a [`NavGraph`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NavNode {
    /// Unique among nodes and location names.
    pub id: String,
    pub floor: i32,
    pub at: Point,
}

/// An edge of a [`NavGraph`]: a straight drive between `a` and `b` (node ids or location
/// names) on `floor`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NavEdge {
    pub floor: i32,
    pub a: String,
    pub b: String,
}

/// One floor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Floor {
    /// The floor number (as in the robots' `floor` field and in room numbers: 7 for 7005).
    pub level: i32,
    /// A human name ("Floor 7").
    pub name: String,
    /// Walls as line segments of no thickness (the CoBot vector-map form). Robots and sensors
    /// are blocked by walls at every height.
    pub walls: Vec<Wall>,
    /// Doorways: openings in the walls, always open. Informative for rendering and for the
    /// simulator (which may close them); the planner sees only walls.
    pub doors: Vec<Door>,
    /// Named places where a robot can be sent; each has the pose where the robot stops.
    pub locations: Vec<Location>,
    /// Furniture, each a set of parts with a footprint and a height band.
    pub furniture: Vec<Furniture>,
}

/// A wall segment from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Wall {
    pub a: Point,
    pub b: Point,
}

/// A doorway: the opening between `a` and `b` (the two jambs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Door {
    /// Unique on its floor.
    pub name: String,
    pub a: Point,
    pub b: Point,
    /// The location (room) this door leads into, if any.
    pub room: Option<String>,
}

impl Door {
    /// The width of the opening, metres.
    pub fn width_m(&self) -> f64 {
        self.a.dist(self.b)
    }

    /// The middle of the opening.
    pub fn center(&self) -> Point {
        self.a.lerp(self.b, 0.5)
    }
}

/// What kind of place a location is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LocationKind {
    /// An office, named by its number ("7005").
    Office,
    Kitchen,
    /// A printer or copy room.
    Printer,
    Lab,
    /// A meeting or conference room.
    Meeting,
    /// An open area: lounge, atrium, café.
    Lounge,
    /// Where the robot waits for an elevator on this floor (referenced by [`ElevatorStop`]).
    ElevatorLobby,
    /// A robot's charging dock: its home.
    Dock,
    /// The end of a dead-end corridor or alcove (useful for tests of blocked paths).
    DeadEnd,
    Other,
}

impl LocationKind {
    pub fn as_str(self) -> &'static str {
        match self {
            LocationKind::Office => "office",
            LocationKind::Kitchen => "kitchen",
            LocationKind::Printer => "printer",
            LocationKind::Lab => "lab",
            LocationKind::Meeting => "meeting",
            LocationKind::Lounge => "lounge",
            LocationKind::ElevatorLobby => "elevator_lobby",
            LocationKind::Dock => "dock",
            LocationKind::DeadEnd => "dead_end",
            LocationKind::Other => "other",
        }
    }
}

/// A named place. Names are unique in the whole building (tasks name places by this alone).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Location {
    /// "7005", "kitchen-7", "dock-1", "elevator-A-7".
    pub name: String,
    pub kind: LocationKind,
    /// The floor's level.
    pub floor: i32,
    /// Where the robot stops (and which way it faces) when it is sent here.
    pub pose: Pose,
    /// The room's extent, for rendering and for "which room is this point in" (optional).
    pub area: Option<Rect>,
}

/// A vertical interval above the floor, metres: `bottom_m` ≤ z ≤ `top_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HeightBand {
    pub bottom_m: f64,
    pub top_m: f64,
}

impl HeightBand {
    pub const fn new(bottom_m: f64, top_m: f64) -> Self {
        Self { bottom_m, top_m }
    }

    /// Whether a horizontal sensing plane at height `z_m` cuts this band (a planar laser at
    /// 0.3 m sees the parts with `contains(0.3)`).
    pub fn contains(&self, z_m: f64) -> bool {
        self.bottom_m <= z_m && z_m <= self.top_m
    }

    /// Whether this band overlaps [`lo_m`, `hi_m`]: a robot of height H is blocked by the parts
    /// with `overlaps(0.0, H)`; a depth camera seeing 0–1.5 m sees `overlaps(0.0, 1.5)`.
    pub fn overlaps(&self, lo_m: f64, hi_m: f64) -> bool {
        self.bottom_m <= hi_m && lo_m <= self.top_m
    }
}

/// What a piece of furniture is (its parts say where it is).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FurnitureKind {
    /// A table or desk: legs and a top.
    Table,
    /// A legged chair: legs, seat, optional backrest.
    Chair,
    /// A sofa: solid down to the floor.
    Sofa,
    /// A potted plant: a small pot low, wider foliage above.
    Plant,
    /// A cabinet, printer, shelf or other solid box.
    Cabinet,
    /// Any other object, described by its parts alone.
    Other,
}

impl FurnitureKind {
    pub fn as_str(self) -> &'static str {
        match self {
            FurnitureKind::Table => "table",
            FurnitureKind::Chair => "chair",
            FurnitureKind::Sofa => "sofa",
            FurnitureKind::Plant => "plant",
            FurnitureKind::Cabinet => "cabinet",
            FurnitureKind::Other => "other",
        }
    }
}

/// One piece of furniture.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Furniture {
    /// Unique on its floor.
    pub id: String,
    pub kind: FurnitureKind,
    /// Its solid parts: each a footprint occupied over a height band.
    pub parts: Vec<FurniturePart>,
}

/// A solid part of a piece of furniture: `shape` (never a segment) from `band.bottom_m` to
/// `band.top_m` above the floor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FurniturePart {
    /// What this part is ("leg", "top", "seat", "back", "pot", "foliage", "body").
    pub name: String,
    pub shape: Shape,
    pub band: HeightBand,
}

impl Furniture {
    /// The bounding rectangle of all parts.
    pub fn bounds(&self) -> Option<Rect> {
        self.parts
            .iter()
            .map(|p| p.shape.bounds())
            .reduce(|a, b| a.union(&b))
    }
}

/// An elevator: a shaft with the same footprint on every floor it serves.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Elevator {
    /// Unique in the building ("A").
    pub name: String,
    /// The car's footprint (a closed box to the planner: robots wait at the lobby).
    pub shaft: Rect,
    /// Mean time from arriving at a lobby to being inside the car, seconds (waiting for the
    /// car and for someone to press the button, as the CoBots ask for help).
    pub wait_s: f64,
    /// Travel time per floor of height difference, seconds.
    pub ride_s_per_floor: f64,
    /// The floors it serves, each with the lobby location where a robot waits.
    pub stops: Vec<ElevatorStop>,
}

impl Elevator {
    /// Time from arriving at the lobby on `from` to standing at the lobby on `to`, seconds.
    pub fn ride_time_s(&self, from: i32, to: i32) -> f64 {
        self.wait_s + self.ride_s_per_floor * f64::from((to - from).abs())
    }
}

/// A floor an elevator serves, and where on that floor a robot waits for it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ElevatorStop {
    pub floor: i32,
    /// Name of a location of kind `elevator_lobby` (usually) on that floor.
    pub lobby: String,
}

impl Building {
    /// The floor with this level.
    pub fn floor(&self, level: i32) -> Option<&Floor> {
        self.floors.iter().find(|f| f.level == level)
    }

    /// Every named location of every floor, floor by floor in file order.
    pub fn locations(&self) -> impl Iterator<Item = &Location> {
        self.floors.iter().flat_map(|f| f.locations.iter())
    }

    /// The location with this name.
    pub fn location(&self, name: &str) -> Option<&Location> {
        self.locations().find(|l| l.name == name)
    }

    /// The robots' charging docks (homes), in file order.
    pub fn docks(&self) -> impl Iterator<Item = &Location> {
        self.locations().filter(|l| l.kind == LocationKind::Dock)
    }

    /// The offices of floor `level`, in file order.
    pub fn offices(&self, level: i32) -> Vec<&Location> {
        self.floor(level)
            .map(|f| {
                f.locations
                    .iter()
                    .filter(|l| l.kind == LocationKind::Office)
                    .collect()
            })
            .unwrap_or_default()
    }
}

impl Floor {
    /// Everything on this floor that blocks a robot `robot_height_m` tall: walls, furniture
    /// parts whose band overlaps [0, height], and elevator shafts (passed in, since they
    /// belong to the building).
    pub fn obstacles(&self, robot_height_m: f64, shafts: &[Rect]) -> Vec<Shape> {
        let mut out: Vec<Shape> = self
            .walls
            .iter()
            .map(|w| Shape::Segment { a: w.a, b: w.b })
            .collect();
        for f in &self.furniture {
            for part in &f.parts {
                if part.band.overlaps(0.0, robot_height_m) {
                    out.push(part.shape.clone());
                }
            }
        }
        out.extend(shafts.iter().map(|r| Shape::Rect(*r)));
        out
    }

    /// What a horizontal sensor plane at `z_m` cuts: walls and the furniture parts whose band
    /// contains `z_m` (e.g. a planar laser at 0.3 m).
    pub fn obstacles_at_height(&self, z_m: f64) -> Vec<Shape> {
        let mut out: Vec<Shape> = self
            .walls
            .iter()
            .map(|w| Shape::Segment { a: w.a, b: w.b })
            .collect();
        for f in &self.furniture {
            for part in &f.parts {
                if part.band.contains(z_m) {
                    out.push(part.shape.clone());
                }
            }
        }
        out
    }

    /// The location of this floor with this name.
    pub fn location(&self, name: &str) -> Option<&Location> {
        self.locations.iter().find(|l| l.name == name)
    }
}
