//! Reading a map file: TOML → [`BuildingFile`] → checked [`Building`]. Every problem is
//! collected (not just the first) and reported with the file, the floor and the item.
//!
//! Two stages: the *structure* (numbers finite, names unique, references resolve, templates
//! complete) and, when the structure is sound, the *geometry*, which needs the planner's
//! free-space grid: every location's stop pose must keep the robot's clearance from walls
//! and furniture, and every location must be reachable from the first dock (through
//! elevators, across floors).

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::Path;

use crate::file::{BuildingFile, FurnitureFile, NavigationFile, PartFile, Side, FORMAT_VERSION};
use crate::geometry::{Point, Pose, Rect, Shape};
use crate::model::{
    Building, Door, Elevator, ElevatorStop, Floor, Furniture, FurnitureKind, FurniturePart,
    HeightBand, Location, LocationKind, NavEdge, NavGraph, NavNode, Wall,
};
use crate::plan::{NavMap, PlannerConfig};

/// How bad a problem is: errors make the map unusable, warnings are worth a look.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    Error,
    Warning,
}

/// One problem found in a map file: where it is and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub severity: Severity,
    /// The file (or the name given to a string source).
    pub file: String,
    /// The floor's level, when the problem is on a floor.
    pub floor: Option<i32>,
    /// The item: `location "7005"`, `wall #12`, `elevator "A"`, `furniture "7005-desk"`.
    pub item: String,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        write!(f, "{sev}: {}", self.file)?;
        if let Some(level) = self.floor {
            write!(f, ": floor {level}")?;
        }
        write!(f, ": {}: {}", self.item, self.message)
    }
}

/// Why a map could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("cannot read map file {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file} is not a valid map file: {message}")]
    Syntax { file: String, message: String },
    #[error("{file} has {} error(s):\n{}", count_errors(.problems), list(.problems))]
    Invalid {
        file: String,
        problems: Vec<Problem>,
    },
}

fn count_errors(problems: &[Problem]) -> usize {
    problems
        .iter()
        .filter(|p| p.severity == Severity::Error)
        .count()
}

fn list(problems: &[Problem]) -> String {
    let lines: Vec<String> = problems.iter().map(|p| format!("  {p}")).collect();
    lines.join("\n")
}

/// A loaded building with what the checks found (warnings only; errors fail the load).
#[derive(Debug, Clone)]
pub struct Loaded {
    pub building: Building,
    pub warnings: Vec<Problem>,
}

/// Loads and checks the map file at `path` with the default robot ([`PlannerConfig::default`]).
pub fn load(path: impl AsRef<Path>) -> Result<Building, MapError> {
    load_with(path, &PlannerConfig::default()).map(|l| l.building)
}

/// Loads and checks the map file at `path` for the robot described by `config`.
pub fn load_with(path: impl AsRef<Path>, config: &PlannerConfig) -> Result<Loaded, MapError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| MapError::Io {
        file: file.clone(),
        source,
    })?;
    parse(&text, &file, config)
}

impl Building {
    /// Parses and checks a map held in a string; `source` names it in problems.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Building, MapError> {
        parse(text, source, &PlannerConfig::default()).map(|l| l.building)
    }
}

/// Parses and checks map text; `source` names it in problems.
pub fn parse(text: &str, source: &str, config: &PlannerConfig) -> Result<Loaded, MapError> {
    let raw: BuildingFile = toml::from_str(text).map_err(|e| MapError::Syntax {
        file: source.to_string(),
        message: e.to_string().trim_end().to_string(),
    })?;
    check(&raw, source, config, Some(text))
}

/// Checks a parsed file and builds the [`Building`].
pub fn from_file(
    raw: &BuildingFile,
    source: &str,
    config: &PlannerConfig,
) -> Result<Loaded, MapError> {
    check(raw, source, config, None)
}

/// [`from_file`], with the file's text when there is one, so problems can name lines.
fn check(
    raw: &BuildingFile,
    source: &str,
    config: &PlannerConfig,
    text: Option<&str>,
) -> Result<Loaded, MapError> {
    let line_starts = text.map_or_else(Vec::new, |t| {
        std::iter::once(0)
            .chain(t.match_indices('\n').map(|(i, _)| i + 1))
            .collect()
    });
    let mut c = Checker {
        file: source.to_string(),
        problems: Vec::new(),
        line_starts,
        node_items: HashMap::new(),
        edge_items: Vec::new(),
    };
    let building = c.structure(raw);
    if count_errors(&c.problems) == 0 {
        c.geometry(&building, config);
    }
    if count_errors(&c.problems) > 0 {
        return Err(MapError::Invalid {
            file: source.to_string(),
            problems: c.problems,
        });
    }
    Ok(Loaded {
        building,
        warnings: c.problems,
    })
}

struct Checker {
    file: String,
    problems: Vec<Problem>,
    /// Byte offset of each line of the file's text (empty without a text).
    line_starts: Vec<usize>,
    /// How problems name the navigation graph's nodes (by id) and edges (in model order).
    node_items: HashMap<String, String>,
    edge_items: Vec<String>,
}

fn rect_of(v: &[f64; 4]) -> Rect {
    Rect::from_corners(Point::new(v[0], v[1]), Point::new(v[2], v[3]))
}

