//! Loading a profile exactly as a scenario naming it would: a scenario whose only key
//! is `robot = PROFILE`, read and validated by [`Scenario::parse`] (the profile's
//! overrides, paths and package path resolved, the supervisor's harvest orientation
//! derived from the profile's axes), then the URDF with the profile's added frames.

use std::path::{Path, PathBuf};

use vinebench_controller::model::parse_urdf_with_frames;
use vinebench_sim::bundled;

use crate::error::BenchError;
use crate::scenario::Scenario;

/// A profile as a scenario sees it, and its URDF.
pub struct Loaded {
    /// The scenario `robot = PROFILE` with every other key at its default.
    pub scenario: Scenario,
    /// The URDF with the profile's `[[frames]]` added.
    pub urdf: urdf_rs::Robot,
}

/// The scenario path the profile is resolved against: a file in the working folder,
/// so that a relative profile path means what it means on the command line.
pub fn anchor() -> PathBuf {
    std::env::current_dir()
        .unwrap_or_else(|_| PathBuf::from("."))
        .join("vinebench-robot")
}

/// The scenario text that names `profile` and nothing else.
pub fn scenario_text(profile: &str) -> String {
    let name = toml::Value::String(format!("vinebench robot {profile}"));
    let robot = toml::Value::String(profile.to_string());
    format!("robot = {robot}\n\n[scenario]\nname = {name}\n")
}

/// Reads `profile` (a bundled name or a path) as a scenario would.
pub fn load(profile: &str) -> Result<Loaded, BenchError> {
    let anchor = anchor();
    let scenario = Scenario::parse(&scenario_text(profile), &anchor)?;
    let robot = &scenario.scene.robot;
    let text = bundled::read_to_string(&robot.urdf)
        .map_err(|e| BenchError::scenario(&robot.urdf, format!("cannot read the URDF: {e}")))?;
    let urdf = parse_urdf_with_frames(&text, &robot.urdf, &robot.frames)
        .map_err(|e| BenchError::scenario(profile_path(profile, &anchor), e))?;
    Ok(Loaded { scenario, urdf })
}

/// Where the profile file is, for messages (a bundled profile's virtual path).
pub fn profile_path(profile: &str, anchor: &Path) -> PathBuf {
    if profile.contains('/') || profile.ends_with(".toml") {
        bundled::join(
            anchor.parent().unwrap_or(Path::new(".")),
            Path::new(profile),
        )
    } else {
        bundled::profile_path(profile)
    }
}

/// A load error without the stand-in scenario's name (the errors of the profile file
/// itself name it).
pub fn without_anchor(e: &BenchError) -> String {
    e.to_string()
        .replace(&format!("{}: key `robot`: ", anchor().display()), "")
        .replace(&format!("{}: ", anchor().display()), "")
}
