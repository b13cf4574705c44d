//! Robot profiles: `assets/robots/<name>.toml`, one robot description each (URDF and
//! package path, commanded chain and TCP, the tool's subtree and its F/T frame,
//! cameras, harvesting axes, tool regions, initial posture), read into
//! [`RobotConfig`]. The bundled profiles and vinebench's URDF are embedded in the
//! binary ([`vinebench_sim::bundled`]): a bundled profile is read from memory, as
//! `bundled:robots/<name>.toml`, wherever the binary runs.
//!
//! A scenario's `robot` key names a profile — `robot = "tiago_dual"` (a bundled
//! profile) or `robot = "path/to/profile.toml"` (relative to the scenario) — or is a
//! table that names one with `profile` (default `vinebench_dual_arm`) and overrides
//! any of its keys (`[robot.tool_regions] blade_center_m = …`). Tables merge key by
//! key; any other value replaces the profile's. Relative paths are relative to the
//! file that gives them; a `package://` URDF is found on the package path
//! (`package_path`, then `ROS_PACKAGE_PATH`, then `VINEBENCH_EXAMPLE_ROBOT_DATA`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use toml::{Table, Value};
use vinebench_sim::bundled;
use vinebench_sim::world::robot::RobotConfig;
use vinebench_sim::world::urdf_prep::{package_search_path, resolve_package_uri};

use crate::error::BenchError;

/// The profile a scenario gets when it names none.
pub const DEFAULT_PROFILE: &str = "vinebench_dual_arm";

/// The bundled profiles' names, sorted.
pub fn bundled_profiles() -> Vec<String> {
    bundled::profile_names()
        .into_iter()
        .map(String::from)
        .collect()
}

/// A scenario's `robot` key: a profile by name or path, or a table naming one
/// (`profile`) and overriding some of its keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RobotChoice {
    /// A bundled profile's name, or a path to a profile file.
    Profile(String),
    /// `profile = …` (optional) and keys of the profile to override.
    Overridden(Table),
}

impl Default for RobotChoice {
    fn default() -> Self {
        Self::Profile(DEFAULT_PROFILE.into())
    }
}

/// What `vinebench defaults` documents under `[robot]` (schema only): the profile and
/// every key a scenario may override.
#[derive(schemars::JsonSchema)]
#[allow(dead_code)]
pub struct RobotKeys {
    /// The robot profile: a bundled name (`assets/robots/<name>.toml`, embedded in the
    /// binary: vinebench_dual_arm, tiago_dual) or a path to a profile file, relative to
    /// the scenario (default vinebench_dual_arm). The other keys override the profile's.
    profile: String,
    #[serde(flatten)]
    robot: RobotConfig,
}

impl RobotChoice {
    /// The profile's name or path, and the keys overridden.
    fn parts(&self) -> (&str, Table) {
        match self {
            Self::Profile(name) => (name, Table::new()),
            Self::Overridden(table) => {
                let name = table
                    .get("profile")
                    .and_then(Value::as_str)
                    .unwrap_or(DEFAULT_PROFILE);
                let mut keys = table.clone();
                keys.remove("profile");
                (name, keys)
            }
        }
    }

    /// The robot description: the profile with the overrides applied, paths resolved.
    /// `scenario` names the scenario file (errors, relative paths).
    pub fn resolve(&self, scenario: &Path) -> Result<RobotConfig, BenchError> {
        if let Self::Overridden(table) = self {
            if let Some(v) = table.get("profile").filter(|v| !v.is_str()) {
                return Err(BenchError::scenario(
                    scenario,
                    format!("key `robot.profile`: {v} must be a profile name or path (a string)"),
                ));
            }
        }
        let scenario_dir = scenario.parent().unwrap_or(Path::new("."));
        let (name, mut overrides) = self.parts();
        let profile_path = locate(name, scenario_dir)
            .map_err(|e| BenchError::scenario(scenario, format!("key `robot`: {e}")))?;
        let mut profile = read_profile(&profile_path)?;
        anchor_paths(
            &mut profile,
            profile_path.parent().unwrap_or(Path::new(".")),
        );
        anchor_paths(&mut overrides, scenario_dir);
        merge(&mut profile, overrides);
        let mut robot = RobotConfig::deserialize(Value::Table(profile))
            .map_err(|e| BenchError::scenario(scenario, format!("key `robot`: {e}")))?;
        robot.urdf = find_urdf(&robot)
            .map_err(|e| BenchError::scenario(scenario, format!("key `robot.urdf`: {e}")))?;
        Ok(robot)
    }
}

/// The profile file a name or path means (a bundled profile's virtual path for a
/// name).
fn locate(name: &str, scenario_dir: &Path) -> Result<PathBuf, String> {
    let is_path = name.contains('/') || name.ends_with(".toml");
    let path = if is_path {
        bundled::join(scenario_dir, Path::new(name))
    } else {
        bundled::profile_path(name)
    };
    if bundled::is_file(&path) {
        Ok(path)
    } else if is_path {
        Err(format!("robot profile file {} not found", path.display()))
    } else {
        Err(format!(
            "no robot profile `{name}` (bundled: {}; or give a path to a profile file)",
            bundled_profiles().join(", ")
        ))
    }
}

/// A profile file as a table; it must also be a complete, valid profile on its own, so
/// that its own mistakes are reported with its name and line.
fn read_profile(path: &Path) -> Result<Table, BenchError> {
    let text = bundled::read_to_string(path)
        .map_err(|e| BenchError::scenario(path, format!("cannot read robot profile: {e}")))?;
    let table: Table = toml::from_str(&text).map_err(|e| BenchError::scenario(path, e))?;
    toml::from_str::<RobotConfig>(&text).map_err(|e| BenchError::scenario(path, e))?;
    Ok(table)
}

