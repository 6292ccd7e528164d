//! Planar geometry in the map frame: points, rectangles, segments, polygons, circles, and the
//! exact distance from a point to each of them. Metres; x east, y north, angles CCW from x.

use serde::{Deserialize, Serialize};

/// A point on a floor, metres in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

impl Point {
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    pub fn dist(self, other: Point) -> f64 {
        // Not `hypot`: map coordinates never overflow a square, and the planner calls this in
        // its inner loops, where libm's careful `hypot` costs several times a square root.
        let (dx, dy) = (self.x - other.x, self.y - other.y);
        (dx * dx + dy * dy).sqrt()
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    fn sub(self, o: Point) -> Point {
        Point::new(self.x - o.x, self.y - o.y)
    }

    fn dot(self, o: Point) -> f64 {
        self.x * o.x + self.y * o.y
    }

    fn cross(self, o: Point) -> f64 {
        self.x * o.y - self.y * o.x
    }

    /// The point `t` of the way from `self` to `other` (0 = self, 1 = other).
    pub fn lerp(self, other: Point, t: f64) -> Point {
        Point::new(
            self.x + (other.x - self.x) * t,
            self.y + (other.y - self.y) * t,
        )
    }
}

/// A planar pose: where a robot stands and which way it faces (θ in radians, CCW from +x).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Pose {
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    pub fn point(self) -> Point {
        Point::new(self.x, self.y)
    }
}

/// An axis-aligned rectangle, `min` the south-west corner, `max` the north-east one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    pub min: Point,
    pub max: Point,
}

impl Rect {
    /// The rectangle spanned by two opposite corners, in any order.
    pub fn from_corners(a: Point, b: Point) -> Self {
        Self {
            min: Point::new(a.x.min(b.x), a.y.min(b.y)),
            max: Point::new(a.x.max(b.x), a.y.max(b.y)),
        }
    }

    pub fn width(&self) -> f64 {
        self.max.x - self.min.x
    }

    pub fn height(&self) -> f64 {
        self.max.y - self.min.y
    }

    pub fn center(&self) -> Point {
        self.min.lerp(self.max, 0.5)
    }

    pub fn contains(&self, p: Point) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// Distance from `p` to the rectangle (0 inside).
    pub fn distance(&self, p: Point) -> f64 {
        let dx = (self.min.x - p.x).max(0.0).max(p.x - self.max.x);
        let dy = (self.min.y - p.y).max(0.0).max(p.y - self.max.y);
        dx.hypot(dy)
    }

    /// The four corners, counter-clockwise from `min`.
    pub fn corners(&self) -> [Point; 4] {
        [
            self.min,
            Point::new(self.max.x, self.min.y),
            self.max,
            Point::new(self.min.x, self.max.y),
        ]
    }

    /// The smallest rectangle holding both.
    pub fn union(&self, o: &Rect) -> Rect {
        Rect {
            min: Point::new(self.min.x.min(o.min.x), self.min.y.min(o.min.y)),
            max: Point::new(self.max.x.max(o.max.x), self.max.y.max(o.max.y)),
        }
    }

    /// The rectangle grown by `m` on every side.
    pub fn inflate(&self, m: f64) -> Rect {
        Rect {
            min: Point::new(self.min.x - m, self.min.y - m),
            max: Point::new(self.max.x + m, self.max.y + m),
        }
    }
}

/// Distance from `p` to the segment `a`–`b`.
pub fn segment_distance(p: Point, a: Point, b: Point) -> f64 {
    let ab = b.sub(a);
    let len2 = ab.dot(ab);
    if len2 == 0.0 {
        return p.dist(a);
    }
    let t = (p.sub(a).dot(ab) / len2).clamp(0.0, 1.0);
    p.dist(a.lerp(b, t))
}

/// Whether the segments `a`–`b` and `c`–`d` touch or cross.
pub fn segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool {
    let d1 = b.sub(a).cross(c.sub(a));
    let d2 = b.sub(a).cross(d.sub(a));
    let d3 = d.sub(c).cross(a.sub(c));
    let d4 = d.sub(c).cross(b.sub(c));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: Point, q: Point, r: Point, cr: f64| {
        cr == 0.0
            && r.x >= p.x.min(q.x)
            && r.x <= p.x.max(q.x)
            && r.y >= p.y.min(q.y)
            && r.y <= p.y.max(q.y)
    };
    on(a, b, c, d1) || on(a, b, d, d2) || on(c, d, a, d3) || on(c, d, b, d4)
}

