//! The map file as written by people: TOML, compact one-line items, furniture by template.
//! These types mirror the text one to one (docs/map-format.md describes every field); they
//! are turned into the validated [`crate::model`] types by [`crate::load`]. [`to_toml`]
//! writes a file in the same layout the generator and the docs use.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::model::{FurnitureKind, LocationKind};

/// The version of the format this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// A whole map file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuildingFile {
    /// Must be [`FORMAT_VERSION`].
    pub format: u32,
    pub name: String,
    #[serde(default)]
    pub floors: Vec<FloorFile>,
    #[serde(default)]
    pub elevators: Vec<ElevatorFile>,
    /// `[navigation]`: an optional hand-made navigation graph; absent, the planner derives
    /// its roadmap from the walls.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub navigation: Option<NavigationFile>,
}

/// `[navigation]`: nodes placed by hand and the edges between them. Locations are nodes too,
/// by name. Items keep their place in the text (`Spanned`) so problems can name the line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct NavigationFile {
    #[serde(default)]
    pub nodes: Vec<Spanned<NavNodeFile>>,
    /// `["a", "b"]`: a node id or location name at each end, both on the same floor.
    #[serde(default)]
    pub edges: Vec<Spanned<[String; 2]>>,
}

/// `{ id, floor, x, y }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavNodeFile {
    pub id: String,
    pub floor: i32,
    pub x: f64,
    pub y: f64,
}

/// `[[floors]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorFile {
    pub level: i32,
    #[serde(default)]
    pub name: Option<String>,
    /// `[x1, y1, x2, y2]` per wall.
    #[serde(default)]
    pub walls: Vec<[f64; 4]>,
    #[serde(default)]
    pub doors: Vec<DoorFile>,
    #[serde(default)]
    pub locations: Vec<LocationFile>,
    #[serde(default)]
    pub furniture: Vec<FurnitureFile>,
}

/// `{ name, from = [x, y], to = [x, y], room }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoorFile {
    pub name: String,
    pub from: [f64; 2],
    pub to: [f64; 2],
    #[serde(default)]
    pub room: Option<String>,
}

/// `{ name, kind, x, y, theta, area = [x_min, y_min, x_max, y_max] }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocationFile {
    pub name: String,
    pub kind: LocationKind,
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub theta: f64,
    #[serde(default)]
    pub area: Option<[f64; 4]>,
}

/// Which side of a chair's seat its backrest is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    North,
    South,
    East,
    West,
}

/// A piece of furniture: a template (`rect` or `center` + `radius`, `height`, `back`) or
/// explicit `parts`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FurnitureFile {
    pub id: String,
    pub kind: Option<FurnitureKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rect: Option<[f64; 4]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub back: Option<Side>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts: Option<Vec<PartFile>>,
}

/// An explicit furniture part: a band and exactly one of `rect`, `polygon`, `circle`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartFile {
    #[serde(default)]
    pub name: Option<String>,
    /// `[bottom, top]`, metres above the floor.
    pub band: [f64; 2],
    #[serde(default)]
    pub rect: Option<[f64; 4]>,
    #[serde(default)]
    pub polygon: Option<Vec<[f64; 2]>>,
    /// `[x, y, radius]`.
    #[serde(default)]
    pub circle: Option<[f64; 3]>,
}

/// `[[elevators]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElevatorFile {
    pub name: String,
    /// `[x_min, y_min, x_max, y_max]`, the same on every floor.
    pub shaft: [f64; 4],
    pub wait_s: f64,
    pub ride_s_per_floor: f64,
    pub stops: Vec<StopFile>,
}

/// `{ floor, lobby }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopFile {
    pub floor: i32,
    pub lobby: String,
}

