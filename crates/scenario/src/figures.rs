//! The report's pictures, as SVG: every robot's trajectory on the floor map (the paper's
//! Figure 6) and the time of each navigation leg against its distance (Figure 7).

use std::collections::BTreeMap;

use plotters::prelude::*;
use umr_map::Building;
use umr_msgs::kbase::NavLeg;

use crate::record::Recorder;

/// One SVG per floor the robots drove on: (floor, svg).
pub fn trajectories(building: &Building, record: &Recorder) -> Vec<(i32, String)> {
    let mut per_floor: BTreeMap<i32, Vec<Vec<umr_map::Point>>> = BTreeMap::new();
    for t in record.trajectories.values() {
        for (floor, seg) in &t.segments {
            if seg.len() >= 2 {
                per_floor.entry(*floor).or_default().push(
                    seg.iter()
                        .map(|p| umr_map::Point::new(p[0], p[1]))
                        .collect(),
                );
            }
        }
    }
    per_floor
        .into_iter()
        .filter_map(|(floor, route)| {
            let opts = umr_map::svg::RenderOptions {
                route,
                labels: true,
                ..Default::default()
            };
            umr_map::svg::render_svg(building, floor, &opts).map(|svg| (floor, svg))
        })
        .collect()
}

/// Leg duration (s) against distance (m), arrived legs as dots and the others as crosses, with
/// the nominal-speed line for reference.
pub fn legs(legs: &[NavLeg], nominal_speed_mps: f64) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let max_d = legs.iter().map(|l| l.distance_m).fold(10.0_f64, f64::max) * 1.05;
        let max_t = legs
            .iter()
            .map(|l| l.duration_s)
            .fold(max_d / nominal_speed_mps, f64::max)
            * 1.05;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("Navigation legs ({}): time against distance", legs.len()),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..max_d, 0.0..max_t)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("distance (m)")
            .y_desc("time (s)")
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.0), (max_d, max_d / nominal_speed_mps)],
                BLUE.mix(0.5),
            ))
            .map_err(|e| e.to_string())?
            .label(format!("nominal {nominal_speed_mps} m/s"));
        chart
            .draw_series(
                legs.iter()
                    .filter(|l| l.arrived)
                    .map(|l| Circle::new((l.distance_m, l.duration_s), 3, BLACK.filled())),
            )
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                legs.iter()
                    .filter(|l| !l.arrived)
                    .map(|l| Cross::new((l.distance_m, l.duration_s), 4, RED)),
            )
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use umr_msgs::SimTime;

    #[test]
    fn legs_plot_has_a_point_per_leg() {
        let legs: Vec<NavLeg> = (1..=5)
            .map(|i| NavLeg {
                robot: "cobot1".into(),
                booking_id: Some(i),
                stamp: SimTime(0),
                distance_m: 10.0 * i as f64,
                duration_s: 20.0 * i as f64,
                arrived: i != 5,
            })
            .collect();
        let svg = legs_svg_ok(&legs);
        assert!(svg.starts_with("<svg"), "{}", &svg[..40]);
        assert_eq!(svg.matches("<circle").count(), 4, "{svg}");
        assert!(svg.contains("distance (m)"));
    }

    fn legs_svg_ok(l: &[NavLeg]) -> String {
        legs(l, 0.6).unwrap()
    }

    #[test]
    fn trajectories_are_drawn_on_their_floor() {
        let b = umr_map::load(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/office.toml"),
        )
        .unwrap();
        let mut r = Recorder::default();
        let loc = b.locations().find(|l| l.name == "7705").unwrap().pose;
        for i in 0..20 {
            r.ground_truth(
                "cobot1",
                &umr_msgs::Odometry {
                    stamp: SimTime(0),
                    floor: 7,
                    pose: umr_msgs::Pose {
                        x: loc.x + i as f64 * 0.3,
                        y: loc.y,
                        theta: 0.0,
                    },
                    velocity: Default::default(),
                },
            );
        }
        let figs = trajectories(&b, &r);
        assert_eq!(figs.len(), 1);
        assert_eq!(figs[0].0, 7);
        assert!(figs[0].1.contains("class=\"route\""), "a route is drawn");
    }
}