/// Distance between the segments `a`–`b` and `c`–`d` (0 when they cross).
pub fn segment_segment_distance(a: Point, b: Point, c: Point, d: Point) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    segment_distance(a, c, d)
        .min(segment_distance(b, c, d))
        .min(segment_distance(c, a, b))
        .min(segment_distance(d, a, b))
}

/// Whether `p` lies inside the simple polygon `poly` (even-odd rule; boundary counts as
/// inside only up to rounding).
pub fn polygon_contains(poly: &[Point], p: Point) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + n - 1) % n];
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Distance from `p` to the polygon's area (0 inside).
pub fn polygon_distance(poly: &[Point], p: Point) -> f64 {
    if polygon_contains(poly, p) {
        return 0.0;
    }
    polygon_edges(poly)
        .map(|(a, b)| segment_distance(p, a, b))
        .fold(f64::INFINITY, f64::min)
}

/// The closed polygon's edges, the last joining back to the first.
pub fn polygon_edges(poly: &[Point]) -> impl Iterator<Item = (Point, Point)> + '_ {
    (0..poly.len()).map(move |i| (poly[i], poly[(i + 1) % poly.len()]))
}

/// Twice the signed area of the polygon (positive when counter-clockwise).
pub fn polygon_area2(poly: &[Point]) -> f64 {
    polygon_edges(poly).map(|(a, b)| a.cross(b)).sum()
}

/// The bounding rectangle of a non-empty set of points.
pub fn bounds_of(points: impl IntoIterator<Item = Point>) -> Option<Rect> {
    let mut it = points.into_iter();
    let first = it.next()?;
    let mut r = Rect {
        min: first,
        max: first,
    };
    for p in it {
        r.min.x = r.min.x.min(p.x);
        r.min.y = r.min.y.min(p.y);
        r.max.x = r.max.x.max(p.x);
        r.max.y = r.max.y.max(p.y);
    }
    Some(r)
}

/// An area a robot cannot enter: a wall, a furniture part that reaches into the robot's
/// height, an elevator shaft, or an obstacle added at runtime.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// An axis-aligned rectangle.
    Rect(Rect),
    /// A simple polygon, vertices in order (either orientation).
    Polygon(Vec<Point>),
    /// A disc.
    Circle { center: Point, radius: f64 },
    /// A line segment of no thickness (a wall).
    Segment { a: Point, b: Point },
}

impl Shape {
    /// A disc-shaped obstacle, e.g. a trolley or a person standing still.
    pub fn disc(x: f64, y: f64, radius: f64) -> Shape {
        Shape::Circle {
            center: Point::new(x, y),
            radius,
        }
    }

    /// Exact distance from `p` to the shape (0 inside or on it).
    pub fn distance(&self, p: Point) -> f64 {
        match self {
            Shape::Rect(r) => r.distance(p),
            Shape::Polygon(poly) => polygon_distance(poly, p),
            Shape::Circle { center, radius } => (p.dist(*center) - radius).max(0.0),
            Shape::Segment { a, b } => segment_distance(p, *a, *b),
        }
    }

    /// Exact distance from the segment `a`–`b` to the shape (0 if they touch).
    pub fn segment_distance(&self, a: Point, b: Point) -> f64 {
        match self {
            Shape::Rect(r) => {
                if r.contains(a) || r.contains(b) {
                    return 0.0;
                }
                let c = r.corners();
                (0..4)
                    .map(|i| segment_segment_distance(a, b, c[i], c[(i + 1) % 4]))
                    .fold(f64::INFINITY, f64::min)
            }
            Shape::Polygon(poly) => {
                if polygon_contains(poly, a) || polygon_contains(poly, b) {
                    return 0.0;
                }
                polygon_edges(poly)
                    .map(|(c, d)| segment_segment_distance(a, b, c, d))
                    .fold(f64::INFINITY, f64::min)
            }
            Shape::Circle { center, radius } => (segment_distance(*center, a, b) - radius).max(0.0),
            Shape::Segment { a: c, b: d } => segment_segment_distance(a, b, *c, *d),
        }
    }

    /// The bounding rectangle.
    pub fn bounds(&self) -> Rect {
        match self {
            Shape::Rect(r) => *r,
            Shape::Polygon(poly) => bounds_of(poly.iter().copied()).unwrap_or(Rect {
                min: Point::default(),
                max: Point::default(),
            }),
            Shape::Circle { center, radius } => Rect {
                min: Point::new(center.x - radius, center.y - radius),
                max: Point::new(center.x + radius, center.y + radius),
            },
            Shape::Segment { a, b } => Rect::from_corners(*a, *b),
        }
    }

