//! The generator of the default map, `maps/office.toml`: an office building modelled on the
//! paper's (CMU's Gates-Hillman Center): floor 7 with 88 offices, floors 6 and 8 with fewer,
//! joined by two elevators. `umr map generate-office -o maps/office.toml` writes it; a test
//! checks the committed file is exactly this output.
//!
//! Every floor has the same shell, 100 m × 50 m (x east, y north):
//!
//! ```text
//! y 44–50    north outer offices (x7701–x7724 on floor 7), doors on the north corridor
//! y 41.6–44  north corridor
//! y 35.6–41.6 north inner offices (x7601…), doors on the north corridor
//! y 26.2–35.6 core north: meeting room, atrium (open), café (open), seminar room
//! y 23.8–26.2 core corridor (x 7.2–92.8)
//! y 14.4–23.8 core south: lounge (open), kitchen, dead-end alcove + printer room,
//!             elevator lobby with shafts A and B and the docks, lab (two doors)
//! y 8.4–14.4 south inner offices (x7101…), doors on the south corridor
//! y 6–8.4    south corridor
//! y 0–6      south outer offices (x7001–x7024), doors on the south corridor
//! ```
//!
//! Three north–south corridors (x 4.8–7.2, 48.8–51.2, 92.8–95.2) join the south, core and
//! north corridors, so every corridor is part of a loop; the alcove (x 40–42, from the core
//! corridor south to y 14.4) is a dead end with the printer room off it. Offices hold a desk
//! (table), a desk chair and a guest chair (legged), a bookshelf, some a plant.

use std::f64::consts::FRAC_PI_2;

use crate::file::{
    to_toml, BuildingFile, DoorFile, ElevatorFile, FloorFile, FurnitureFile, LocationFile, Side,
    StopFile, FORMAT_VERSION,
};
use crate::model::{FurnitureKind, LocationKind};

/// The default map's file name in the repository.
pub const DEFAULT_MAP: &str = "maps/office.toml";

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
struct Row {
    /// y of the wall with the doors (on the corridor).
    door_y: f64,
    /// y of the back wall.
    back_y: f64,
    /// Whether this row draws its back wall (the outer rows' back wall is the façade).
    draw_back: bool,
    /// (x_start, x_end, offices) per stretch of the row.
    segments: Vec<(f64, f64, usize)>,
    /// Number of the first office; the next ones count up west to east.
    first: u32,
}

struct FloorBuilder {
    f: FloorFile,
    office_count: usize,
}

