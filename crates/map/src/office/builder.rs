//! Drawing one floor of the default building into a [`FloorFile`]: walls with openings, doors,
//! locations and furniture, every coordinate rounded as the file stores it, and a row of
//! furnished offices along a corridor.

use std::f64::consts::FRAC_PI_2;

use crate::file::{DoorFile, FloorFile, FurnitureFile, LocationFile, Side};
use crate::model::{FurnitureKind, LocationKind};

/// Width of every door opening, metres.
const DOOR_M: f64 = 1.0;
/// How far inside its door a room's stop pose is, metres.
const STOP_IN_M: f64 = 1.4;

fn r2(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

fn r4(v: f64) -> f64 {
    (v * 10000.0).round() / 10000.0
}

/// One row of offices sharing a door wall on a corridor.
pub(super) struct Row {
    /// y of the wall with the doors (on the corridor).
    pub(super) door_y: f64,
    /// y of the back wall.
    pub(super) back_y: f64,
    /// Whether this row draws its back wall (the outer rows' back wall is the façade).
    pub(super) draw_back: bool,
    /// (x_start, x_end, offices) per stretch of the row.
    pub(super) segments: Vec<(f64, f64, usize)>,
    /// Number of the first office; the next ones count up west to east.
    pub(super) first: u32,
}

pub(super) struct FloorBuilder {
    pub(super) f: FloorFile,
    pub(super) office_count: usize,
}

impl FloorBuilder {
    pub(super) fn new(level: i32) -> Self {
        Self {
            f: FloorFile {
                level,
                name: Some(format!("Floor {level}")),
                walls: Vec::new(),
                doors: Vec::new(),
                locations: Vec::new(),
                furniture: Vec::new(),
            },
            office_count: 0,
        }
    }

    pub(super) fn wall(&mut self, x1: f64, y1: f64, x2: f64, y2: f64) {
        self.f.walls.push([r2(x1), r2(y1), r2(x2), r2(y2)]);
    }

    /// A horizontal wall at `y` from `x0` to `x1` with openings `gaps` (sorted, inside).
    pub(super) fn hwall(&mut self, y: f64, x0: f64, x1: f64, gaps: &[(f64, f64)]) {
        let mut x = x0;
        for &(a, b) in gaps {
            if a > x + 1e-9 {
                self.wall(x, y, a, y);
            }
            x = b;
        }
        if x1 > x + 1e-9 {
            self.wall(x, y, x1, y);
        }
    }

    /// A vertical wall at `x` from `y0` to `y1` with openings `gaps`.
    pub(super) fn vwall(&mut self, x: f64, y0: f64, y1: f64, gaps: &[(f64, f64)]) {
        let mut y = y0;
        for &(a, b) in gaps {
            if a > y + 1e-9 {
                self.wall(x, y, x, a);
            }
            y = b;
        }
        if y1 > y + 1e-9 {
            self.wall(x, y, x, y1);
        }
    }

    pub(super) fn door(&mut self, name: &str, a: (f64, f64), b: (f64, f64), room: Option<&str>) {
        self.f.doors.push(DoorFile {
            name: name.into(),
            from: [r2(a.0), r2(a.1)],
            to: [r2(b.0), r2(b.1)],
            room: room.map(Into::into),
        });
    }

    pub(super) fn loc(
        &mut self,
        name: &str,
        kind: LocationKind,
        x: f64,
        y: f64,
        theta: f64,
        area: Option<[f64; 4]>,
    ) {
        self.f.locations.push(LocationFile {
            name: name.into(),
            kind,
            x: r2(x),
            y: r2(y),
            theta: r4(theta),
            area: area.map(|a| a.map(r2)),
        });
    }

    fn rect_item(
        &mut self,
        id: String,
        kind: FurnitureKind,
        r: [f64; 4],
        height: Option<f64>,
        back: Option<Side>,
    ) {
        let rect = [
            r[0].min(r[2]),
            r[1].min(r[3]),
            r[0].max(r[2]),
            r[1].max(r[3]),
        ]
        .map(r2);
        self.f.furniture.push(FurnitureFile {
            id,
            kind: Some(kind),
            rect: Some(rect),
            height,
            back,
            ..Default::default()
        });
    }

    pub(super) fn table(&mut self, id: String, r: [f64; 4], height: Option<f64>) {
        self.rect_item(id, FurnitureKind::Table, r, height, None);
    }

    pub(super) fn chair(&mut self, id: String, r: [f64; 4], back: Option<Side>) {
        self.rect_item(id, FurnitureKind::Chair, r, None, back);
    }

    pub(super) fn sofa(&mut self, id: String, r: [f64; 4]) {
        self.rect_item(id, FurnitureKind::Sofa, r, None, None);
    }

    pub(super) fn cabinet(&mut self, id: String, r: [f64; 4], height: f64) {
        self.rect_item(id, FurnitureKind::Cabinet, r, Some(height), None);
    }

    pub(super) fn plant(&mut self, id: String, x: f64, y: f64, radius: f64) {
        self.f.furniture.push(FurnitureFile {
            id,
            kind: Some(FurnitureKind::Plant),
            center: Some([r2(x), r2(y)]),
            radius: Some(radius),
            ..Default::default()
        });
    }

    /// A table with `per_side` chairs along each long (east–west) side.
    pub(super) fn table_with_chairs(&mut self, id: &str, r: [f64; 4], per_side: usize) {
        self.table(format!("{id}-table"), r, None);
        let (x0, y0, x1, y1) = (r[0], r[1], r[2], r[3]);
        let pitch = (x1 - x0) / per_side as f64;
        for k in 0..per_side {
            let cx = x0 + pitch * (k as f64 + 0.5);
            self.chair(
                format!("{id}-chair-s{}", k + 1),
                [cx - 0.25, y0 - 0.65, cx + 0.25, y0 - 0.15],
                Some(Side::South),
            );
            self.chair(
                format!("{id}-chair-n{}", k + 1),
                [cx - 0.25, y1 + 0.15, cx + 0.25, y1 + 0.65],
                Some(Side::North),
            );
        }
    }

    /// A row of furnished offices, each with its door on the corridor and a wall to the next.
    pub(super) fn office_row(&mut self, row: &Row) {
        let mut number = row.first;
        for &(xs, xe, n) in &row.segments {
            let w = (xe - xs) / n as f64;
            let mut gaps = Vec::new();
            for k in 0..n {
                let x0 = xs + w * k as f64;
                gaps.push(self.office(row, x0, w, number));
                number += 1;
            }
            self.vwall(
                xe,
                row.door_y.min(row.back_y),
                row.door_y.max(row.back_y),
                &[],
            );
            self.hwall(row.door_y, xs, xe, &gaps);
            if row.draw_back {
                self.hwall(row.back_y, xs, xe, &[]);
            }
        }
    }

    /// Office `number` of `row`, `w` wide from `x0`: door, location, desk, chairs, shelf, a
    /// plant in every fourth, its west wall. Returns the door's gap in the corridor wall.
    fn office(&mut self, row: &Row, x0: f64, w: f64, number: u32) -> (f64, f64) {
        let dir = if row.back_y > row.door_y { 1.0 } else { -1.0 };
        let depth = (row.back_y - row.door_y).abs();
        // Local (u along the row, v into the room) to map coordinates.
        let at = |u: f64, v: f64| (x0 + u, row.door_y + dir * v);
        let rect = |u0: f64, v0: f64, u1: f64, v1: f64| {
            let (a, b) = (at(u0, v0), at(u1, v1));
            [a.0, a.1, b.0, b.1]
        };
        let name = number.to_string();
        let (da, db) = (w - 0.4 - DOOR_M, w - 0.4);
        self.door(&format!("d{name}"), at(da, 0.0), at(db, 0.0), Some(&name));
        let (sx, sy) = at(w - 0.4 - DOOR_M / 2.0, STOP_IN_M);
        let theta = if dir > 0.0 { FRAC_PI_2 } else { -FRAC_PI_2 };
        let area = rect(0.0, 0.0, w, depth);
        let area = [
            area[0].min(area[2]),
            area[1].min(area[3]),
            area[0].max(area[2]),
            area[1].max(area[3]),
        ];
        self.loc(&name, LocationKind::Office, sx, sy, theta, Some(area));
        // Desk against the back wall, desk chair in front of it, guest chair beside.
        self.table(
            format!("{name}-desk"),
            rect(0.4, depth - 0.95, 2.0, depth - 0.15),
            None,
        );
        // The sitter faces the desk: the backrest is on the door's side.
        let back = if dir > 0.0 { Side::South } else { Side::North };
        self.chair(
            format!("{name}-chair"),
            rect(0.95, depth - 1.6, 1.45, depth - 1.1),
            Some(back),
        );
        self.chair(
            format!("{name}-guest"),
            rect(w - 1.6, depth - 0.9, w - 1.1, depth - 0.4),
            None,
        );
        self.cabinet(format!("{name}-shelf"), rect(0.08, 2.0, 0.48, 3.6), 1.8);
        if number % 4 == 1 {
            let (px, py) = at(w - 0.45, depth - 0.45);
            self.plant(format!("{name}-plant"), px, py, 0.3);
        }
        self.vwall(
            x0,
            row.door_y.min(row.back_y),
            row.door_y.max(row.back_y),
            &[],
        );
        self.office_count += 1;
        (x0 + da, x0 + db)
    }
}

/// A round café table with a chair west and east.
pub(super) fn cafe_table(b: &mut FloorBuilder, id: &str, x: f64, y: f64) {
    b.table(id.to_string(), [x - 0.4, y - 0.4, x + 0.4, y + 0.4], None);
    b.chair(
        format!("{id}-w"),
        [x - 0.95, y - 0.25, x - 0.45, y + 0.25],
        Some(Side::West),
    );
    b.chair(
        format!("{id}-e"),
        [x + 0.45, y - 0.25, x + 0.95, y + 0.25],
        Some(Side::East),
    );
}