fn pt(v: &[f64; 2]) -> Point {
    Point::new(v[0], v[1])
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Default sizes of the furniture templates, metres.
pub mod template {
    /// Table top height.
    pub const TABLE_HEIGHT_M: f64 = 0.75;
    /// Table top thickness: the top's band is [height - this, height].
    pub const TABLE_TOP_M: f64 = 0.04;
    /// Side of a table or chair leg's square footprint.
    pub const LEG_M: f64 = 0.05;
    /// How far a table's legs stand inside the top's outline (the top overhangs them: a
    /// planar laser sees the legs, not the edge the robot would hit).
    pub const TABLE_OVERHANG_M: f64 = 0.08;
    /// Chair seat height (top of the seat).
    pub const SEAT_HEIGHT_M: f64 = 0.47;
    /// Seat thickness.
    pub const SEAT_M: f64 = 0.05;
    /// Backrest top height.
    pub const BACK_HEIGHT_M: f64 = 0.9;
    /// Backrest thickness.
    pub const BACK_M: f64 = 0.06;
    /// Sofa height.
    pub const SOFA_HEIGHT_M: f64 = 0.8;
    /// Plant: pot height; the pot's radius is half the foliage radius.
    pub const POT_HEIGHT_M: f64 = 0.4;
    /// Plant height (top of the foliage).
    pub const PLANT_HEIGHT_M: f64 = 1.6;
    /// Cabinet height.
    pub const CABINET_HEIGHT_M: f64 = 1.0;
}

fn part(name: &str, shape: Shape, bottom: f64, top: f64) -> FurniturePart {
    FurniturePart {
        name: name.into(),
        shape,
        band: HeightBand::new(bottom, top),
    }
}

/// Four square legs `inset` inside the corners of `r`, band [0, top].
fn legs(r: &Rect, top: f64, inset: f64) -> Vec<FurniturePart> {
    let l = template::LEG_M.min(r.width() / 3.0).min(r.height() / 3.0);
    let inset = inset
        .min((r.width() - 2.0 * l) / 4.0)
        .min((r.height() - 2.0 * l) / 4.0)
        .max(0.0);
    let xs = [r.min.x + inset, r.max.x - l - inset];
    let ys = [r.min.y + inset, r.max.y - l - inset];
    let mut out = Vec::new();
    for y in ys {
        for x in xs {
            out.push(part(
                "leg",
                Shape::Rect(Rect::from_corners(
                    Point::new(x, y),
                    Point::new(x + l, y + l),
                )),
                0.0,
                top,
            ));
        }
    }
    out
}

impl Checker {
    fn err(&mut self, floor: Option<i32>, item: impl Into<String>, message: impl Into<String>) {
        self.problems.push(Problem {
            severity: Severity::Error,
            file: self.file.clone(),
            floor,
            item: item.into(),
            message: message.into(),
        });
    }

    fn warn(&mut self, floor: Option<i32>, item: impl Into<String>, message: impl Into<String>) {
        self.problems.push(Problem {
            severity: Severity::Warning,
            file: self.file.clone(),
            floor,
            item: item.into(),
            message: message.into(),
        });
    }

    fn structure(&mut self, raw: &BuildingFile) -> Building {
        if raw.format != FORMAT_VERSION {
            self.err(
                None,
                "format",
                format!(
                    "format version {} is not supported (this reader knows {FORMAT_VERSION})",
                    raw.format
                ),
            );
        }
        if raw.floors.is_empty() {
            self.err(None, "floors", "the building has no floors");
        }
        let mut levels = HashSet::new();
        let mut names: HashMap<String, i32> = HashMap::new();
        let mut floors = Vec::new();
        for f in &raw.floors {
            if !levels.insert(f.level) {
                self.err(Some(f.level), "floor", "another floor has the same level");
            }
            floors.push(self.floor(f, &mut names));
        }
        floors.sort_by_key(|f: &Floor| f.level);

        let mut elevators = Vec::new();
        let mut elevator_names = HashSet::new();
        for e in &raw.elevators {
            let item = format!("elevator {:?}", e.name);
            if e.name.trim().is_empty() {
                self.err(None, &item, "elevator has no name");
            }
            if !elevator_names.insert(e.name.clone()) {
                self.err(None, &item, "another elevator has the same name");
            }
            if !all_finite(&e.shaft) {
                self.err(None, &item, "shaft has a non-finite coordinate");
            }
            let shaft = rect_of(&e.shaft);
            if shaft.width() <= 0.0 || shaft.height() <= 0.0 {
                self.err(None, &item, "shaft rectangle has no area");
            }
            if !(e.wait_s.is_finite() && e.wait_s >= 0.0) {
                self.err(
                    None,
                    &item,
                    format!("wait_s must be a finite number ≥ 0, got {}", e.wait_s),
                );
            }
            if !(e.ride_s_per_floor.is_finite() && e.ride_s_per_floor > 0.0) {
                self.err(
                    None,
                    &item,
                    format!(
                        "ride_s_per_floor must be a finite number > 0, got {}",
                        e.ride_s_per_floor
                    ),
                );
            }
            if e.stops.len() < 2 {
                self.err(
                    None,
                    &item,
                    format!("an elevator needs at least 2 stops, has {}", e.stops.len()),
                );
            }
            let mut stop_floors = HashSet::new();
            for s in &e.stops {
                if !levels.contains(&s.floor) {
                    self.err(
                        None,
                        &item,
                        format!("stop on floor {} which does not exist", s.floor),
                    );
                    continue;
                }
                if !stop_floors.insert(s.floor) {
                    self.err(
                        Some(s.floor),
                        &item,
                        "two stops on the same floor".to_string(),
                    );
                }
                match names.get(&s.lobby) {
                    None => self.err(
                        Some(s.floor),
                        &item,
                        format!("lobby {:?} is not a location", s.lobby),
                    ),
                    Some(&lf) if lf != s.floor => self.err(
                        Some(s.floor),
                        &item,
                        format!(
                            "lobby {:?} is on floor {lf}, not on floor {}",
                            s.lobby, s.floor
                        ),
                    ),
                    Some(_) => {}
                }
            }
            elevators.push(Elevator {
                name: e.name.clone(),
                shaft,
                wait_s: e.wait_s,
                ride_s_per_floor: e.ride_s_per_floor,
                stops: e
                    .stops
                    .iter()
                    .map(|s| ElevatorStop {
                        floor: s.floor,
                        lobby: s.lobby.clone(),
                    })
                    .collect(),
            });
        }
        // Door rooms refer to locations anywhere in the building's name space.
        for f in &floors {
            for d in &f.doors {
                if let Some(room) = &d.room {
                    if f.location(room).is_none() {
                        let msg = match names.get(room) {
                            Some(other) => format!("room {room:?} is on floor {other}"),
                            None => format!("room {room:?} is not a location"),
                        };
                        self.err(Some(f.level), format!("door {:?}", d.name), msg);
                    }
                }
            }
        }
        if !floors
            .iter()
            .any(|f| f.locations.iter().any(|l| l.kind == LocationKind::Dock))
        {
            self.err(
                None,
                "docks",
                "the building has no location of kind \"dock\" (the robots' home)",
            );
        }
        let navigation = raw
            .navigation
            .as_ref()
            .map(|n| self.navigation(n, &levels, &names));
        Building {
            name: raw.name.clone(),
            floors,
            elevators,
            navigation,
        }
    }

    /// ` (line N)` for a span of the file's text, or nothing without a text.
    fn line(&self, span: std::ops::Range<usize>) -> String {
        if self.line_starts.is_empty() || span.is_empty() {
            return String::new();
        }
        let line = self.line_starts.partition_point(|&s| s <= span.start);
        format!(" (line {line})")
    }

    /// The `[navigation]` section: ids, floors, numbers and the edges' ends.
    fn navigation(
        &mut self,
        raw: &NavigationFile,
        levels: &HashSet<i32>,
        names: &HashMap<String, i32>,
    ) -> NavGraph {
        let mut nodes = Vec::new();
        let mut floor_of: HashMap<String, i32> = HashMap::new();
        for (i, sn) in raw.nodes.iter().enumerate() {
            let n = sn.get_ref();
            let item = format!(
                "navigation node #{} {:?}{}",
                i + 1,
                n.id,
                self.line(sn.span())
            );
            let lv = levels.contains(&n.floor).then_some(n.floor);
            if n.id.trim().is_empty() {
                self.err(lv, item, "the node has no id");
            } else if lv.is_none() {
                self.err(None, item, format!("floor {} does not exist", n.floor));
            } else if let Some(lf) = names.get(&n.id) {
                self.err(
                    lv,
                    item,
                    format!("the id is also the name of a location (on floor {lf}); edges name both, so they must differ"),
                );
            } else if floor_of.contains_key(&n.id) {
                self.err(lv, item, "another navigation node has the same id");
            } else if !(n.x.is_finite() && n.y.is_finite()) {
                self.err(lv, item, "non-finite coordinate");
            } else {
                floor_of.insert(n.id.clone(), n.floor);
                self.node_items.insert(n.id.clone(), item);
                nodes.push(NavNode {
                    id: n.id.clone(),
                    floor: n.floor,
                    at: Point::new(n.x, n.y),
                });
            }
        }
        let mut edges = Vec::new();
        let mut seen: HashSet<(String, String)> = HashSet::new();
        for (i, se) in raw.edges.iter().enumerate() {
            let [a, b] = se.get_ref();
            let item = format!(
                "navigation edge #{} [{a:?}, {b:?}]{}",
                i + 1,
                self.line(se.span())
            );
            let end = |x: &str| floor_of.get(x).or_else(|| names.get(x)).copied();
            let (fa, fb) = (end(a), end(b));
            for (name, f) in [(a, fa), (b, fb)] {
                if f.is_none() {
                    self.err(
                        None,
                        &item,
                        format!("unknown node {name:?}: neither a navigation node nor a location"),
                    );
                }
            }
            let (Some(fa), Some(fb)) = (fa, fb) else {
                continue;
            };
            if a == b {
                self.err(Some(fa), item, "the edge joins a node to itself");
            } else if fa != fb {
                self.err(
                    None,
                    item,
                    format!("{a:?} is on floor {fa} and {b:?} on floor {fb}: floors are joined by elevators, not edges"),
                );
            } else {
                let key = if a < b {
                    (a.clone(), b.clone())
                } else {
                    (b.clone(), a.clone())
                };
                if !seen.insert(key) {
                    self.warn(Some(fa), item, "the same two nodes are joined again");
                    continue;
                }
                self.edge_items.push(item);
                edges.push(NavEdge {
                    floor: fa,
                    a: a.clone(),
                    b: b.clone(),
                });
            }
        }
        NavGraph { nodes, edges }
    }

    /// The navigation graph on the floors: nodes clear of obstacles, edges driveable with the
    /// planner's clearance, every location connected to the first dock.
    fn navigation_geometry(
        &mut self,
        b: &Building,
        g: &NavGraph,
        nav: &NavMap,
        config: &PlannerConfig,
    ) {
        let need = config.required_clearance_m();
        for n in &g.nodes {
            let item = self
                .node_items
                .get(&n.id)
                .cloned()
                .unwrap_or_else(|| format!("navigation node {:?}", n.id));
            let exact = nav.exact_clearance_m(n.floor, n.at);
            if exact < config.robot_radius_m {
                let what = nav
                    .nearest_obstacle_name(n.floor, n.at)
                    .unwrap_or_else(|| "an obstacle".into());
                self.err(
                    Some(n.floor),
                    item,
                    format!(
                        "the node ({:.2}, {:.2}) is inside or too close to {what}: {exact:.2} m from it, the robot's radius is {:.2} m",
                        n.at.x, n.at.y, config.robot_radius_m
                    ),
                );
            } else if !nav.is_traversable(n.floor, n.at) {
                self.err(
                    Some(n.floor),
                    item,
                    format!(
                        "the node ({:.2}, {:.2}) has {exact:.2} m clearance; the planner needs {need:.2} m (robot radius + margin)",
                        n.at.x, n.at.y
                    ),
                );
            }
        }
        let at = |name: &str| {
            g.nodes
                .iter()
                .find(|n| n.id == name)
                .map(|n| n.at)
                .or_else(|| b.location(name).map(|l| l.pose.point()))
        };
        for (e, item) in g.edges.iter().zip(self.edge_items.clone()) {
            let (Some(pa), Some(pb)) = (at(&e.a), at(&e.b)) else {
                continue;
            };
            let Some(grid) = nav.grid(e.floor) else {
                continue;
            };
            if grid.segment_free(pa, pb) {
                continue;
            }
            let (c, what) = nav
                .nearest_obstacle_to_segment(e.floor, pa, pb)
                .unwrap_or((0.0, "an obstacle".into()));
            let how = if c < 1e-9 {
                "goes through"
            } else {
                "passes too close to"
            };
            self.err(
                Some(e.floor),
                item,
                format!(
                    "the straight drive from {:?} to {:?} {how} {what} ({c:.2} m from it); edges must keep {:.2} m",
                    e.a,
                    e.b,
                    grid.guaranteed_clearance_m()
                ),
            );
        }
        if count_errors(&self.problems) > 0 {
            return;
        }
        let Some(dock) = b.docks().next() else {
            return;
        };
        let reached = nav.roadmap_reach(&dock.name);
        for l in b.locations() {
            if !nav.roadmap_node(&l.name).is_some_and(|k| reached[k]) {
                self.err(
                    Some(l.floor),
                    format!("location {:?}", l.name),
                    format!(
                        "not connected to the navigation graph: no chain of edges (and elevators) joins it to the dock {:?}",
                        dock.name
                    ),
                );
            }
        }
        for n in &g.nodes {
            if !nav.roadmap_node(&n.id).is_some_and(|k| reached[k]) {
                let item = self.node_items.get(&n.id).cloned().unwrap_or_default();
                self.warn(
                    Some(n.floor),
                    item,
                    format!("no chain of edges joins it to the dock {:?}", dock.name),
                );
            }
        }
    }

    fn floor(&mut self, f: &crate::file::FloorFile, names: &mut HashMap<String, i32>) -> Floor {
        let lv = Some(f.level);
        let mut walls = Vec::new();
        for (i, w) in f.walls.iter().enumerate() {
            let item = format!("wall #{} {:?}", i + 1, w);
            if !all_finite(w) {
                self.err(lv, item, "non-finite coordinate");
                continue;
            }
            let a = Point::new(w[0], w[1]);
            let b = Point::new(w[2], w[3]);
            if a.dist(b) < 1e-6 {
                self.err(lv, item, "wall has zero length");
                continue;
            }
            walls.push(Wall { a, b });
        }
        let mut doors = Vec::new();
        let mut door_names = HashSet::new();
        for d in &f.doors {
            let item = format!("door {:?}", d.name);
            if !door_names.insert(d.name.clone()) {
                self.err(lv, &item, "another door on this floor has the same name");
            }
            if !all_finite(&d.from) || !all_finite(&d.to) {
                self.err(lv, &item, "non-finite coordinate");
                continue;
            }
            let door = Door {
                name: d.name.clone(),
                a: pt(&d.from),
                b: pt(&d.to),
                room: d.room.clone(),
            };
            if door.width_m() < 1e-6 {
                self.err(lv, &item, "door has zero width");
                continue;
            }
            for (i, w) in walls.iter().enumerate() {
                // A wall crossing the opening's inner part closes the door. Jambs touching the
                // door's ends are fine, hence the shrunken opening.
                let a = door.a.lerp(door.b, 0.02);
                let b = door.a.lerp(door.b, 0.98);
                if crate::geometry::segment_segment_distance(a, b, w.a, w.b) < 1e-6 {
                    self.err(
                        lv,
                        &item,
                        format!("wall #{} crosses the door opening", i + 1),
                    );
                }
            }
            doors.push(door);
        }
        let mut locations = Vec::new();
        for l in &f.locations {
            let item = format!("location {:?}", l.name);
            if l.name.trim().is_empty() || l.name.chars().any(char::is_control) {
                self.err(lv, &item, "a location needs a printable, non-empty name");
            }
            if let Some(other) = names.get(&l.name) {
                let msg = if *other == f.level {
                    "another location on this floor has the same name".to_string()
                } else {
                    format!("a location on floor {other} has the same name")
                };
                self.err(lv, &item, msg);
            } else {
                names.insert(l.name.clone(), f.level);
            }
            if !(l.x.is_finite() && l.y.is_finite() && l.theta.is_finite()) {
                self.err(lv, &item, "stop pose has a non-finite number");
                continue;
            }
            let area = match &l.area {
                Some(a) if !all_finite(a) => {
                    self.err(lv, &item, "area has a non-finite coordinate");
                    None
                }
                Some(a) => {
                    let r = rect_of(a);
                    if r.width() <= 0.0 || r.height() <= 0.0 {
                        self.err(lv, &item, "area rectangle has no area");
                    } else if !r.contains(Point::new(l.x, l.y)) {
                        self.warn(lv, &item, "the stop pose lies outside the location's area");
                    }
                    Some(r)
                }
                None => None,
            };
            locations.push(Location {
                name: l.name.clone(),
                kind: l.kind,
                floor: f.level,
                pose: Pose::new(l.x, l.y, l.theta),
                area,
            });
        }
        let mut furniture = Vec::new();
        let mut ids = HashSet::new();
        for fu in &f.furniture {
            let item = format!("furniture {:?}", fu.id);
            if !ids.insert(fu.id.clone()) {
                self.err(
                    lv,
                    &item,
                    "another piece of furniture on this floor has the same id",
                );
            }
            if let Some(parsed) = self.furniture(lv, &item, fu) {
                furniture.push(parsed);
            }
        }
        Floor {
            level: f.level,
            name: f
                .name
                .clone()
                .unwrap_or_else(|| format!("Floor {}", f.level)),
            walls,
            doors,
            locations,
            furniture,
        }
    }

    fn furniture(&mut self, lv: Option<i32>, item: &str, f: &FurnitureFile) -> Option<Furniture> {
        let kind = f.kind.unwrap_or(FurnitureKind::Other);
        if let Some(parts) = &f.parts {
            if f.rect.is_some() || f.center.is_some() || f.radius.is_some() || f.height.is_some() {
                self.err(
                    lv,
                    item,
                    "give either explicit `parts` or template fields (rect, center, radius, height), not both",
                );
                return None;
            }
            if parts.is_empty() {
                self.err(lv, item, "`parts` is empty");
                return None;
            }
            let mut out = Vec::new();
            for (i, p) in parts.iter().enumerate() {
                match explicit_part(p) {
                    Ok(part) => out.push(part),
                    Err(e) => self.err(lv, item, format!("part #{}: {e}", i + 1)),
                }
            }
            return (out.len() == parts.len()).then_some(Furniture {
                id: f.id.clone(),
                kind,
                parts: out,
            });
        }
        let height = f.height;
        if let Some(h) = height {
            if !(h.is_finite() && h > 0.0) {
                self.err(
                    lv,
                    item,
                    format!("height must be a positive number, got {h}"),
                );
                return None;
            }
        }
        let parts = match kind {
            FurnitureKind::Plant => {
                let (Some(c), Some(r)) = (f.center, f.radius) else {
                    self.err(lv, item, "a plant needs `center = [x, y]` and `radius`");
                    return None;
                };
                if !(all_finite(&c) && r.is_finite() && r > 0.0) {
                    self.err(lv, item, "plant center must be finite and radius positive");
                    return None;
                }
                let top = height.unwrap_or(template::PLANT_HEIGHT_M);
                if top <= template::POT_HEIGHT_M {
                    self.err(
                        lv,
                        item,
                        format!(
                            "a plant must be taller than its pot ({} m)",
                            template::POT_HEIGHT_M
                        ),
                    );
                    return None;
                }
                vec![
                    part(
                        "pot",
                        Shape::Circle {
                            center: pt(&c),
                            radius: r * 0.5,
                        },
                        0.0,
                        template::POT_HEIGHT_M,
                    ),
                    part(
                        "foliage",
                        Shape::Circle {
                            center: pt(&c),
                            radius: r,
                        },
                        template::POT_HEIGHT_M,
                        top,
                    ),
                ]
            }
            FurnitureKind::Other => {
                self.err(
                    lv,
                    item,
                    "furniture of kind \"other\" (or without a kind) needs explicit `parts`",
                );
                return None;
            }
            _ => {
                let Some(rv) = f.rect else {
                    self.err(
                        lv,
                        item,
                        format!(
                            "a {} needs `rect = [x_min, y_min, x_max, y_max]`",
                            kind.as_str()
                        ),
                    );
                    return None;
                };
                if !all_finite(&rv) {
                    self.err(lv, item, "rect has a non-finite coordinate");
                    return None;
                }
                let r = rect_of(&rv);
                if r.width() <= 0.0 || r.height() <= 0.0 {
                    self.err(lv, item, "rect has no area");
                    return None;
                }
                match kind {
                    FurnitureKind::Table => {
                        let h = height.unwrap_or(template::TABLE_HEIGHT_M);
                        if h <= template::TABLE_TOP_M {
                            self.err(lv, item, "table is lower than its top's thickness");
                            return None;
                        }
                        let under = h - template::TABLE_TOP_M;
                        let mut p = legs(&r, under, template::TABLE_OVERHANG_M);
                        p.push(part("top", Shape::Rect(r), under, h));
                        p
                    }
                    FurnitureKind::Chair => {
                        let seat_top = height.unwrap_or(template::SEAT_HEIGHT_M);
                        let under = seat_top - template::SEAT_M;
                        if under <= 0.0 {
                            self.err(lv, item, "chair seat is lower than its thickness");
                            return None;
                        }
                        let mut p = legs(&r, under, 0.0);
                        p.push(part("seat", Shape::Rect(r), under, seat_top));
                        if let Some(side) = f.back {
                            let t = template::BACK_M.min(r.width() / 2.0).min(r.height() / 2.0);
                            let b = match side {
                                Side::North => {
                                    Rect::from_corners(Point::new(r.min.x, r.max.y - t), r.max)
                                }
                                Side::South => {
                                    Rect::from_corners(r.min, Point::new(r.max.x, r.min.y + t))
                                }
                                Side::East => {
                                    Rect::from_corners(Point::new(r.max.x - t, r.min.y), r.max)
                                }
                                Side::West => {
                                    Rect::from_corners(r.min, Point::new(r.min.x + t, r.max.y))
                                }
                            };
                            p.push(part(
                                "back",
                                Shape::Rect(b),
                                seat_top,
                                template::BACK_HEIGHT_M.max(seat_top + 0.1),
                            ));
                        }
                        p
                    }
                    FurnitureKind::Sofa => vec![part(
                        "body",
                        Shape::Rect(r),
                        0.0,
                        height.unwrap_or(template::SOFA_HEIGHT_M),
                    )],
                    _ => vec![part(
                        "body",
                        Shape::Rect(r),
                        0.0,
                        height.unwrap_or(template::CABINET_HEIGHT_M),
                    )],
                }
            }
        };
        Some(Furniture {
            id: f.id.clone(),
            kind,
            parts,
        })
    }

    fn geometry(&mut self, b: &Building, config: &PlannerConfig) {
        let nav = NavMap::build_unindexed(b, config);
        let need = config.required_clearance_m();
        for l in b.locations() {
            let item = format!("location {:?}", l.name);
            let p = l.pose.point();
            let exact = nav.exact_clearance_m(l.floor, p);
            if exact < config.robot_radius_m {
                let what = nav
                    .nearest_obstacle_name(l.floor, p)
                    .unwrap_or_else(|| "an obstacle".into());
                self.err(
                    Some(l.floor),
                    item,
                    format!(
                        "the stop pose ({:.2}, {:.2}) is inside or too close to {what}: {exact:.2} m from it, the robot's radius is {:.2} m",
                        p.x, p.y, config.robot_radius_m
                    ),
                );
            } else if !nav.is_traversable(l.floor, p) {
                self.err(
                    Some(l.floor),
                    item,
                    format!(
                        "the stop pose ({:.2}, {:.2}) has {exact:.2} m clearance; the planner needs {need:.2} m (robot radius + margin)",
                        p.x, p.y
                    ),
                );
            }
        }
        if let Some(g) = &b.navigation {
            self.navigation_geometry(b, g, &nav, config);
        }
        if count_errors(&self.problems) > 0 {
            return;
        }
        let Some(dock) = b.docks().next() else {
            return;
        };
        let reach = nav.reachable_from(dock.floor, dock.pose.point());
        for l in b.locations() {
            if !reach.contains(l.floor, l.pose.point()) {
                self.err(
                    Some(l.floor),
                    format!("location {:?}", l.name),
                    format!(
                        "no driveable path reaches it from the dock {:?} (floor {})",
                        dock.name, dock.floor
                    ),
                );
            }
        }
        for e in &b.elevators {
            for s in &e.stops {
                if let Some(l) = b.location(&s.lobby) {
                    if l.kind != LocationKind::ElevatorLobby {
                        self.warn(
                            Some(s.floor),
                            format!("elevator {:?}", e.name),
                            format!("lobby {:?} is of kind {:?}", s.lobby, l.kind.as_str()),
                        );
                    }
                }
            }
        }
        for f in &b.floors {
            for d in &f.doors {
                if d.width_m() < 2.0 * need {
                    self.warn(
                        Some(f.level),
                        format!("door {:?}", d.name),
                        format!(
                            "the opening is {:.2} m wide; the robot needs {:.2} m to pass",
                            d.width_m(),
                            2.0 * need
                        ),
                    );
                }
            }
        }
    }
}

fn explicit_part(p: &PartFile) -> Result<FurniturePart, String> {
    let [bottom, top] = p.band;
    if !(bottom.is_finite() && top.is_finite() && bottom >= 0.0 && top > bottom) {
        return Err(format!(
            "band [{bottom}, {top}] must have 0 ≤ bottom < top (metres above the floor)"
        ));
    }
    let given = [p.rect.is_some(), p.polygon.is_some(), p.circle.is_some()]
        .iter()
        .filter(|x| **x)
        .count();
    if given != 1 {
        return Err("give exactly one of `rect`, `polygon`, `circle`".into());
    }
    let shape = if let Some(r) = &p.rect {
        Shape::Rect(rect_of(r))
    } else if let Some(poly) = &p.polygon {
        Shape::Polygon(poly.iter().map(pt).collect())
    } else if let Some([x, y, r]) = p.circle {
        Shape::Circle {
            center: Point::new(x, y),
            radius: r,
        }
    } else {
        unreachable!("exactly one shape was checked above")
    };
    shape.check()?;
    Ok(FurniturePart {
        name: p.name.clone().unwrap_or_else(|| "part".into()),
        shape,
        band: HeightBand::new(bottom, top),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = include_str!("../tests/fixtures/two_floors.toml");

    fn check(text: &str) -> Result<Loaded, MapError> {
        parse(text, "t.toml", &PlannerConfig::default())
    }

    /// `GOOD` with `from` replaced by `to` (which must occur).
    fn edited(from: &str, to: &str) -> String {
        assert!(GOOD.contains(from), "fixture lacks {from:?}");
        GOOD.replacen(from, to, 1)
    }

    fn problems(text: &str) -> Vec<Problem> {
        match check(text) {
            Err(MapError::Invalid { problems, .. }) => problems,
            other => panic!("expected an invalid map, got {other:?}"),
        }
    }

    fn has(problems: &[Problem], floor: Option<i32>, item: &str, msg: &str) -> bool {
        problems.iter().any(|p| {
            p.severity == Severity::Error
                && p.floor == floor
                && p.item.contains(item)
                && p.message.contains(msg)
        })
    }

    #[test]
    fn the_fixture_loads_with_templates_expanded() {
        let l = check(GOOD).unwrap();
        assert!(l.warnings.is_empty(), "{:?}", l.warnings);
        let b = l.building;
        assert_eq!(b.floors.len(), 2);
        assert_eq!(b.floors[1].name, "Floor 2");
        let desk = &b.floor(1).unwrap().furniture[0];
        assert_eq!(desk.parts.len(), 5);
        let top = desk.parts.iter().find(|p| p.name == "top").unwrap();
        assert!(top.band.contains(0.73) && !top.band.contains(0.3));
        let legs: Vec<_> = desk.parts.iter().filter(|p| p.name == "leg").collect();
        assert_eq!(legs.len(), 4);
        assert!(legs.iter().all(|l| l.band.contains(0.3)));
        let chair = &b.floor(1).unwrap().furniture[1];
        assert!(chair.parts.iter().any(|p| p.name == "back"));
        assert_eq!(b.docks().count(), 1);
        assert_eq!(b.location("201").unwrap().floor, 2);
        assert_eq!(b.elevators[0].ride_time_s(1, 2), 38.0);
    }

    #[test]
    fn syntax_errors_name_file_and_line() {
        let err = check(&edited("level = 2", "level = ")).unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, MapError::Syntax { .. }), "{text}");
        assert!(text.contains("t.toml") && text.contains("line"), "{text}");
        let err = check(&edited("theta = 0.0 }", "theta = 0.0, colour = \"red\" }")).unwrap_err();
        assert!(err.to_string().contains("colour"), "{err}");
    }

    #[test]
    fn unknown_references_are_reported() {
        let p = problems(&edited("lobby = \"lobby-2\"", "lobby = \"nowhere\""));
        assert!(
            has(
                &p,
                Some(2),
                "elevator \"A\"",
                "\"nowhere\" is not a location"
            ),
            "{p:?}"
        );
        let p = problems(&edited("lobby = \"lobby-2\"", "lobby = \"101\""));
        assert!(has(&p, Some(2), "elevator \"A\"", "is on floor 1"), "{p:?}");
        let p = problems(&edited("{ floor = 2, lobby", "{ floor = 3, lobby"));
        assert!(
            has(&p, None, "elevator \"A\"", "floor 3 which does not exist"),
            "{p:?}"
        );
        let p = problems(&edited("room = \"101\"", "room = \"999\""));
        assert!(
            has(&p, Some(1), "door \"d101\"", "\"999\" is not a location"),
            "{p:?}"
        );
    }

    #[test]
    fn duplicates_are_reported() {
        let p = problems(&edited("name = \"201\"", "name = \"101\""));
        assert!(
            has(
                &p,
                Some(2),
                "location \"101\"",
                "on floor 1 has the same name"
            ),
            "{p:?}"
        );
        let p = problems(&edited("level = 2", "level = 1"));
        assert!(has(&p, Some(1), "floor", "same level"), "{p:?}");
        let p = problems(&edited("id = \"plant\"", "id = \"101-desk\""));
        assert!(
            has(&p, Some(1), "furniture \"101-desk\"", "same id"),
            "{p:?}"
        );
    }

    #[test]
    fn elevator_numbers_and_stops_are_checked() {
        let p = problems(&edited("wait_s = 30.0", "wait_s = -1.0"));
        assert!(has(&p, None, "elevator \"A\"", "wait_s"), "{p:?}");
        let p = problems(&edited("ride_s_per_floor = 8.0", "ride_s_per_floor = nan"));
        assert!(has(&p, None, "elevator \"A\"", "ride_s_per_floor"), "{p:?}");
        let p = problems(&edited("  { floor = 2, lobby = \"lobby-2\" },\n", ""));
        assert!(has(&p, None, "elevator \"A\"", "at least 2 stops"), "{p:?}");
    }

    #[test]
    fn bad_geometry_numbers_are_reported() {
        let p = problems(&edited(
            "x = 9.0, y = 4.0, theta = 0.0",
            "x = inf, y = 4.0, theta = 0.0",
        ));
        assert!(has(&p, Some(1), "location \"101\"", "non-finite"), "{p:?}");
        let p = problems(&edited("[6.0, 0.0, 6.0, 3.5]", "[6.0, 0.0, 6.0, 0.0]"));
        assert!(has(&p, Some(1), "wall #5", "zero length"), "{p:?}");
        let p = problems(&edited("[6.0, 4.5, 6.0, 8.0]", "[6.0, 3.0, 6.0, 8.0]"));
        assert!(
            has(&p, Some(1), "door \"d101\"", "crosses the door"),
            "{p:?}"
        );
    }

    #[test]
    fn bad_furniture_is_reported() {
        let p = problems(&edited(
            "{ id = \"plant\", kind = \"plant\", center = [11.0, 7.0], radius = 0.4 }",
            "{ id = \"plant\", kind = \"plant\", center = [11.0, 7.0] }",
        ));
        assert!(has(&p, Some(1), "furniture \"plant\"", "radius"), "{p:?}");
        let p = problems(&edited(
            "kind = \"table\", rect = [8.0, 0.5, 10.0, 1.5]",
            "kind = \"table\"",
        ));
        assert!(
            has(&p, Some(1), "furniture \"101-desk\"", "needs `rect"),
            "{p:?}"
        );
        let p = problems(&edited(
            "kind = \"table\", rect = [8.0, 0.5, 10.0, 1.5]",
            "kind = \"other\", parts = [{ band = [0.5, 0.2], rect = [8.0, 0.5, 10.0, 1.5] }, { band = [0.0, 1.0], polygon = [[8.0, 0.5], [9.0, 0.5]] }]",
        ));
        assert!(
            has(&p, Some(1), "furniture \"101-desk\"", "part #1: band"),
            "{p:?}"
        );
        assert!(
            has(
                &p,
                Some(1),
                "furniture \"101-desk\"",
                "part #2: polygon needs at least 3"
            ),
            "{p:?}"
        );
        let p = problems(&edited(
            "kind = \"table\", rect = [8.0, 0.5, 10.0, 1.5]",
            "kind = \"table\", rect = [8.0, 0.5, 10.0, 1.5], parts = [{ band = [0.0, 1.0], circle = [9.0, 1.0, 0.2] }]",
        ));
        assert!(
            has(&p, Some(1), "furniture \"101-desk\"", "not both"),
            "{p:?}"
        );
    }

    #[test]
    fn locations_inside_walls_or_furniture_are_reported() {
        // On the partition wall.
        let p = problems(&edited(
            "x = 9.0, y = 4.0, theta = 0.0",
            "x = 6.0, y = 2.0, theta = 0.0",
        ));
        assert!(has(&p, Some(1), "location \"101\"", "wall #5"), "{p:?}");
        // Under the desk top.
        let p = problems(&edited(
            "x = 9.0, y = 4.0, theta = 0.0",
            "x = 9.0, y = 1.0, theta = 0.0",
        ));
        assert!(
            has(&p, Some(1), "location \"101\"", "\"101-desk\""),
            "{p:?}"
        );
        // Clear of the wall by more than the radius, but not by the planner's margin.
        let p = problems(&edited("x = 1.5, y = 1.5", "x = 1.5, y = 0.3"));
        assert!(
            has(&p, Some(1), "location \"dock-1\"", "planner needs 0.35 m"),
            "{p:?}"
        );
    }

    #[test]
    fn unreachable_locations_are_reported() {
        // Close the door: office 101 and the plant corner are cut off from the dock.
        let text = edited(
            "[6.0, 4.5, 6.0, 8.0],\n",
            "[6.0, 4.5, 6.0, 8.0],\n  [6.0, 3.5, 6.0, 4.5],\n",
        );
        let text = text.replacen(
            "doors = [\n  { name = \"d101\", from = [6.0, 3.5], to = [6.0, 4.5], room = \"101\" },\n]\n",
            "",
            1,
        );
        let p = problems(&text);
        assert!(
            has(&p, Some(1), "location \"101\"", "no driveable path"),
            "{p:?}"
        );
        assert!(!has(&p, Some(2), "location \"201\"", ""), "{p:?}");
        // Remove the elevator: floor 2 is unreachable.
        let cut = GOOD.find("[[elevators]]").unwrap();
        let p = problems(&GOOD[..cut]);
        assert!(
            has(&p, Some(2), "location \"201\"", "no driveable path"),
            "{p:?}"
        );
        assert!(
            has(&p, Some(2), "location \"lobby-2\"", "no driveable path"),
            "{p:?}"
        );
    }

    #[test]
    fn a_map_without_a_dock_is_refused() {
        let p = problems(&edited("kind = \"dock\"", "kind = \"other\""));
        assert!(
            has(&p, None, "docks", "no location of kind \"dock\""),
            "{p:?}"
        );
    }

    #[test]
    fn every_problem_is_reported_at_once() {
        let text = edited("name = \"201\"", "name = \"101\"")
            .replacen("lobby = \"lobby-2\"", "lobby = \"nowhere\"", 1)
            .replacen("id = \"plant\"", "id = \"101-desk\"", 1)
            .replacen("wait_s = 30.0", "wait_s = -5.0", 1);
        let p = problems(&text);
        assert!(p.len() >= 4, "{p:?}");
        let err = check(&text).unwrap_err().to_string();
        assert!(err.contains("t.toml has 4 error(s)"), "{err}");
        assert!(err.contains("floor 2: location \"101\""), "{err}");
    }

    #[test]
    fn wrong_format_version_is_refused() {
        let p = problems(&edited("format = 1", "format = 2"));
        assert!(has(&p, None, "format", "not supported"), "{p:?}");
    }

    const GRAPH: &str = include_str!("../tests/fixtures/hand_graph.toml");

    /// `GRAPH` with `from` replaced by `to` (which must occur).
    fn graph_edited(from: &str, to: &str) -> String {
        assert!(GRAPH.contains(from), "fixture lacks {from:?}");
        GRAPH.replacen(from, to, 1)
    }

    /// The 1-based line of the first occurrence of `needle` in `text`.
    fn line_of(text: &str, needle: &str) -> usize {
        text[..text.find(needle).expect("needle in text")]
            .matches('\n')
            .count()
            + 1
    }

    #[test]
    fn a_hand_made_navigation_graph_loads() {
        let l = check(GRAPH).unwrap();
        assert!(l.warnings.is_empty(), "{:?}", l.warnings);
        let g = l.building.navigation.expect("the graph is kept");
        assert_eq!(g.nodes.len(), 5);
        assert_eq!(g.edges.len(), 8);
        assert_eq!(g.nodes[1].id, "door1");
        assert_eq!(g.nodes[1].at, Point::new(6.0, 4.0));
        assert_eq!((g.edges[4].floor, g.edges[4].a.as_str()), (1, "e1"));
    }

    #[test]
    fn graph_edges_to_unknown_nodes_name_the_edge_and_its_line() {
        let text = graph_edited("[\"e1\", \"101\"]", "[\"e1\", \"nowhere\"]");
        let p = problems(&text);
        let line = line_of(&text, "[\"e1\", \"nowhere\"]");
        let item = format!("navigation edge #5 [\"e1\", \"nowhere\"] (line {line})");
        assert!(
            has(
                &p,
                None,
                &item,
                "unknown node \"nowhere\": neither a navigation node nor a location"
            ),
            "{p:?}"
        );
        let shown = check(&text).unwrap_err().to_string();
        assert!(
            shown.contains(&format!("t.toml: {item}: unknown node")),
            "{shown}"
        );
    }

    #[test]
    fn graph_edges_through_walls_are_reported() {
        let text = graph_edited(
            "[\"e1\", \"101\"],",
            "[\"e1\", \"101\"],\n  [\"dock-1\", \"101\"],",
        );
        let p = problems(&text);
        let line = line_of(&text, "[\"dock-1\", \"101\"]");
        assert!(
            has(
                &p,
                Some(1),
                &format!("navigation edge #6 [\"dock-1\", \"101\"] (line {line})"),
                "goes through wall #5"
            ),
            "{p:?}"
        );
        // Through the doorway but 0.2 m from its jamb: too close.
        let text = graph_edited(
            "  { id = \"w2\"",
            "  { id = \"a\", floor = 1, x = 5.5, y = 3.7 },\n  { id = \"b\", floor = 1, x = 6.5, y = 3.7 },\n  { id = \"w2\"",
        )
        .replacen("  [\"lobby-2\"", "  [\"a\", \"b\"],\n  [\"lobby-2\"", 1);
        let p = problems(&text);
        assert!(
            has(
                &p,
                Some(1),
                "navigation edge #6 [\"a\", \"b\"]",
                "passes too close to wall #5 (0.20 m from it)"
            ),
            "{p:?}"
        );
        assert_eq!(p.len(), 1, "{p:?}");
    }

    #[test]
    fn graph_nodes_inside_obstacles_are_reported() {
        let text = graph_edited("x = 7.5, y = 4.0", "x = 9.0, y = 1.0");
        let p = problems(&text);
        let line = line_of(&text, "{ id = \"e1\"");
        assert!(
            has(
                &p,
                Some(1),
                &format!("navigation node #3 \"e1\" (line {line})"),
                "inside or too close to furniture \"101-desk\""
            ),
            "{p:?}"
        );
        let p = problems(&graph_edited("x = 3.0, y = 4.0 }", "x = 3.0, y = 0.3 }"));
        assert!(
            has(
                &p,
                Some(1),
                "navigation node #1 \"w1\"",
                "the planner needs 0.35 m"
            ),
            "{p:?}"
        );
    }

    #[test]
    fn locations_the_graph_does_not_reach_are_reported() {
        let p = problems(&graph_edited("  [\"e1\", \"101\"],\n", ""));
        assert!(
            has(
                &p,
                Some(1),
                "location \"101\"",
                "not connected to the navigation graph"
            ),
            "{p:?}"
        );
        assert!(!has(&p, Some(2), "location \"201\"", ""), "{p:?}");
        // Floor 2 hangs on the elevator: without it, its places are cut off.
        let cut = GRAPH.find("[[elevators]]").unwrap();
        let nav_at = GRAPH.find("[navigation]").unwrap();
        let text = format!("{}{}", &GRAPH[..cut], &GRAPH[nav_at..]);
        let p = problems(&text);
        assert!(
            has(
                &p,
                Some(2),
                "location \"201\"",
                "not connected to the navigation graph"
            ),
            "{p:?}"
        );
    }

    #[test]
    fn bad_graph_ids_floors_and_edges_are_reported() {
        let text = graph_edited("{ id = \"w2\", floor = 2", "{ id = \"w2\", floor = 5")
            .replacen("{ id = \"door1\"", "{ id = \"w1\"", 1)
            .replacen("{ id = \"door2\"", "{ id = \"201\"", 1)
            .replacen("[\"dock-1\", \"w1\"]", "[\"dock-1\", \"dock-1\"]", 1)
            .replacen("[\"lobby-1\", \"w1\"]", "[\"lobby-1\", \"lobby-2\"]", 1);
        let p = problems(&text);
        assert!(
            has(
                &p,
                None,
                "navigation node #4 \"w2\"",
                "floor 5 does not exist"
            ),
            "{p:?}"
        );
        assert!(
            has(&p, Some(1), "navigation node #2 \"w1\"", "same id"),
            "{p:?}"
        );
        assert!(
            has(
                &p,
                Some(2),
                "navigation node #5 \"201\"",
                "also the name of a location"
            ),
            "{p:?}"
        );
        assert!(
            has(&p, Some(1), "navigation edge #1", "joins a node to itself"),
            "{p:?}"
        );
        assert!(
            has(
                &p,
                None,
                "navigation edge #2",
                "floors are joined by elevators, not edges"
            ),
            "{p:?}"
        );
        let p = problems(&graph_edited("x = 3.0, y = 4.0 }", "x = nan, y = 4.0 }"));
        assert!(
            has(&p, Some(1), "navigation node #1 \"w1\"", "non-finite"),
            "{p:?}"
        );
        let err = check(&graph_edited(
            "{ id = \"w1\", floor = 1,",
            "{ id = \"w1\", level = 1,",
        ))
        .unwrap_err()
        .to_string();
        assert!(err.contains("t.toml") && err.contains("level"), "{err}");
    }

    #[test]
    fn a_repeated_graph_edge_is_a_warning() {
        let l = check(&graph_edited(
            "[\"e1\", \"101\"],",
            "[\"e1\", \"101\"],\n  [\"101\", \"e1\"],",
        ))
        .unwrap();
        assert_eq!(l.warnings.len(), 1, "{:?}", l.warnings);
        assert!(
            l.warnings[0].message.contains("joined again"),
            "{:?}",
            l.warnings
        );
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let err = load("/nonexistent/map.toml").unwrap_err();
        assert!(matches!(err, MapError::Io { .. }));
        assert!(err.to_string().contains("/nonexistent/map.toml"));
    }
}