impl FloorBuilder {
    fn new(level: i32) -> Self {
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

    fn wall(&mut self, x1: f64, y1: f64, x2: f64, y2: f64) {
        self.f.walls.push([r2(x1), r2(y1), r2(x2), r2(y2)]);
    }

    /// A horizontal wall at `y` from `x0` to `x1` with openings `gaps` (sorted, inside).
    fn hwall(&mut self, y: f64, x0: f64, x1: f64, gaps: &[(f64, f64)]) {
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
    fn vwall(&mut self, x: f64, y0: f64, y1: f64, gaps: &[(f64, f64)]) {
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

    fn door(&mut self, name: &str, a: (f64, f64), b: (f64, f64), room: Option<&str>) {
        self.f.doors.push(DoorFile {
            name: name.into(),
            from: [r2(a.0), r2(a.1)],
            to: [r2(b.0), r2(b.1)],
            room: room.map(Into::into),
        });
    }

    fn loc(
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

    fn table(&mut self, id: String, r: [f64; 4], height: Option<f64>) {
        self.rect_item(id, FurnitureKind::Table, r, height, None);
    }

    fn chair(&mut self, id: String, r: [f64; 4], back: Option<Side>) {
        self.rect_item(id, FurnitureKind::Chair, r, None, back);
    }

    fn sofa(&mut self, id: String, r: [f64; 4]) {
        self.rect_item(id, FurnitureKind::Sofa, r, None, None);
    }

    fn cabinet(&mut self, id: String, r: [f64; 4], height: f64) {
        self.rect_item(id, FurnitureKind::Cabinet, r, Some(height), None);
    }

    fn plant(&mut self, id: String, x: f64, y: f64, radius: f64) {
        self.f.furniture.push(FurnitureFile {
            id,
            kind: Some(FurnitureKind::Plant),
            center: Some([r2(x), r2(y)]),
            radius: Some(radius),
            ..Default::default()
        });
    }

    /// A table with `per_side` chairs along each long (east–west) side.
    fn table_with_chairs(&mut self, id: &str, r: [f64; 4], per_side: usize) {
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

    fn office_row(&mut self, row: &Row) {
        let dir = if row.back_y > row.door_y { 1.0 } else { -1.0 };
        let depth = (row.back_y - row.door_y).abs();
        // Local (u along the row, v into the room) to map coordinates.
        let mut number = row.first;
        for &(xs, xe, n) in &row.segments {
            let w = (xe - xs) / n as f64;
            let mut gaps = Vec::new();
            for k in 0..n {
                let x0 = xs + w * k as f64;
                let at = |u: f64, v: f64| (x0 + u, row.door_y + dir * v);
                let rect = |u0: f64, v0: f64, u1: f64, v1: f64| {
                    let (a, b) = (at(u0, v0), at(u1, v1));
                    [a.0, a.1, b.0, b.1]
                };
                let name = number.to_string();
                let (da, db) = (w - 0.4 - DOOR_M, w - 0.4);
                gaps.push((x0 + da, x0 + db));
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
                number += 1;
                self.office_count += 1;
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
}

/// How many offices each row has on a floor.
struct FloorPlan {
    level: i32,
    /// Offices in the south and north outer rows (each spans x 2–98).
    outer: usize,
    /// Offices per stretch of the inner rows (two stretches: x 7.2–48.8 and 51.2–92.8).
    inner: usize,
    docks: bool,
}

fn build_floor(p: &FloorPlan) -> FloorFile {
    let l = p.level;
    let mut b = FloorBuilder::new(l);
    let series = |s: u32| (l as u32) * 1000 + s;
    // Façade.
    b.wall(0.0, 0.0, 100.0, 0.0);
    b.wall(100.0, 0.0, 100.0, 50.0);
    b.wall(100.0, 50.0, 0.0, 50.0);
    b.wall(0.0, 50.0, 0.0, 0.0);
    // Outer rows, with closets at both ends.
    b.office_row(&Row {
        door_y: 6.0,
        back_y: 0.0,
        draw_back: false,
        segments: vec![(2.0, 98.0, p.outer)],
        first: series(1),
    });
    b.office_row(&Row {
        door_y: 44.0,
        back_y: 50.0,
        draw_back: false,
        segments: vec![(2.0, 98.0, p.outer)],
        first: series(701),
    });
    for y in [6.0, 44.0] {
        b.hwall(y, 0.0, 2.0, &[]);
        b.hwall(y, 98.0, 100.0, &[]);
    }
    // Inner rows.
    let inner = vec![(7.2, 48.8, p.inner), (51.2, 92.8, p.inner)];
    b.office_row(&Row {
        door_y: 8.4,
        back_y: 14.4,
        draw_back: true,
        segments: inner.clone(),
        first: series(101),
    });
    b.office_row(&Row {
        door_y: 41.6,
        back_y: 35.6,
        draw_back: true,
        segments: inner,
        first: series(601),
    });
    // Stair blocks west and east of the north–south corridors (closed).
    for (xa, xb) in [(0.0, 4.8), (95.2, 100.0)] {
        b.hwall(8.4, xa, xb, &[]);
        b.hwall(41.6, xa, xb, &[]);
    }
    b.vwall(4.8, 8.4, 41.6, &[]);
    b.vwall(95.2, 8.4, 41.6, &[]);
    // West corridor's east side: lounge (opening), meeting room.
    b.vwall(7.2, 14.4, 23.8, &[(17.0, 21.0)]);
    b.vwall(7.2, 26.2, 35.6, &[]);
    // Middle corridor: printer room wall (west), lobby (open east), atrium opening (west),
    // café (open east).
    b.vwall(48.8, 14.4, 23.8, &[]);
    b.vwall(48.8, 26.2, 35.6, &[(28.0, 33.0)]);
    b.vwall(51.2, 14.4, 23.8, &[(15.4, 22.8)]);
    b.vwall(51.2, 26.2, 35.6, &[(27.2, 34.6)]);
    // East corridor's west side: lab, seminar room (door).
    b.vwall(92.8, 14.4, 23.8, &[]);
    b.vwall(92.8, 26.2, 35.6, &[(30.0, 31.2)]);
    b.door(
        &format!("d-seminar-{l}-e"),
        (92.8, 30.0),
        (92.8, 31.2),
        Some(&format!("seminar-{l}")),
    );

    // Core corridor, south side: lounge open, kitchen door, alcove mouth open, printer wall,
    // lobby open, filler over shaft B, lab doors.
    b.hwall(23.8, 28.0, 40.0, &[(33.0, 34.2)]);
    b.door(
        &format!("d-kitchen-{l}"),
        (33.0, 23.8),
        (34.2, 23.8),
        Some(&format!("kitchen-{l}")),
    );
    b.hwall(23.8, 42.0, 48.8, &[]);
    b.hwall(23.8, 62.0, 92.8, &[(70.0, 71.2), (86.0, 87.2)]);
    b.door(
        &format!("d-lab-{l}-w"),
        (70.0, 23.8),
        (71.2, 23.8),
        Some(&format!("lab-{l}")),
    );
    b.door(
        &format!("d-lab-{l}-e"),
        (86.0, 23.8),
        (87.2, 23.8),
        Some(&format!("lab-{l}")),
    );
    // Core corridor, north side: meeting door, atrium open, café open, seminar door.
    b.hwall(26.2, 7.2, 20.0, &[(13.0, 14.2)]);
    b.door(
        &format!("d-meeting-{l}"),
        (13.0, 26.2),
        (14.2, 26.2),
        Some(&format!("meeting-{l}")),
    );
    b.hwall(26.2, 70.0, 92.8, &[(80.0, 81.2)]);
    b.door(
        &format!("d-seminar-{l}-s"),
        (80.0, 26.2),
        (81.2, 26.2),
        Some(&format!("seminar-{l}")),
    );
    // Core partitions.
    b.vwall(28.0, 14.4, 23.8, &[]);
    b.vwall(40.0, 14.4, 23.8, &[]);
    b.vwall(42.0, 14.4, 23.8, &[(17.0, 18.2)]);
    b.door(
        &format!("d-printer-{l}"),
        (42.0, 17.0),
        (42.0, 18.2),
        Some(&format!("printer-{l}")),
    );
    b.vwall(62.0, 14.4, 23.8, &[(15.5, 18.0), (20.0, 22.5)]);
    b.vwall(64.5, 14.4, 23.8, &[]);
    b.vwall(20.0, 26.2, 35.6, &[]);
    b.vwall(70.0, 26.2, 35.6, &[]);

    // Lounge (open area, south-west core).
    b.loc(
        &format!("lounge-{l}"),
        LocationKind::Lounge,
        17.6,
        20.0,
        0.0,
        Some([7.2, 14.4, 28.0, 23.8]),
    );
    for (k, x) in [10.0, 14.0].into_iter().enumerate() {
        b.table_with_chairs(
            &format!("lounge-{l}-t{}", k + 1),
            [x, 16.0, x + 1.6, 16.9],
            2,
        );
    }
    b.sofa(format!("lounge-{l}-sofa1"), [20.0, 15.0, 22.2, 15.9]);
    b.sofa(format!("lounge-{l}-sofa2"), [24.5, 15.0, 26.7, 15.9]);
    b.table(
        format!("lounge-{l}-coffee"),
        [21.0, 16.6, 22.0, 17.2],
        Some(0.45),
    );
    b.plant(format!("lounge-{l}-plant1"), 7.8, 15.0, 0.35);
    b.plant(format!("lounge-{l}-plant2"), 27.4, 15.0, 0.35);
    b.plant(format!("lounge-{l}-plant3"), 27.4, 23.0, 0.35);
    // Kitchen.
    b.loc(
        &format!("kitchen-{l}"),
        LocationKind::Kitchen,
        33.6,
        22.4,
        -FRAC_PI_2,
        Some([28.0, 14.4, 40.0, 23.8]),
    );
    b.cabinet(
        format!("kitchen-{l}-counter"),
        [28.2, 14.6, 39.8, 15.3],
        0.9,
    );
    b.cabinet(format!("kitchen-{l}-fridge"), [38.9, 15.4, 39.8, 16.2], 1.8);
    b.table_with_chairs(&format!("kitchen-{l}-t1"), [31.0, 18.0, 33.0, 19.0], 2);
    // Dead-end alcove and the printer room off it.
    b.loc(
        &format!("alcove-{l}"),
        LocationKind::DeadEnd,
        41.0,
        15.2,
        -FRAC_PI_2,
        Some([40.0, 14.4, 42.0, 23.8]),
    );
    b.loc(
        &format!("printer-{l}"),
        LocationKind::Printer,
        43.4,
        17.6,
        0.0,
        Some([42.0, 14.4, 48.8, 23.8]),
    );
    b.cabinet(
        format!("printer-{l}-printer"),
        [46.5, 15.0, 48.3, 16.0],
        1.1,
    );
    b.cabinet(format!("printer-{l}-shelf"), [47.9, 18.0, 48.6, 21.0], 1.8);
    // Elevator lobby: shafts A and B on its east side, the docks along its south wall.
    b.loc(
        &format!("elevator-A-{l}"),
        LocationKind::ElevatorLobby,
        60.6,
        16.75,
        0.0,
        Some([51.2, 14.4, 62.0, 23.8]),
    );
    b.loc(
        &format!("elevator-B-{l}"),
        LocationKind::ElevatorLobby,
        60.6,
        21.25,
        0.0,
        Some([51.2, 14.4, 62.0, 23.8]),
    );
    if p.docks {
        b.loc("dock-1", LocationKind::Dock, 53.5, 15.3, -FRAC_PI_2, None);
        b.loc("dock-2", LocationKind::Dock, 55.5, 15.3, -FRAC_PI_2, None);
    }
    b.sofa(format!("lobby-{l}-bench"), [57.0, 14.5, 59.0, 15.1]);
    b.plant(format!("lobby-{l}-plant"), 52.0, 23.0, 0.35);
    // Lab: benches with stools, cabinets on the east wall; two doors make a loop.
    b.loc(
        &format!("lab-{l}"),
        LocationKind::Lab,
        70.6,
        22.4,
        -FRAC_PI_2,
        Some([64.5, 14.4, 92.8, 23.8]),
    );
    for (k, x) in [67.0, 72.0, 77.0, 82.0, 87.0].into_iter().enumerate() {
        for (m, y) in [15.5, 19.0].into_iter().enumerate() {
            let id = format!("lab-{l}-bench{}{}", k + 1, ["a", "b"][m]);
            b.table(id.clone(), [x, y, x + 2.4, y + 0.9], Some(0.9));
            b.chair(
                format!("{id}-stool"),
                [x + 0.95, y + 1.0, x + 1.45, y + 1.5],
                None,
            );
        }
    }
    b.cabinet(format!("lab-{l}-cabinets"), [92.0, 15.0, 92.6, 23.0], 2.0);
    // Meeting room.
    b.loc(
        &format!("meeting-{l}"),
        LocationKind::Meeting,
        13.6,
        27.6,
        FRAC_PI_2,
        Some([7.2, 26.2, 20.0, 35.6]),
    );
    b.table_with_chairs(&format!("meeting-{l}"), [10.0, 29.5, 17.0, 31.5], 5);
    // Atrium (open to the core and middle corridors).
    b.loc(
        &format!("atrium-{l}"),
        LocationKind::Lounge,
        34.0,
        31.0,
        0.0,
        Some([20.0, 26.2, 48.8, 35.6]),
    );
    for (k, x) in [24.0, 29.0, 39.0, 44.0].into_iter().enumerate() {
        for (m, y) in [29.5, 32.5].into_iter().enumerate() {
            cafe_table(
                &mut b,
                &format!("atrium-{l}-t{}{}", k + 1, ["a", "b"][m]),
                x,
                y,
            );
        }
    }
    b.sofa(format!("atrium-{l}-sofa1"), [22.0, 34.5, 24.2, 35.4]);
    b.sofa(format!("atrium-{l}-sofa2"), [40.0, 34.5, 42.2, 35.4]);
    b.plant(format!("atrium-{l}-plant1"), 21.0, 27.2, 0.4);
    b.plant(format!("atrium-{l}-plant2"), 47.8, 34.8, 0.4);
    b.plant(format!("atrium-{l}-plant3"), 30.0, 34.9, 0.4);
    // Café (open to the middle corridor).
    b.loc(
        &format!("cafe-{l}"),
        LocationKind::Lounge,
        60.0,
        31.0,
        0.0,
        Some([51.2, 26.2, 70.0, 35.6]),
    );
    for (k, x) in [55.0, 65.0].into_iter().enumerate() {
        for (m, y) in [29.5, 32.5].into_iter().enumerate() {
            cafe_table(
                &mut b,
                &format!("cafe-{l}-t{}{}", k + 1, ["a", "b"][m]),
                x,
                y,
            );
        }
    }
    b.sofa(format!("cafe-{l}-sofa"), [58.9, 34.5, 61.1, 35.4]);
    b.plant(format!("cafe-{l}-plant"), 69.3, 34.9, 0.35);
    // Seminar room: two rows of long tables, chairs behind them.
    b.loc(
        &format!("seminar-{l}"),
        LocationKind::Meeting,
        80.6,
        27.6,
        FRAC_PI_2,
        Some([70.0, 26.2, 92.8, 35.6]),
    );
    for (k, y) in [30.0, 32.8].into_iter().enumerate() {
        b.table(
            format!("seminar-{l}-row{}", k + 1),
            [73.0, y, 89.0, y + 0.6],
            None,
        );
        for c in 0..8 {
            let x = 73.5 + 2.0 * c as f64;
            b.chair(
                format!("seminar-{l}-row{}-chair{}", k + 1, c + 1),
                [x, y + 0.75, x + 0.5, y + 1.25],
                Some(Side::North),
            );
        }
    }
    b.f
}

fn cafe_table(b: &mut FloorBuilder, id: &str, x: f64, y: f64) {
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

/// The floors of the default building and how many offices each row holds.
fn plans() -> [FloorPlan; 3] {
    [
        FloorPlan {
            level: 6,
            outer: 12,
            inner: 2,
            docks: false,
        },
        // 24 + 24 outer + 2 × (10 + 10) inner = 88 offices.
        FloorPlan {
            level: 7,
            outer: 24,
            inner: 10,
            docks: true,
        },
        FloorPlan {
            level: 8,
            outer: 8,
            inner: 1,
            docks: false,
        },
    ]
}

/// The default building.
pub fn generate() -> BuildingFile {
    let floors: Vec<FloorFile> = plans().iter().map(build_floor).collect();
    let elevators = ["A", "B"]
        .iter()
        .zip([[62.0, 15.5, 64.5, 18.0], [62.0, 20.0, 64.5, 22.5]])
        .map(|(name, shaft)| ElevatorFile {
            name: name.to_string(),
            shaft,
            wait_s: 60.0,
            ride_s_per_floor: 8.0,
            stops: plans()
                .iter()
                .map(|p| StopFile {
                    floor: p.level,
                    lobby: format!("elevator-{name}-{}", p.level),
                })
                .collect(),
        })
        .collect();
    BuildingFile {
        format: FORMAT_VERSION,
        name: "Office building (after CMU Gates-Hillman Center)".into(),
        floors,
        elevators,
        navigation: None,
    }
}

/// The header comment of the generated file.
pub const HEADER: &str =
    "The default UMR building: floors 6, 7 (88 offices) and 8 of an office building modelled on
CMU's Gates-Hillman Center, 100 m x 50 m per floor, joined by elevators A and B.
Generated by `umr map generate-office -o maps/office.toml` (crates/map/src/office.rs); the
format is described field by field in docs/map-format.md. Units: metres, seconds, radians;
x east, y north. Rectangles are [x_min, y_min, x_max, y_max].";

/// The default building as the text of `maps/office.toml`.
pub fn generate_toml() -> String {
    to_toml(&generate(), HEADER)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::parse;
    use crate::plan::PlannerConfig;

    #[test]
    fn floor_seven_has_the_papers_88_offices() {
        let b = generate();
        let f7 = b.floors.iter().find(|f| f.level == 7).unwrap();
        let offices: Vec<&str> = f7
            .locations
            .iter()
            .filter(|l| l.kind == LocationKind::Office)
            .map(|l| l.name.as_str())
            .collect();
        assert_eq!(offices.len(), 88);
        assert!(offices.contains(&"7005") && offices.contains(&"7705"));
        for f in &b.floors {
            if f.level != 7 {
                let n = f
                    .locations
                    .iter()
                    .filter(|l| l.kind == LocationKind::Office)
                    .count();
                assert!(n < 88, "floor {} has {n} offices", f.level);
            }
        }
    }

    #[test]
    fn the_generated_building_loads_without_problems() {
        let text = generate_toml();
        let loaded =
            parse(&text, "generated", &PlannerConfig::default()).unwrap_or_else(|e| panic!("{e}"));
        assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
        assert_eq!(loaded.building.floors.len(), 3);
    }
}
