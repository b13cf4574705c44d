//! The bundled robots, embedded in the binary: the robot profiles of `assets/robots/`
//! and vinebench's own URDF, so that a copied or installed binary finds them wherever
//! it runs, with or without the clone it was built from.
//!
//! A bundled file has a virtual path, `bundled:<path under assets/>`
//! (`bundled:robots/tiago_dual.toml`, `bundled:robot/vinebench_dual_arm.urdf`). Paths
//! relative to a bundled file stay inside the bundle (the profile's
//! `urdf = "../robot/vinebench_dual_arm.urdf"`), and [`read_to_string`] reads a
//! bundled file from memory and any other path from disk, so every loader takes
//! either. Error messages print the virtual path: it says the file is bundled, and
//! which.
//!
//! vinebench's URDF is made of primitives (boxes and cylinders): it has no meshes to
//! bundle. A URDF in the bundle that named a mesh would fail to load with an error
//! naming the mesh (the test below keeps that from happening unnoticed).

use std::borrow::Cow;
use std::path::{Component, Path, PathBuf};

/// The prefix of a bundled file's virtual path.
pub const PREFIX: &str = "bundled:";

/// vinebench's own URDF, the default robot's (relative to the bundle's root).
pub const DEFAULT_URDF: &str = "robot/vinebench_dual_arm.urdf";

/// The folder of the bundled robot profiles (relative to the bundle's root).
const PROFILES: &str = "robots";

/// Every bundled file: its path under `assets/` and its text.
const FILES: &[(&str, &str)] = &[
    (
        "robots/tiago_dual.toml",
        include_str!("../../assets/robots/tiago_dual.toml"),
    ),
    (
        "robots/vinebench_dual_arm.toml",
        include_str!("../../assets/robots/vinebench_dual_arm.toml"),
    ),
    (
        "robot/vinebench_dual_arm.urdf",
        include_str!("../../assets/robot/vinebench_dual_arm.urdf"),
    ),
];

/// The virtual path of the bundled file `name` (a path under `assets/`).
pub fn path(name: &str) -> PathBuf {
    PathBuf::from(format!("{PREFIX}{name}"))
}

/// Whether `path` is a virtual path into the bundle (whether or not the file exists).
pub fn is_bundled(path: &Path) -> bool {
    path.to_str().is_some_and(|p| p.starts_with(PREFIX))
}

/// A bundled path's place in the bundle, `..` and `.` resolved; `None` for a path
/// outside the bundle (or one that climbs out of it).
fn inner(path: &Path) -> Option<String> {
    let rest = path.to_str()?.strip_prefix(PREFIX)?;
    let mut parts: Vec<&str> = Vec::new();
    for component in Path::new(rest).components() {
        match component {
            Component::Normal(part) => parts.push(part.to_str()?),
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::CurDir => {}
            Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    Some(parts.join("/"))
}

/// The text of the bundled file at `path`, if `path` names one.
pub fn file(path: &Path) -> Option<&'static str> {
    let name = inner(path)?;
    FILES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

/// `relative` anchored at `dir`, as a file found in `dir` would name it: inside the
/// bundle when `dir` is a bundled folder (normalised, so errors print
/// `bundled:robot/x.urdf`, not `bundled:robots/../robot/x.urdf`), the bundled path
/// itself when `relative` is one, else `dir.join(relative)`.
pub fn join(dir: &Path, relative: &Path) -> PathBuf {
    if is_bundled(relative) {
        return relative.to_path_buf();
    }
    let joined = dir.join(relative);
    if !is_bundled(dir) {
        return joined;
    }
    match inner(&joined) {
        Some(name) => path(&name),
        None => joined,
    }
}

/// Whether `path` is a file: a bundled one, or one on disk.
pub fn is_file(path: &Path) -> bool {
    if is_bundled(path) {
        file(path).is_some()
    } else {
        path.is_file()
    }
}

/// Reads a file: a bundled one from memory, any other from disk.
pub fn read_to_string(path: &Path) -> std::io::Result<Cow<'static, str>> {
    if is_bundled(path) {
        return file(path).map(Cow::Borrowed).ok_or_else(|| {
            let known: Vec<&str> = FILES.iter().map(|(n, _)| *n).collect();
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("no such bundled file (bundled: {})", known.join(", ")),
            )
        });
    }
    std::fs::read_to_string(path).map(Cow::Owned)
}

