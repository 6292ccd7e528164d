//! The building as the web shows it: its places (for the booking form's search and for
//! validating requests) and each floor's SVG map from `umr_map::svg::render_svg`, placed in the
//! pages' frame so robots can be drawn over it in map metres.
//!
//! The pages draw in a frame where a map point (x, y) sits at (x, flip_y − y) (see
//! [`FloorMap`]). The renderer draws in its own units, `scale` per metre from the building's
//! corner (see `umr_map::svg::SvgTransform`); nesting its drawing as an `<svg>` placed at the
//! frame's corner with the frame's size in metres makes the two agree exactly.

use umr_map::svg::{render_svg, RenderOptions, SvgTransform};
use umr_map::Building;

use crate::backend::{FloorMap, LocationInfo};

/// Every named place of the building.
pub fn locations(b: &Building) -> Vec<LocationInfo> {
    b.locations()
        .map(|l| LocationInfo {
            name: l.name.clone(),
            kind: l.kind.as_str().to_string(),
            floor: l.floor,
            x: l.pose.x,
            y: l.pose.y,
        })
        .collect()
}

/// Each floor's map, lowest first.
pub fn floor_maps(b: &Building) -> Vec<FloorMap> {
    let opts = RenderOptions::default();
    let t = SvgTransform::for_building(b, opts.scale);
    let (w, h) = (t.width / opts.scale, t.height / opts.scale);
    let bounds = [t.min_x - t.pad_m, t.max_y + t.pad_m - h, w, h];
    let mut floors: Vec<FloorMap> = b
        .floors
        .iter()
        .filter_map(|f| {
            let svg = render_svg(b, f.level, &opts)?;
            Some(FloorMap {
                level: f.level,
                name: f.name.clone(),
                bounds,
                svg_body: nest(&svg, bounds, t.width, t.height),
            })
        })
        .collect();
    floors.sort_by_key(|f| f.level);
    floors
}

/// The renderer's `<svg>` document re-rooted as a nested `<svg>` covering `bounds` (metres,
/// page frame), its own units spread over it by a view box of its full size.
fn nest(svg: &str, bounds: [f64; 4], width: f64, height: f64) -> String {
    let inner = svg
        .find("<svg")
        .and_then(|i| svg[i..].find('>').map(|j| i + j + 1))
        .map(|start| {
            let end = svg.rfind("</svg>").unwrap_or(svg.len());
            &svg[start..end.max(start)]
        })
        .unwrap_or("");
    format!(
        "<svg x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {width:.2} {height:.2}\" \
         preserveAspectRatio=\"none\">{inner}</svg>",
        bounds[0], bounds[1], bounds[2], bounds[3]
    )
}

/// A two-floor building for tests.
#[cfg(test)]
pub(crate) const TEST_MAP: &str = r#"
format = 1
name = "Two floors"

[[floors]]
level = 7
walls = [[0.0, 0.0, 30.0, 0.0], [30.0, 0.0, 30.0, 12.0], [30.0, 12.0, 0.0, 12.0], [0.0, 12.0, 0.0, 0.0]]
locations = [
  { name = "7705", kind = "office", x = 25.0, y = 9.0 },
  { name = "7005", kind = "office", x = 4.0, y = 3.0 },
  { name = "dock-1", kind = "dock", x = 2.0, y = 2.0 },
  { name = "lift-7", kind = "elevator_lobby", x = 15.0, y = 6.0 },
]

[[floors]]
level = 8
walls = [[0.0, 0.0, 30.0, 0.0], [30.0, 0.0, 30.0, 12.0], [30.0, 12.0, 0.0, 12.0], [0.0, 12.0, 0.0, 0.0]]
locations = [
  { name = "8001", kind = "office", x = 5.0, y = 5.0 },
  { name = "lift-8", kind = "elevator_lobby", x = 15.0, y = 6.0 },
]

[[elevators]]
name = "A"
shaft = [14.0, 8.0, 16.0, 10.0]
wait_s = 30.0
ride_s_per_floor = 8.0
stops = [{ floor = 7, lobby = "lift-7" }, { floor = 8, lobby = "lift-8" }]
"#;

#[cfg(test)]
mod tests {
    use super::*;
    use umr_map::Point;

    fn building() -> Building {
        Building::from_toml_str(TEST_MAP, "test map").unwrap()
    }

    #[test]
    fn places_of_every_floor() {
        let l = locations(&building());
        let names: Vec<_> = l.iter().map(|l| (l.name.as_str(), l.floor)).collect();
        assert_eq!(
            names,
            [
                ("7705", 7),
                ("7005", 7),
                ("dock-1", 7),
                ("lift-7", 7),
                ("8001", 8),
                ("lift-8", 8)
            ]
        );
        assert_eq!((l[0].x, l[0].y), (25.0, 9.0));
        assert_eq!(l[0].kind, "office");
    }

    #[test]
    fn the_renderers_drawing_lines_up_with_the_page_frame() {
        let b = building();
        let floors = floor_maps(&b);
        assert_eq!(floors.len(), 2);
        let f = &floors[0];
        assert_eq!(f.level, 7);
        assert!(f.svg_body.starts_with("<svg x=") && f.svg_body.ends_with("</svg>"));
        assert!(f.svg_body.contains("class=\"wall"), "{}", f.svg_body);
        // Where the renderer puts a map point, nested at the frame's corner, must be where the
        // page puts it: (x, flip_y - y).
        let opts = RenderOptions::default();
        let t = SvgTransform::for_building(&b, opts.scale);
        for p in [
            Point::new(25.0, 9.0),
            Point::new(0.0, 0.0),
            Point::new(30.0, 12.0),
        ] {
            let (sx, sy) = t.to_svg(p);
            let drawn = (f.bounds[0] + sx / opts.scale, f.bounds[1] + sy / opts.scale);
            let page = (p.x, f.flip_y() - p.y);
            assert!(
                (drawn.0 - page.0).abs() < 1e-9 && (drawn.1 - page.1).abs() < 1e-9,
                "{p:?}: {drawn:?} vs {page:?}"
            );
        }
    }

    #[test]
    fn nesting_keeps_the_inner_drawing() {
        let s = nest(
            "<svg a=\"1\"><g>x</g></svg>",
            [1.0, 2.0, 3.0, 4.0],
            30.0,
            40.0,
        );
        assert_eq!(
            s,
            "<svg x=\"1\" y=\"2\" width=\"3\" height=\"4\" viewBox=\"0 0 30.00 40.00\" preserveAspectRatio=\"none\"><g>x</g></svg>"
        );
        assert!(nest("garbage", [0.0; 4], 1.0, 1.0).contains("></svg>"));
    }
}