    /// Whether every number in the shape is finite and its sizes are positive.
    pub fn check(&self) -> Result<(), String> {
        match self {
            Shape::Rect(r) => {
                if !(r.min.is_finite() && r.max.is_finite()) {
                    return Err("rectangle has a non-finite coordinate".into());
                }
                if r.width() <= 0.0 || r.height() <= 0.0 {
                    return Err(format!(
                        "rectangle has no area ({:.3} m × {:.3} m)",
                        r.width(),
                        r.height()
                    ));
                }
            }
            Shape::Polygon(poly) => {
                if poly.len() < 3 {
                    return Err(format!(
                        "polygon needs at least 3 vertices, has {}",
                        poly.len()
                    ));
                }
                if poly.iter().any(|p| !p.is_finite()) {
                    return Err("polygon has a non-finite coordinate".into());
                }
                if polygon_area2(poly).abs() < 1e-9 {
                    return Err("polygon has no area".into());
                }
            }
            Shape::Circle { center, radius } => {
                if !center.is_finite() || !radius.is_finite() {
                    return Err("circle has a non-finite number".into());
                }
                if *radius <= 0.0 {
                    return Err(format!("circle radius must be positive, got {radius}"));
                }
            }
            Shape::Segment { a, b } => {
                if !(a.is_finite() && b.is_finite()) {
                    return Err("segment has a non-finite coordinate".into());
                }
                if a.dist(*b) < 1e-6 {
                    return Err("segment has zero length".into());
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_projects_and_clamps() {
        let a = Point::new(0.0, 0.0);
        let b = Point::new(10.0, 0.0);
        assert!((segment_distance(Point::new(5.0, 3.0), a, b) - 3.0).abs() < 1e-12);
        assert!((segment_distance(Point::new(-3.0, 4.0), a, b) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn crossing_segments_have_zero_distance() {
        let d = segment_segment_distance(
            Point::new(0.0, -1.0),
            Point::new(0.0, 1.0),
            Point::new(-1.0, 0.0),
            Point::new(1.0, 0.0),
        );
        assert_eq!(d, 0.0);
        let d = segment_segment_distance(
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(0.0, 2.0),
            Point::new(1.0, 2.0),
        );
        assert!((d - 2.0).abs() < 1e-12);
    }

    #[test]
    fn polygon_inside_and_distance() {
        let tri = [
            Point::new(0.0, 0.0),
            Point::new(4.0, 0.0),
            Point::new(0.0, 4.0),
        ];
        assert!(polygon_contains(&tri, Point::new(1.0, 1.0)));
        assert!(!polygon_contains(&tri, Point::new(3.0, 3.0)));
        assert_eq!(polygon_distance(&tri, Point::new(1.0, 1.0)), 0.0);
        assert!((polygon_distance(&tri, Point::new(0.0, -2.0)) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn shape_segment_distance_detects_a_segment_through_a_rect() {
        let r = Shape::Rect(Rect::from_corners(
            Point::new(1.0, 1.0),
            Point::new(2.0, 2.0),
        ));
        assert_eq!(
            r.segment_distance(Point::new(0.0, 1.5), Point::new(3.0, 1.5)),
            0.0
        );
        let d = r.segment_distance(Point::new(0.0, 3.0), Point::new(3.0, 3.0));
        assert!((d - 1.0).abs() < 1e-12);
        let c = Shape::disc(0.0, 0.0, 1.0);
        assert!(
            (c.segment_distance(Point::new(-5.0, 2.0), Point::new(5.0, 2.0)) - 1.0).abs() < 1e-12
        );
    }

    #[test]
    fn shape_check_refuses_degenerate_shapes() {
        assert!(Shape::disc(0.0, 0.0, 0.0).check().is_err());
        assert!(
            Shape::Polygon(vec![Point::new(0.0, 0.0), Point::new(1.0, 1.0)])
                .check()
                .is_err()
        );
        assert!(Shape::Rect(Rect::from_corners(
            Point::new(0.0, 0.0),
            Point::new(0.0, 1.0)
        ))
        .check()
        .is_err());
        assert!(Shape::disc(f64::NAN, 0.0, 1.0).check().is_err());
    }
}