/// The bundled robot profiles' names, sorted.
pub fn profile_names() -> Vec<&'static str> {
    let mut names: Vec<&str> = FILES
        .iter()
        .filter_map(|(name, _)| {
            name.strip_prefix(PROFILES)?
                .strip_prefix('/')?
                .strip_suffix(".toml")
        })
        .collect();
    names.sort_unstable();
    names
}

/// The virtual path of the bundled profile `name` (whether or not there is one).
pub fn profile_path(name: &str) -> PathBuf {
    path(&format!("{PROFILES}/{name}.toml"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_stay_in_the_bundle_and_are_normalised() {
        let urdf = join(
            Path::new("bundled:robots"),
            Path::new("../robot/vinebench_dual_arm.urdf"),
        );
        assert_eq!(urdf, path(DEFAULT_URDF));
        assert!(file(&urdf).is_some_and(|t| t.contains("<robot")));
        assert!(file(Path::new(
            "bundled:robots/./../robot/vinebench_dual_arm.urdf"
        ))
        .is_some());
        // Climbing out of the bundle finds nothing (and never the disk).
        assert_eq!(
            file(Path::new("bundled:../assets/robot/vinebench_dual_arm.urdf")),
            None
        );
        assert_eq!(
            join(Path::new("/d"), Path::new("r.urdf")),
            Path::new("/d/r.urdf")
        );
        assert_eq!(
            join(Path::new("/d"), &path(DEFAULT_URDF)),
            path(DEFAULT_URDF),
            "a bundled path is already anchored"
        );
    }

    #[test]
    fn an_unknown_bundled_file_is_not_found_and_lists_the_bundle() {
        let e = read_to_string(Path::new("bundled:robots/nope.toml")).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        assert!(e.to_string().contains("robots/tiago_dual.toml"), "{e}");
        assert!(!is_file(Path::new("bundled:robots/nope.toml")));
        assert!(is_file(&profile_path("tiago_dual")));
    }

    #[test]
    fn the_bundled_profiles_are_the_asset_folder() {
        assert_eq!(profile_names(), ["tiago_dual", "vinebench_dual_arm"]);
        // Every profile in assets/robots is bundled (a new one must be added above).
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robots");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| {
                let p = e.ok()?.path();
                (p.extension()? == "toml").then(|| p.file_stem()?.to_str().map(String::from))?
            })
            .collect();
        on_disk.sort();
        assert_eq!(on_disk, profile_names());
        for (name, text) in FILES {
            let disk = std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("../assets")
                    .join(name),
            )
            .unwrap();
            assert_eq!(&disk, text, "{name} is bundled as it is on disk");
        }
    }

    /// A mesh in a bundled URDF would have to be bundled and written to a file for
    /// rapier3d-urdf: there is none.
    #[test]
    fn bundled_urdfs_have_no_meshes() {
        for (name, text) in FILES.iter().filter(|(n, _)| n.ends_with(".urdf")) {
            let robot = urdf_rs::read_from_string(text).unwrap();
            for link in &robot.links {
                let geometries = link.visual.iter().map(|v| &v.geometry);
                let geometries = geometries.chain(link.collision.iter().map(|c| &c.geometry));
                for g in geometries {
                    assert!(
                        !matches!(g, urdf_rs::Geometry::Mesh { .. }),
                        "{name}: link `{}` has a mesh: bundle it (and give rapier3d-urdf a file)",
                        link.name
                    );
                }
            }
        }
    }
}
