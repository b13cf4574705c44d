//! The sim crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong while building or running a simulated vineyard.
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
    /// A scene field is out of range; `field` is its path (e.g. `bunch[2].mass_kg`).
    #[error("scene field `{field}`: {problem}")]
    Scene {
        /// Path of the field.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// A scenario file could not be used; the message names the line and the key.
    #[error("scenario {path}: {message}")]
    Scenario {
        /// The file.
        path: PathBuf,
        /// What is wrong, where.
        message: String,
    },
    /// The recording could not be written.
    #[error("recording {path}: {message}")]
    Recording {
        /// The output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The controller crate refused something (a model, a sample).
    #[error(transparent)]
    Controller(#[from] vinebench_controller::ControllerError),
}
