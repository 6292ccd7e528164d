//! Furniture from the file: explicit parts (each a shape and a height band) or a template by
//! kind (table, chair with an optional backrest, sofa, cabinet, plant) expanded into parts of
//! the default sizes in [`template`].

use super::checker::{all_finite, pt, rect_of, Checker};
use crate::file::{FurnitureFile, PartFile, Side};
use crate::geometry::{Point, Rect, Shape};
use crate::model::{Furniture, FurnitureKind, FurniturePart, HeightBand};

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
    /// One piece of furniture, or None (with the problem reported) if it cannot be built.
    pub(super) fn furniture(
        &mut self,
        lv: Option<i32>,
        item: &str,
        f: &FurnitureFile,
    ) -> Option<Furniture> {
        let kind = f.kind.unwrap_or(FurnitureKind::Other);
        if let Some(parts) = &f.parts {
            return self.explicit_furniture(lv, item, f, kind, parts);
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
            FurnitureKind::Plant => self.plant(lv, item, f, height)?,
            FurnitureKind::Other => {
                self.err(
                    lv,
                    item,
                    "furniture of kind \"other\" (or without a kind) needs explicit `parts`",
                );
                return None;
            }
            _ => self.rect_template(lv, item, f, kind, height)?,
        };
        Some(Furniture {
            id: f.id.clone(),
            kind,
            parts,
        })
    }

    /// Furniture given by its `parts`, none of the template fields beside them.
    fn explicit_furniture(
        &mut self,
        lv: Option<i32>,
        item: &str,
        f: &FurnitureFile,
        kind: FurnitureKind,
        parts: &[PartFile],
    ) -> Option<Furniture> {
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
        (out.len() == parts.len()).then_some(Furniture {
            id: f.id.clone(),
            kind,
            parts: out,
        })
    }

    /// A plant: a pot of half the foliage's radius, the foliage above it.
    fn plant(
        &mut self,
        lv: Option<i32>,
        item: &str,
        f: &FurnitureFile,
        height: Option<f64>,
    ) -> Option<Vec<FurniturePart>> {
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
        Some(vec![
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
        ])
    }

    /// A template over a `rect`: table, chair, sofa or cabinet.
    fn rect_template(
        &mut self,
        lv: Option<i32>,
        item: &str,
        f: &FurnitureFile,
        kind: FurnitureKind,
        height: Option<f64>,
    ) -> Option<Vec<FurniturePart>> {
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
        Some(match kind {
            FurnitureKind::Table => {
                let h = height.unwrap_or(template::TABLE_HEIGHT_M);
                if h <= template::TABLE_TOP_M {
                    self.err(lv, item, "table is lower than its top's thickness");
                    return None;
                }
                table(&r, h)
            }
            FurnitureKind::Chair => {
                let seat_top = height.unwrap_or(template::SEAT_HEIGHT_M);
                let under = seat_top - template::SEAT_M;
                if under <= 0.0 {
                    self.err(lv, item, "chair seat is lower than its thickness");
                    return None;
                }
                chair(&r, under, seat_top, f.back)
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
        })
    }
}

/// A table's legs under its overhanging top, the top `h` high.
fn table(r: &Rect, h: f64) -> Vec<FurniturePart> {
    let under = h - template::TABLE_TOP_M;
    let mut p = legs(r, under, template::TABLE_OVERHANG_M);
    p.push(part("top", Shape::Rect(*r), under, h));
    p
}

/// A chair's legs and seat (band [under, seat_top]) and, with a side, its backrest there.
fn chair(r: &Rect, under: f64, seat_top: f64, back: Option<Side>) -> Vec<FurniturePart> {
    let mut p = legs(r, under, 0.0);
    p.push(part("seat", Shape::Rect(*r), under, seat_top));
    if let Some(side) = back {
        let t = template::BACK_M.min(r.width() / 2.0).min(r.height() / 2.0);
        let b = match side {
            Side::North => Rect::from_corners(Point::new(r.min.x, r.max.y - t), r.max),
            Side::South => Rect::from_corners(r.min, Point::new(r.max.x, r.min.y + t)),
            Side::East => Rect::from_corners(Point::new(r.max.x - t, r.min.y), r.max),
            Side::West => Rect::from_corners(r.min, Point::new(r.min.x + t, r.max.y)),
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