/// Makes the relative paths of a profile table (the URDF unless a `package://` URI, the
/// package folders) relative to `dir` (inside the bundle for a bundled profile).
fn anchor_paths(table: &mut Table, dir: &Path) {
    let anchor = |v: &mut Value| {
        if let Value::String(s) = v {
            if !s.starts_with("package://") && Path::new(s.as_str()).is_relative() {
                *s = bundled::join(dir, Path::new(s.as_str()))
                    .to_string_lossy()
                    .into_owned();
            }
        }
    };
    if let Some(urdf) = table.get_mut("urdf") {
        anchor(urdf);
    }
    if let Some(Value::Array(folders)) = table.get_mut("package_path") {
        folders.iter_mut().for_each(anchor);
    }
}

/// Merges `over` into `base`: tables key by key, anything else replaced.
fn merge(base: &mut Table, over: Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// The URDF's file: a `package://` URI resolved on the package path, else the path.
fn find_urdf(robot: &RobotConfig) -> Result<PathBuf, String> {
    let text = robot.urdf.to_string_lossy();
    if !text.starts_with("package://") {
        return Ok(robot.urdf.clone());
    }
    let search = package_search_path(&robot.package_path);
    resolve_package_uri(&text, &search).ok_or_else(|| {
        format!(
            "`{text}` not found on the package path {search:?} (set robot.package_path, \
             ROS_PACKAGE_PATH, or VINEBENCH_EXAMPLE_ROBOT_DATA to example-robot-data's \
             share/example-robot-data)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn tables_merge_key_by_key_and_values_replace() {
        let mut base = parse("a = 1\n[t]\nx = 1\ny = [1, 2]\n");
        merge(&mut base, parse("b = 2\n[t]\ny = [3]\n"));
        assert_eq!(base, parse("a = 1\nb = 2\n[t]\nx = 1\ny = [3]\n"));
    }

    #[test]
    fn relative_paths_are_anchored_and_package_uris_kept() {
        let mut t = parse("urdf = \"r.urdf\"\npackage_path = [\"p\", \"/abs\"]\n");
        anchor_paths(&mut t, Path::new("/d"));
        assert_eq!(
            t,
            parse("urdf = \"/d/r.urdf\"\npackage_path = [\"/d/p\", \"/abs\"]\n")
        );
        let mut t = parse("urdf = \"package://x/r.urdf\"\n");
        anchor_paths(&mut t, Path::new("/d"));
        assert_eq!(t["urdf"].as_str(), Some("package://x/r.urdf"));
    }

    /// The profile file and `RobotConfig::default()` describe one robot; the profile
    /// adds the starting posture the scenarios use.
    #[test]
    fn the_bundled_default_profile_is_the_built_in_robot() {
        let robot = RobotChoice::default()
            .resolve(Path::new("/nowhere/s.toml"))
            .unwrap();
        let builtin = RobotConfig::default();
        assert_eq!(robot.urdf, builtin.urdf);
        assert_eq!(
            robot.urdf,
            Path::new("bundled:robot/vinebench_dual_arm.urdf")
        );
        assert_eq!(robot.initial_positions["head_tilt_joint"], 0.4);
        assert_eq!(
            RobotConfig {
                urdf: builtin.urdf.clone(),
                description: builtin.description.clone(),
                initial_positions: builtin.initial_positions.clone(),
                ..robot
            },
            builtin
        );
    }

    /// A profile without `[head]` (a robot whose head does not move, or one written
    /// before the head moved) has no head chain: it does not inherit ours.
    #[test]
    fn a_profile_without_a_head_table_has_no_head_chain() {
        let dir = std::env::temp_dir().join(format!("vinebench-nohead-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ours = bundled::read_to_string(&bundled::profile_path("vinebench_dual_arm")).unwrap();
        let start = ours.find("[head]").unwrap();
        let end = ours[start..].find("\n\n").map_or(ours.len(), |i| start + i);
        // A profile on disk may name the bundled URDF.
        let text =
            format!("{}{}", &ours[..start], &ours[end..]).replace("../robot/", "bundled:robot/");
        assert!(!text.contains("[head]"));
        std::fs::write(dir.join("headless.toml"), text).unwrap();
        let robot = RobotChoice::Profile("headless.toml".into())
            .resolve(&dir.join("s.toml"))
            .unwrap();
        assert!(robot.head.joints.is_empty(), "{:?}", robot.head);
        assert!(robot.head_model().is_none());
        let frozen = RobotChoice::Overridden(parse("[head]\njoints = []\n"))
            .resolve(Path::new("/nowhere/s.toml"))
            .unwrap();
        assert!(frozen.head.joints.is_empty() && frozen.head_model().is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_unknown_profile_names_the_bundled_ones() {
        let e = RobotChoice::Profile("nope".into())
            .resolve(Path::new("/s/scenario.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/s/scenario.toml") && e.contains("`nope`") && e.contains("tiago_dual"),
            "{e}"
        );
    }

    #[test]
    fn an_override_with_an_unknown_key_names_the_key() {
        let choice = RobotChoice::Overridden(parse("[tool_regions]\ngrasp_width = 1.0\n"));
        let e = choice
            .resolve(Path::new("/s/scenario.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/s/scenario.toml") && e.contains("grasp_width"),
            "{e}"
        );
    }
}
