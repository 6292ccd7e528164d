//! What a run leaves in its folder: the report's figures and `report.json`.

use std::path::Path;

use crate::record::Recorder;
use crate::report::Report;

/// Writes the report's pictures and `report.json` into `out`.
pub fn write_outputs(
    report: &mut Report,
    building: &umr_map::Building,
    out: &Path,
) -> anyhow::Result<()> {
    let mut rec = Recorder::default();
    for (robot, t) in &report.trajectory_data {
        rec.trajectories.insert(robot.clone(), t.clone());
    }
    for (floor, svg) in crate::figures::trajectories(building, &rec) {
        let p = out.join(format!("trajectories-floor-{floor}.svg"));
        std::fs::write(&p, svg)?;
        report.figures.push(p.display().to_string());
    }
    let nominal = umr_map::PlannerConfig::default().speed_m_s;
    match crate::figures::legs(&report.legs, nominal) {
        Ok(svg) => {
            let p = out.join("legs.svg");
            std::fs::write(&p, svg)?;
            report.figures.push(p.display().to_string());
        }
        Err(e) => eprintln!("scenario: cannot draw the legs figure: {e}"),
    }
    std::fs::write(out.join("report.json"), serde_json::to_vec_pretty(&report)?)?;
    Ok(())
}
