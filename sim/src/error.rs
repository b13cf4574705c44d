//! The plant's one error type.

use std::path::PathBuf;

use vinebench_controller::params::ParamError;

/// Everything that can go wrong while building or running the simulated vineyard.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A URDF (or one of its meshes) could not be used.
    #[error("URDF {path}: {problem}")]
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// What is wrong, naming the link, joint or mesh.
        problem: String,
    },
    /// A parameter is out of range, or the scene it describes cannot be built (a bunch
    /// inside the robot); the key is its path (`bunch[2].mass_kg`).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The controller crate refused something (a model, a sample).
    #[error(transparent)]
    Controller(#[from] vinebench_controller::ControllerError),
}
