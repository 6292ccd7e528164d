//! Reading a map file: TOML → [`BuildingFile`] → checked [`Building`]. Every problem is
//! collected (not just the first) and reported with the file, the floor and the item.
//!
//! Two stages: the *structure* (numbers finite, names unique, references resolve, templates
//! complete) and, when the structure is sound, the *geometry*, which needs the planner's
//! free-space grid: every location's stop pose must keep the robot's clearance from walls
//! and furniture, and every location must be reachable from the first dock (through
//! elevators, across floors).
//!
//! One file per stage and per part of the file: [`problem`] (what is reported), `checker`
//! (the collector), `structure` (floors, elevators, door rooms, docks), `floor` (walls,
//! doors, locations), `furniture` (templates and explicit parts), `navigation` (the
//! hand-made graph) and `geometry` (clearance and reachability).

mod checker;
mod floor;
mod furniture;
mod geometry;
mod navigation;
pub mod problem;
mod structure;
#[cfg(test)]
mod tests;

use std::collections::HashMap;
use std::path::Path;

use crate::file::BuildingFile;
use crate::model::Building;
use crate::plan::PlannerConfig;
use checker::Checker;
use problem::count_errors;

pub use furniture::template;
pub use problem::{MapError, Problem, Severity};

/// A loaded building with what the checks found (warnings only; errors fail the load).
#[derive(Debug, Clone)]
pub struct Loaded {
    pub building: Building,
    pub warnings: Vec<Problem>,
}

/// Loads and checks the map file at `path` with the default robot ([`PlannerConfig::default`]).
pub fn load(path: impl AsRef<Path>) -> Result<Building, MapError> {
    load_with(path, &PlannerConfig::default()).map(|l| l.building)
}

/// Loads and checks the map file at `path` for the robot described by `config`.
pub fn load_with(path: impl AsRef<Path>, config: &PlannerConfig) -> Result<Loaded, MapError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| MapError::Io {
        file: file.clone(),
        source,
    })?;
    parse(&text, &file, config)
}

impl Building {
    /// Parses and checks a map held in a string; `source` names it in problems.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Building, MapError> {
        parse(text, source, &PlannerConfig::default()).map(|l| l.building)
    }
}

/// Parses and checks map text; `source` names it in problems.
pub fn parse(text: &str, source: &str, config: &PlannerConfig) -> Result<Loaded, MapError> {
    let raw: BuildingFile = toml::from_str(text).map_err(|e| MapError::Syntax {
        file: source.to_string(),
        message: e.to_string().trim_end().to_string(),
    })?;
    check(&raw, source, config, Some(text))
}

/// Checks a parsed file and builds the [`Building`].
pub fn from_file(
    raw: &BuildingFile,
    source: &str,
    config: &PlannerConfig,
) -> Result<Loaded, MapError> {
    check(raw, source, config, None)
}

/// [`from_file`], with the file's text when there is one, so problems can name lines.
fn check(
    raw: &BuildingFile,
    source: &str,
    config: &PlannerConfig,
    text: Option<&str>,
) -> Result<Loaded, MapError> {
    let line_starts = text.map_or_else(Vec::new, |t| {
        std::iter::once(0)
            .chain(t.match_indices('\n').map(|(i, _)| i + 1))
            .collect()
    });
    let mut c = Checker {
        file: source.to_string(),
        problems: Vec::new(),
        line_starts,
        node_items: HashMap::new(),
        edge_items: Vec::new(),
    };
    let building = c.structure(raw);
    if count_errors(&c.problems) == 0 {
        c.geometry(&building, config);
    }
    if count_errors(&c.problems) > 0 {
        return Err(MapError::Invalid {
            file: source.to_string(),
            problems: c.problems,
        });
    }
    Ok(Loaded {
        building,
        warnings: c.problems,
    })
}
