//! One floor of a building as SVG: rooms with their names, walls, doors, furniture (tops
//! lighter than what stands on the floor), elevators, docks, and optionally a route.
//!
//! The map → SVG transform is [`SvgTransform`]: it depends only on the *building's* bounds
//! (all floors), so every floor of a building shares it, and the root `<svg>` element carries
//! it as `data-scale`, `data-min-x`, `data-max-y` and `data-pad` attributes so the web monitor
//! can place robots: `sx = (x − min_x + pad) · scale`, `sy = (max_y − y + pad) · scale`
//! (y flips: north is up). Elements carry classes (`wall`, `door`, `room`, `location`,
//! `furniture`, `elevator`, `route`) and `data-*` names for styling and lookup.

use std::fmt::Write as _;

use crate::geometry::{bounds_of, Point, Rect, Shape};
use crate::model::{Building, Floor, LocationKind};

/// How map metres become SVG user units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SvgTransform {
    /// The building's west edge, metres.
    pub min_x: f64,
    /// The building's north edge, metres.
    pub max_y: f64,
    /// Margin around the building, metres.
    pub pad_m: f64,
    /// SVG units per metre.
    pub scale: f64,
    /// Drawing size, SVG units.
    pub width: f64,
    pub height: f64,
}

impl SvgTransform {
    /// The transform for `b` at `scale` SVG units per metre with a 1 m margin.
    pub fn for_building(b: &Building, scale: f64) -> SvgTransform {
        let pts = b.floors.iter().flat_map(|f| {
            f.walls
                .iter()
                .flat_map(|w| [w.a, w.b])
                .chain(f.locations.iter().map(|l| l.pose.point()))
        });
        let r = bounds_of(pts).unwrap_or(Rect {
            min: Point::new(0.0, 0.0),
            max: Point::new(1.0, 1.0),
        });
        let pad_m = 1.0;
        SvgTransform {
            min_x: r.min.x,
            max_y: r.max.y,
            pad_m,
            scale,
            width: (r.width() + 2.0 * pad_m) * scale,
            height: (r.height() + 2.0 * pad_m) * scale,
        }
    }

    /// Map point → SVG point.
    pub fn to_svg(&self, p: Point) -> (f64, f64) {
        (
            (p.x - self.min_x + self.pad_m) * self.scale,
            (self.max_y - p.y + self.pad_m) * self.scale,
        )
    }

    /// SVG point → map point.
    pub fn to_map(&self, sx: f64, sy: f64) -> Point {
        Point::new(
            sx / self.scale + self.min_x - self.pad_m,
            self.max_y + self.pad_m - sy / self.scale,
        )
    }
}

/// What to draw besides the floor itself.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// SVG units per metre.
    pub scale: f64,
    /// Draw furniture.
    pub furniture: bool,
    /// Draw location names.
    pub labels: bool,
    /// A route to draw on this floor: polylines in map coordinates.
    pub route: Vec<Vec<Point>>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            scale: 10.0,
            furniture: true,
            labels: true,
            route: Vec::new(),
        }
    }
}

