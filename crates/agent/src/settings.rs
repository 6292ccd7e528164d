//! An agent's settings: the system config's `[agents.NAME]` table (less the launcher's own
//! `restart` and `disabled`), read into the agent's settings type and checked — one parser for
//! every agent, so that each refuses unknown fields and names the table in its errors alike.
//!
//! Some fields come from the robot's own section of the config (its id, its home), not the
//! agent's table: they are passed as `given` and refused when the table sets them too.

use serde::de::DeserializeOwned;

/// A settings type an agent reads from its table.
pub trait Settings: DeserializeOwned {
    /// Checks the values read (ranges, ids); the error names the field.
    fn check(&self) -> Result<(), String>;
}

/// Why an agent's settings table was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("[agents.{agent}]: {detail}")]
pub struct SettingsError {
    pub agent: String,
    pub detail: String,
}

/// Reads `table` as agent `agent`'s settings, with the `given` fields added, and checks them.
pub fn parse<T: Settings>(
    agent: &str,
    table: &toml::Table,
    given: &[(&str, &str)],
) -> Result<T, SettingsError> {
    let error = |detail: String| SettingsError {
        agent: agent.to_string(),
        detail,
    };
    let mut table = table.clone();
    for (field, value) in given {
        if table.contains_key(*field) {
            return Err(error(format!(
                "`{field}` comes from the robot's own section, not the agent's settings"
            )));
        }
        table.insert((*field).into(), toml::Value::String((*value).into()));
    }
    let settings = T::deserialize(toml::Value::Table(table))
        .map_err(|e: toml::de::Error| error(e.message().trim_end().to_string()))?;
    settings.check().map_err(error)?;
    Ok(settings)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Demo {
        robot: String,
        #[serde(default)]
        speed: f64,
    }

    impl Settings for Demo {
        fn check(&self) -> Result<(), String> {
            if self.speed < 0.0 {
                return Err(format!("speed must be at least 0, not {}", self.speed));
            }
            Ok(())
        }
    }

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn reads_checks_and_adds_the_given_fields() {
        let d: Demo = parse("demo", &table("speed = 1.5"), &[("robot", "cobot1")]).unwrap();
        assert_eq!((d.robot.as_str(), d.speed), ("cobot1", 1.5));
    }

    #[test]
    fn every_refusal_names_the_table() {
        let given = [("robot", "cobot1")];
        for (text, says) in [
            ("speed = -1.0", "speed must be at least 0"),
            ("speeed = 1.0", "unknown field `speeed`"),
            (
                "robot = \"x\"",
                "`robot` comes from the robot's own section",
            ),
        ] {
            let e = parse::<Demo>("demo", &table(text), &given).unwrap_err();
            let shown = e.to_string();
            assert!(shown.starts_with("[agents.demo]: "), "{shown}");
            assert!(shown.contains(says), "{text}: {shown}");
        }
    }
}
