//! One floor of the default building, drawn part by part in file order: the shell and the
//! office rows, the corridors' walls, then each room of the core with its furniture.

use std::f64::consts::FRAC_PI_2;

use super::builder::{cafe_table, FloorBuilder, Row};
use crate::file::{FloorFile, Side};
use crate::model::LocationKind;

/// How many offices each row has on a floor.
pub(super) struct FloorPlan {
    pub(super) level: i32,
    /// Offices in the south and north outer rows (each spans x 2–98).
    pub(super) outer: usize,
    /// Offices per stretch of the inner rows (two stretches: x 7.2–48.8 and 51.2–92.8).
    pub(super) inner: usize,
    pub(super) docks: bool,
}

/// The floor `p.level`, every part in the order the file lists it.
pub(super) fn build_floor(p: &FloorPlan) -> FloorFile {
    let l = p.level;
    let mut b = FloorBuilder::new(l);
    shell_and_office_rows(&mut b, l, p);
    stairs_and_corridor_sides(&mut b, l);
    core_corridor_sides(&mut b, l);
    core_partitions(&mut b, l);
    lounge(&mut b, l);
    kitchen(&mut b, l);
    alcove_and_printer(&mut b, l);
    elevator_lobby(&mut b, l, p);
    lab(&mut b, l);
    meeting_room(&mut b, l);
    atrium(&mut b, l);
    cafe(&mut b, l);
    seminar_room(&mut b, l);
    b.f
}

/// The façade and the four rows of offices (the outer ones with closets at both ends).
fn shell_and_office_rows(b: &mut FloorBuilder, l: i32, p: &FloorPlan) {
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
}

/// The closed stair blocks and the sides of the three north–south corridors.
fn stairs_and_corridor_sides(b: &mut FloorBuilder, l: i32) {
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
}

/// The core corridor's two sides, with their doors and openings.
fn core_corridor_sides(b: &mut FloorBuilder, l: i32) {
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
}

/// The walls between the rooms of the core.
fn core_partitions(b: &mut FloorBuilder, l: i32) {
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
}

/// The lounge (open area, south-west core).
fn lounge(b: &mut FloorBuilder, l: i32) {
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
}

/// The kitchen.
fn kitchen(b: &mut FloorBuilder, l: i32) {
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
}

/// The dead-end alcove and the printer room off it.
fn alcove_and_printer(b: &mut FloorBuilder, l: i32) {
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
}

/// The elevator lobby: shafts A and B on its east side, the docks along its south wall.
fn elevator_lobby(b: &mut FloorBuilder, l: i32, p: &FloorPlan) {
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
}

/// The lab: benches with stools, cabinets on the east wall; two doors make a loop.
fn lab(b: &mut FloorBuilder, l: i32) {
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
}

/// The meeting room.
fn meeting_room(b: &mut FloorBuilder, l: i32) {
    b.loc(
        &format!("meeting-{l}"),
        LocationKind::Meeting,
        13.6,
        27.6,
        FRAC_PI_2,
        Some([7.2, 26.2, 20.0, 35.6]),
    );
    b.table_with_chairs(&format!("meeting-{l}"), [10.0, 29.5, 17.0, 31.5], 5);
}

/// The atrium (open to the core and middle corridors).
fn atrium(b: &mut FloorBuilder, l: i32) {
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
            cafe_table(b, &format!("atrium-{l}-t{}{}", k + 1, ["a", "b"][m]), x, y);
        }
    }
    b.sofa(format!("atrium-{l}-sofa1"), [22.0, 34.5, 24.2, 35.4]);
    b.sofa(format!("atrium-{l}-sofa2"), [40.0, 34.5, 42.2, 35.4]);
    b.plant(format!("atrium-{l}-plant1"), 21.0, 27.2, 0.4);
    b.plant(format!("atrium-{l}-plant2"), 47.8, 34.8, 0.4);
    b.plant(format!("atrium-{l}-plant3"), 30.0, 34.9, 0.4);
}

/// The café (open to the middle corridor).
fn cafe(b: &mut FloorBuilder, l: i32) {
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
            cafe_table(b, &format!("cafe-{l}-t{}{}", k + 1, ["a", "b"][m]), x, y);
        }
    }
    b.sofa(format!("cafe-{l}-sofa"), [58.9, 34.5, 61.1, 35.4]);
    b.plant(format!("cafe-{l}-plant"), 69.3, 34.9, 0.35);
}

/// The seminar room: two rows of long tables, chairs behind them.
fn seminar_room(b: &mut FloorBuilder, l: i32) {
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
}
