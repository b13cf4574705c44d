//! Depth pixels back into space, as an RGB-D sensor gives them: σ_z = k z² (the
//! stereo-depth error of a D435-like camera grows with the square of the distance).

use nalgebra::Vector3;

use crate::rng::Rng;
use crate::sensors::camera::{Frame, PinholeCamera};
use crate::world::Class;

/// The camera-frame points of the pixels whose class and instance `select` keeps, with
/// depth noise σ_z = `noise_m_per_m2` · z².
pub fn back_project(
    camera: &PinholeCamera,
    frame: &Frame,
    select: impl Fn(Class, u32) -> bool,
    noise_m_per_m2: f64,
    rng: &mut Rng,
) -> Vec<Vector3<f64>> {
    let mut points = Vec::new();
    for row in 0..frame.height {
        for col in 0..frame.width {
            let i = row * frame.width + col;
            let z = frame.depth_m[i] as f64;
            if z <= 0.0 {
                continue;
            }
            let (class, instance) = Class::decode(frame.segmentation[i] as u128);
            if select(class, instance) {
                points.push(pixel_point(camera, row, col, z, noise_m_per_m2, rng));
            }
        }
    }
    points
}

/// One pixel's point in the camera frame at a noisy depth.
pub fn pixel_point(
    camera: &PinholeCamera,
    row: usize,
    col: usize,
    z: f64,
    noise_m_per_m2: f64,
    rng: &mut Rng,
) -> Vector3<f64> {
    let z = z + noise_m_per_m2 * z * z * rng.normal();
    Vector3::new(
        (col as f64 + 0.5 - camera.cx) / camera.fx * z,
        (row as f64 + 0.5 - camera.cy) / camera.fy * z,
        z,
    )
}
