//! Each floor's obstacles as the planner sees them: walls, furniture parts within the robot's
//! height and elevator shafts, each with the name problems and queries show for it, and the
//! floor's free-space grid built from them.

use crate::geometry::Shape;
use crate::grid::FloorGrid;
use crate::model::{Building, Floor};

/// An obstacle of a floor with the name problems and queries show for it.
#[derive(Debug, Clone)]
pub(crate) struct NamedObstacle {
    pub(crate) name: String,
    pub(crate) shape: Shape,
}

#[derive(Debug, Clone)]
pub(crate) struct FloorNav {
    pub(crate) level: i32,
    pub(crate) grid: FloorGrid,
    pub(crate) obstacles: Vec<NamedObstacle>,
}

/// The obstacles of floor `f` for a robot `robot_height_m` tall.
pub(crate) fn named_obstacles(b: &Building, f: &Floor, robot_height_m: f64) -> Vec<NamedObstacle> {
    let mut out: Vec<NamedObstacle> = f
        .walls
        .iter()
        .enumerate()
        .map(|(i, w)| NamedObstacle {
            name: format!("wall #{}", i + 1),
            shape: Shape::Segment { a: w.a, b: w.b },
        })
        .collect();
    for fu in &f.furniture {
        for p in &fu.parts {
            if p.band.overlaps(0.0, robot_height_m) {
                out.push(NamedObstacle {
                    name: format!("furniture {:?} ({})", fu.id, p.name),
                    shape: p.shape.clone(),
                });
            }
        }
    }
    for e in &b.elevators {
        if e.stops.iter().any(|s| s.floor == f.level) {
            out.push(NamedObstacle {
                name: format!("elevator {:?} shaft", e.name),
                shape: Shape::Rect(e.shaft),
            });
        }
    }
    out
}