const STYLE: &str = "
.background { fill: #ffffff; }
.room { fill: #f3f1ea; stroke: none; }
.room.office { fill: #eef3f8; }
.room.lounge { fill: #eef6ec; }
.room.lab { fill: #f6efe8; }
.wall { stroke: #222; stroke-width: 0.15; stroke-linecap: square; }
.door { stroke: #9ab; stroke-width: 0.08; stroke-dasharray: 0.2 0.15; }
.furniture .low { fill: #8a6f4d; }
.furniture .high { fill: #c9b28f; fill-opacity: 0.55; stroke: #8a6f4d; stroke-width: 0.03; }
.furniture.plant .high { fill: #7fb069; fill-opacity: 0.6; stroke: none; }
.furniture.sofa .low { fill: #7d6b91; }
.elevator { fill: #555; }
.elevator-label { fill: #fff; font: bold 0.9px sans-serif; text-anchor: middle; dominant-baseline: middle; }
.location { fill: #2a6fdb; }
.location.dock { fill: #1a9c3c; }
.location.elevator_lobby { fill: #555; }
.label { fill: #223; font: 0.8px sans-serif; text-anchor: middle; }
.route { fill: none; stroke: #e4572e; stroke-width: 0.25; stroke-linejoin: round; stroke-linecap: round; }
";

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Renders floor `level` of `b`; `None` if the building has no such floor.
pub fn render_svg(b: &Building, level: i32, opts: &RenderOptions) -> Option<String> {
    let f = b.floor(level)?;
    let t = SvgTransform::for_building(b, opts.scale);
    let s = opts.scale;
    let mut o = String::new();
    svg_header(&mut o, b, f, level, &t);
    // Everything inside is in metres, y up: one transform maps it.
    let _ = writeln!(
        o,
        r#"<g transform="matrix({s} 0 0 {neg} {tx} {ty})">"#,
        neg = -s,
        tx = (t.pad_m - t.min_x) * s,
        ty = (t.max_y + t.pad_m) * s,
    );
    rooms(&mut o, f);
    if opts.furniture {
        furniture(&mut o, f);
    }
    elevators(&mut o, b, level);
    walls_and_doors(&mut o, f);
    for route in &opts.route {
        let pts: Vec<String> = route.iter().map(|p| format!("{},{}", p.x, p.y)).collect();
        let _ = writeln!(o, r#"<polyline class="route" points="{}"/>"#, pts.join(" "));
    }
    locations(&mut o, f);
    let _ = writeln!(o, "</g>");
    if opts.labels {
        labels(&mut o, b, f, level, &t);
    }
    o.push_str("</svg>\n");
    Some(o)
}

/// The root element with the transform's attributes, the title, the style and the background.
fn svg_header(o: &mut String, b: &Building, f: &Floor, level: i32, t: &SvgTransform) {
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.2} {h:.2}" data-floor="{level}" data-scale="{s}" data-min-x="{mx}" data-max-y="{my}" data-pad="{pad}">"#,
        w = t.width,
        h = t.height,
        s = t.scale,
        mx = t.min_x,
        my = t.max_y,
        pad = t.pad_m,
    );
    let _ = writeln!(o, "<title>{} — {}</title>", esc(&b.name), esc(&f.name));
    // Styles are in metres: scale them with a group transform instead of rewriting numbers.
    let _ = writeln!(o, "<style>{STYLE}</style>");
    let _ = writeln!(
        o,
        r#"<rect class="background" x="0" y="0" width="{:.2}" height="{:.2}"/>"#,
        t.width, t.height
    );
}

/// Each location's area, classed by its kind.
fn rooms(o: &mut String, f: &Floor) {
    let _ = writeln!(o, r#"<g class="rooms">"#);
    for l in &f.locations {
        if let Some(a) = &l.area {
            let _ = writeln!(
                o,
                r#"<rect class="room {k}" data-location="{n}" x="{x}" y="{y}" width="{w}" height="{h}"/>"#,
                k = l.kind.as_str(),
                n = esc(&l.name),
                x = a.min.x,
                y = a.min.y,
                w = a.width(),
                h = a.height()
            );
        }
    }
    let _ = writeln!(o, "</g>");
}

fn furniture(o: &mut String, f: &Floor) {
    let _ = writeln!(o, r#"<g class="furniture-all">"#);
    for fu in &f.furniture {
        let _ = write!(
            o,
            r#"<g class="furniture {}" data-id="{}">"#,
            fu.kind.as_str(),
            esc(&fu.id)
        );
        // Parts standing on the floor first, then what hangs above (tops, foliage).
        let mut parts: Vec<_> = fu.parts.iter().collect();
        parts.sort_by(|a, b| a.band.bottom_m.total_cmp(&b.band.bottom_m));
        for p in parts {
            let class = if p.band.bottom_m > 0.05 {
                "high"
            } else {
                "low"
            };
            shape_svg(o, &p.shape, class);
        }
        o.push_str("</g>\n");
    }
    let _ = writeln!(o, "</g>");
}

/// The shafts of the elevators that stop on this floor.
fn elevators(o: &mut String, b: &Building, level: i32) {
    let _ = writeln!(o, r#"<g class="elevators">"#);
    for e in &b.elevators {
        if e.stops.iter().any(|st| st.floor == level) {
            let r = e.shaft;
            let _ = writeln!(
                o,
                r#"<rect class="elevator" data-elevator="{n}" x="{x}" y="{y}" width="{w}" height="{h}"/>"#,
                n = esc(&e.name),
                x = r.min.x,
                y = r.min.y,
                w = r.width(),
                h = r.height()
            );
        }
    }
    let _ = writeln!(o, "</g>");
}

fn walls_and_doors(o: &mut String, f: &Floor) {
    let _ = writeln!(o, r#"<g class="walls">"#);
    for w in &f.walls {
        let _ = writeln!(
            o,
            r#"<line class="wall" x1="{}" y1="{}" x2="{}" y2="{}"/>"#,
            w.a.x, w.a.y, w.b.x, w.b.y
        );
    }
    for d in &f.doors {
        let _ = writeln!(
            o,
            r#"<line class="door" data-door="{}" x1="{}" y1="{}" x2="{}" y2="{}"/>"#,
            esc(&d.name),
            d.a.x,
            d.a.y,
            d.b.x,
            d.b.y
        );
    }
    let _ = writeln!(o, "</g>");
}

/// A dot at each location's stop pose.
fn locations(o: &mut String, f: &Floor) {
    let _ = writeln!(o, r#"<g class="locations">"#);
    for l in &f.locations {
        let p = l.pose;
        let _ = writeln!(
            o,
            r#"<circle class="location {k}" data-name="{n}" cx="{x}" cy="{y}" r="0.25"/>"#,
            k = l.kind.as_str(),
            n = esc(&l.name),
            x = p.x,
            y = p.y
        );
    }
    let _ = writeln!(o, "</g>");
}

/// Location and elevator names. Text is drawn in SVG units (not flipped), at the transformed
/// points.
fn labels(o: &mut String, b: &Building, f: &Floor, level: i32, t: &SvgTransform) {
    let s = t.scale;
    let _ = writeln!(o, r#"<g class="labels" font-size="{:.1}">"#, 0.8 * s);
    for l in &f.locations {
        let at = match (&l.area, l.kind) {
            (Some(a), LocationKind::Office) => a.center(),
            _ => Point::new(l.pose.x, l.pose.y + 0.45),
        };
        let (x, y) = t.to_svg(at);
        let _ = writeln!(
            o,
            r#"<text class="label" x="{x:.1}" y="{y:.1}" style="font-size:{fs:.1}px">{n}</text>"#,
            fs = 0.8 * s,
            n = esc(&l.name)
        );
    }
    for e in &b.elevators {
        if e.stops.iter().any(|st| st.floor == level) {
            let (x, y) = t.to_svg(e.shaft.center());
            let _ = writeln!(
                o,
                r#"<text class="elevator-label" x="{x:.1}" y="{y:.1}" style="font-size:{fs:.1}px">{n}</text>"#,
                fs = 0.9 * s,
                n = esc(&e.name)
            );
        }
    }
    let _ = writeln!(o, "</g>");
}

fn shape_svg(o: &mut String, s: &Shape, class: &str) {
    match s {
        Shape::Rect(r) => {
            let _ = write!(
                o,
                r#"<rect class="{class}" x="{}" y="{}" width="{}" height="{}"/>"#,
                r.min.x,
                r.min.y,
                r.width(),
                r.height()
            );
        }
        Shape::Polygon(poly) => {
            let pts: Vec<String> = poly.iter().map(|p| format!("{},{}", p.x, p.y)).collect();
            let _ = write!(
                o,
                r#"<polygon class="{class}" points="{}"/>"#,
                pts.join(" ")
            );
        }
        Shape::Circle { center, radius } => {
            let _ = write!(
                o,
                r#"<circle class="{class}" cx="{}" cy="{}" r="{}"/>"#,
                center.x, center.y, radius
            );
        }
        Shape::Segment { a, b } => {
            let _ = write!(
                o,
                r#"<line class="{class}" x1="{}" y1="{}" x2="{}" y2="{}"/>"#,
                a.x, a.y, b.x, b.y
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FIXTURE: &str = include_str!("../tests/fixtures/two_floors.toml");

    #[test]
    fn transform_round_trips_and_flips_y() {
        let b = Building::from_toml_str(FIXTURE, "f").unwrap();
        let t = SvgTransform::for_building(&b, 10.0);
        let (sx, sy) = t.to_svg(Point::new(0.0, 8.0));
        assert!((sx - 10.0).abs() < 1e-9 && (sy - 10.0).abs() < 1e-9);
        let (_, sy_south) = t.to_svg(Point::new(0.0, 0.0));
        assert!(sy_south > sy, "north must be up");
        let p = t.to_map(123.0, 45.0);
        let (bx, by) = t.to_svg(p);
        assert!((bx - 123.0).abs() < 1e-9 && (by - 45.0).abs() < 1e-9);
    }

    #[test]
    fn svg_has_walls_rooms_furniture_elevators_and_route() {
        let b = Building::from_toml_str(FIXTURE, "f").unwrap();
        let opts = RenderOptions {
            route: vec![vec![Point::new(1.5, 1.5), Point::new(9.0, 4.0)]],
            ..Default::default()
        };
        let svg = render_svg(&b, 1, &opts).unwrap();
        assert_eq!(svg.matches(r#"class="wall""#).count(), 6);
        assert!(svg.contains(r#"data-location="101""#));
        assert!(svg.contains(r#"data-id="101-desk""#));
        assert!(svg.contains(r#"data-elevator="A""#));
        assert!(svg.contains(r#"<polyline class="route" points="1.5,1.5 9,4"/>"#));
        assert!(svg.contains(">101</text>"));
        assert!(render_svg(&b, 9, &opts).is_none());
    }
}