/// A number as the file shows it: shortest form that reads back equal, always with a decimal
/// point so it is a TOML float.
pub fn num(v: f64) -> String {
    let s = format!("{v}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

fn quote(s: &str) -> String {
    // TOML basic strings accept JSON-style escapes for quotes, backslashes and controls.
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn nums(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| num(*x)).collect();
    format!("[{}]", items.join(", "))
}

fn side(s: Side) -> &'static str {
    match s {
        Side::North => "north",
        Side::South => "south",
        Side::East => "east",
        Side::West => "west",
    }
}

/// Writes `file` as TOML in the layout of docs/map-format.md: one wall, door, location or
/// piece of furniture per line, `header` (each line prefixed with `# `) on top.
pub fn to_toml(file: &BuildingFile, header: &str) -> String {
    let mut o = String::new();
    for line in header.lines() {
        if line.is_empty() {
            o.push_str("#\n");
        } else {
            let _ = writeln!(o, "# {line}");
        }
    }
    let _ = writeln!(o, "format = {}", file.format);
    let _ = writeln!(o, "name = {}", quote(&file.name));
    for f in &file.floors {
        floor_toml(&mut o, f);
    }
    for e in &file.elevators {
        elevator_toml(&mut o, e);
    }
    if let Some(nav) = &file.navigation {
        navigation_toml(&mut o, nav);
    }
    o
}

/// One `[[floors]]` table: walls, doors and locations one per line, then the furniture.
fn floor_toml(o: &mut String, f: &FloorFile) {
    o.push('\n');
    o.push_str("[[floors]]\n");
    let _ = writeln!(o, "level = {}", f.level);
    if let Some(name) = &f.name {
        let _ = writeln!(o, "name = {}", quote(name));
    }
    o.push_str("# [x1, y1, x2, y2]\nwalls = [\n");
    for w in &f.walls {
        let _ = writeln!(o, "  {},", nums(w));
    }
    o.push_str("]\ndoors = [\n");
    for d in &f.doors {
        let _ = write!(
            o,
            "  {{ name = {}, from = {}, to = {}",
            quote(&d.name),
            nums(&d.from),
            nums(&d.to)
        );
        if let Some(room) = &d.room {
            let _ = write!(o, ", room = {}", quote(room));
        }
        o.push_str(" },\n");
    }
    o.push_str("]\nlocations = [\n");
    for l in &f.locations {
        let _ = write!(
            o,
            "  {{ name = {}, kind = {}, x = {}, y = {}, theta = {}",
            quote(&l.name),
            quote(l.kind.as_str()),
            num(l.x),
            num(l.y),
            num(l.theta)
        );
        if let Some(a) = &l.area {
            let _ = write!(o, ", area = {}", nums(a));
        }
        o.push_str(" },\n");
    }
    o.push_str("]\nfurniture = [\n");
    for fu in &f.furniture {
        let _ = writeln!(o, "  {},", furniture_line(fu));
    }
    o.push_str("]\n");
}

fn elevator_toml(o: &mut String, e: &ElevatorFile) {
    o.push('\n');
    o.push_str("[[elevators]]\n");
    let _ = writeln!(o, "name = {}", quote(&e.name));
    let _ = writeln!(o, "shaft = {}", nums(&e.shaft));
    let _ = writeln!(o, "wait_s = {}", num(e.wait_s));
    let _ = writeln!(o, "ride_s_per_floor = {}", num(e.ride_s_per_floor));
    o.push_str("stops = [\n");
    for s in &e.stops {
        let _ = writeln!(
            o,
            "  {{ floor = {}, lobby = {} }},",
            s.floor,
            quote(&s.lobby)
        );
    }
    o.push_str("]\n");
}

fn navigation_toml(o: &mut String, nav: &NavigationFile) {
    o.push_str("\n[navigation]\nnodes = [\n");
    for n in &nav.nodes {
        let n = n.get_ref();
        let _ = writeln!(
            o,
            "  {{ id = {}, floor = {}, x = {}, y = {} }},",
            quote(&n.id),
            n.floor,
            num(n.x),
            num(n.y)
        );
    }
    o.push_str("]\nedges = [\n");
    for e in &nav.edges {
        let [a, b] = e.get_ref();
        let _ = writeln!(o, "  [{}, {}],", quote(a), quote(b));
    }
    o.push_str("]\n");
}

fn furniture_line(f: &FurnitureFile) -> String {
    let mut s = format!("{{ id = {}", quote(&f.id));
    if let Some(k) = f.kind {
        let _ = write!(s, ", kind = {}", quote(k.as_str()));
    }
    if let Some(r) = &f.rect {
        let _ = write!(s, ", rect = {}", nums(r));
    }
    if let Some(c) = &f.center {
        let _ = write!(s, ", center = {}", nums(c));
    }
    if let Some(r) = f.radius {
        let _ = write!(s, ", radius = {}", num(r));
    }
    if let Some(h) = f.height {
        let _ = write!(s, ", height = {}", num(h));
    }
    if let Some(b) = f.back {
        let _ = write!(s, ", back = {}", quote(side(b)));
    }
    if let Some(parts) = &f.parts {
        let items: Vec<String> = parts
            .iter()
            .map(|p| {
                let mut t = String::from("{ ");
                if let Some(n) = &p.name {
                    let _ = write!(t, "name = {}, ", quote(n));
                }
                let _ = write!(t, "band = {}", nums(&p.band));
                if let Some(r) = &p.rect {
                    let _ = write!(t, ", rect = {}", nums(r));
                }
                if let Some(poly) = &p.polygon {
                    let pts: Vec<String> = poly.iter().map(|q| nums(q)).collect();
                    let _ = write!(t, ", polygon = [{}]", pts.join(", "));
                }
                if let Some(c) = &p.circle {
                    let _ = write!(t, ", circle = {}", nums(c));
                }
                t.push_str(" }");
                t
            })
            .collect();
        let _ = write!(s, ", parts = [{}]", items.join(", "));
    }
    s.push_str(" }");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_always_toml_floats() {
        assert_eq!(num(7.0), "7.0");
        assert_eq!(num(7.25), "7.25");
        assert_eq!(num(-0.5), "-0.5");
    }

    #[test]
    fn writer_output_parses_back_to_the_same_file() {
        let file = BuildingFile {
            format: FORMAT_VERSION,
            name: "t \"quoted\"".into(),
            floors: vec![FloorFile {
                level: 1,
                name: Some("One".into()),
                walls: vec![[0.0, 0.0, 10.0, 0.0], [10.0, 0.0, 10.0, 5.5]],
                doors: vec![DoorFile {
                    name: "d1".into(),
                    from: [1.0, 0.0],
                    to: [2.0, 0.0],
                    room: Some("101".into()),
                }],
                locations: vec![LocationFile {
                    name: "101".into(),
                    kind: LocationKind::Office,
                    x: 1.5,
                    y: 2.0,
                    theta: -1.25,
                    area: Some([0.0, 0.0, 4.0, 4.0]),
                }],
                furniture: vec![
                    FurnitureFile {
                        id: "t1".into(),
                        kind: Some(FurnitureKind::Table),
                        rect: Some([1.0, 1.0, 2.0, 1.5]),
                        height: Some(0.75),
                        ..Default::default()
                    },
                    FurnitureFile {
                        id: "x".into(),
                        kind: Some(FurnitureKind::Other),
                        parts: Some(vec![PartFile {
                            name: Some("body".into()),
                            band: [0.0, 1.0],
                            rect: None,
                            polygon: Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
                            circle: None,
                        }]),
                        ..Default::default()
                    },
                ],
            }],
            elevators: vec![ElevatorFile {
                name: "A".into(),
                shaft: [5.0, 5.0, 7.0, 7.0],
                wait_s: 30.0,
                ride_s_per_floor: 5.0,
                stops: vec![StopFile {
                    floor: 1,
                    lobby: "101".into(),
                }],
            }],
            navigation: Some(NavigationFile {
                nodes: vec![Spanned::new(
                    0..0,
                    NavNodeFile {
                        id: "n1".into(),
                        floor: 1,
                        x: 3.0,
                        y: 2.5,
                    },
                )],
                edges: vec![Spanned::new(0..0, ["n1".into(), "101".into()])],
            }),
        };
        let text = to_toml(&file, "a header\n\nsecond line");
        let back: BuildingFile = toml::from_str(&text).unwrap();
        assert_eq!(back, file);
        assert!(text.starts_with("# a header\n#\n# second line\n"));
    }
}
