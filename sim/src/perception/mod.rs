//! The perception model (paper sec. III-B, [17]): the head camera gives a rough bunch
//! position, the wrist camera the peduncle cut point — only when it can really see the
//! peduncle.
//!
//! * Head: from the rendered head image around each bunch: a bunch is detected when at
//!   least `head_min_pixels` of its berry pixels are seen; the estimate is their
//!   back-projected centroid (on the visible surface) plus the detector's localisation
//!   noise of σ = `head_noise_m_per_m` × distance.
//! * Wrist: from the rendered depth and segmentation around the bunch ([`wrist`]): a
//!   detector picks the most confident stem-like pixel group — the peduncle, or a cane
//!   or tendril taken for it — and the cut point follows from its back-projected,
//!   noisy pixels. The peduncle's confidence grows with the fraction of
//!   `peduncle_samples` points along its free part that rays reach. Nothing confident
//!   enough: the query fails with the reason.
//!
//! The noise comes from two seeded streams, the head's and the wrist's: same seed and
//! same queries, same answers, and head views do not shift the wrist camera's noise.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub mod depth;
pub mod wrist;

use crate::rng::Rng;
use crate::rng::Stream;
use crate::sensors::camera::{PinholeCamera, Unseen};
use crate::world::Truth;
use wrist::{StemSource, WristImageModel};

/// Parameters of the perception model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionSpec {
    /// Points sampled along the peduncle (default 16).
    pub peduncle_samples: usize,
    /// Berry pixels the head camera must see to detect a bunch (default 8).
    pub head_min_pixels: usize,
    /// Head detector's localisation noise per metre of distance, m/m (default 0.015;
    /// the back-projected centroid adds its own surface bias).
    pub head_noise_m_per_m: f64,
    /// The wrist estimate from the image: depth noise, detector confidences.
    pub wrist: WristImageModel,
}

impl Default for PerceptionSpec {
    fn default() -> Self {
        Self {
            peduncle_samples: 16,
            head_min_pixels: 8,
            head_noise_m_per_m: 0.015,
            wrist: WristImageModel::default(),
        }
    }
}

impl PerceptionSpec {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), vinebench_controller::params::ParamError> {
        let mut c = vinebench_controller::params::Checker::new();
        c.at_least("peduncle_samples", self.peduncle_samples as u64, 1);
        c.at_least("head_min_pixels", self.head_min_pixels as u64, 1);
        c.non_negative("head_noise_m_per_m", self.head_noise_m_per_m);
        c.nested("wrist", self.wrist.validate());
        c.finish()
    }
}

/// A head-camera detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BunchDetection {
    /// Which bunch (index in the scene).
    pub bunch: usize,
    /// Rough position of its cluster centre, W, m.
    pub position_w: Vector3<f64>,
    /// Berry pixels behind the detection.
    pub pixels: usize,
}

/// The answer of a wrist-camera query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WristEstimate {
    /// The cut point was estimated.
    Found {
        /// Estimated cut point, W, m.
        cut_point_w: Vector3<f64>,
        /// Fraction of the peduncle seen.
        visibility: f64,
        /// Camera-to-peduncle distance, m.
        distance_m: f64,
        /// The detector's confidence.
        confidence: f64,
        /// What the detector took for the peduncle (ground truth).
        source: StemSource,
    },
    /// Not enough of the peduncle was seen.
    Failed {
        /// Fraction seen.
        visibility: f64,
        /// Dominant reason when nothing was seen; `Occluded` when partly seen.
        reason: Unseen,
    },
}

/// The perception module with its noise stream.
#[derive(Debug, Clone)]
pub struct Perception {
    spec: PerceptionSpec,
    /// The wrist camera's noise.
    rng: Rng,
    /// The head camera's noise.
    head_rng: Rng,
}

impl Perception {
    /// A perception model seeded by `seed`.
    pub fn new(spec: PerceptionSpec, seed: u64) -> Self {
        Self {
            spec,
            rng: Rng::new(seed, Stream::Perception),
            head_rng: Rng::new(seed, Stream::HeadPerception),
        }
    }

    /// Points along the free part of bunch `i`'s peduncle, W: from the cane down to one
    /// berry diameter above its lower end, where the berries close in around it.
    pub fn peduncle_points(&self, truth: &Truth, i: usize) -> Vec<Vector3<f64>> {
        let Some(b) = truth.bunch(i) else {
            return Vec::new();
        };
        let (top, bottom) = b.peduncle_w();
        let b = b.spec();
        let free = (1.0 - 2.0 * b.berry_radius_m / b.peduncle_length_m).clamp(0.2, 1.0);
        let n = self.spec.peduncle_samples.max(1);
        (0..n)
            .map(|k| top.lerp(&bottom, free * (k as f64 + 0.5) / n as f64))
            .collect()
    }

    /// Fraction of bunch `i`'s peduncle seen by `camera` at its current pose.
    pub fn peduncle_visibility(
        &self,
        truth: &Truth,
        camera: &PinholeCamera,
        i: usize,
    ) -> (f64, Option<Unseen>) {
        let (Some(view), Some(bunch)) = (truth.camera_view(&camera.spec.frame), truth.sim_bunch(i))
        else {
            return (0.0, Some(Unseen::OutOfView));
        };
        let points = self.peduncle_points(truth, i);
        camera.visibility(truth, &view, &points, bunch.peduncle)
    }

    /// Every bunch the head camera detects, with rough positions: from the rendered
    /// head image around each bunch, its berry pixels back-projected with the depth
    /// sensor's noise; their centroid (on the berries' visible surface, so a little
    /// nearer than the cluster's centre) plus the detector's localisation noise.
    pub fn head_query(&mut self, truth: &Truth, camera: &PinholeCamera) -> Vec<BunchDetection> {
        let Some(view) = truth.camera_view(&camera.spec.frame) else {
            return Vec::new();
        };
        let x_wc = view.x_wc;
        let mut found = Vec::new();
        for (i, b) in truth.bunches().enumerate() {
            let points = b.berry_centres_w();
            let radius = b.spec().berry_radius_m;
            let Some(depth) = points
                .iter()
                .map(|p| x_wc.inverse_transform_point(&nalgebra::Point3::from(*p)).z)
                .reduce(f64::min)
                .filter(|z| *z > 0.0)
            else {
                continue;
            };
            let margin_px = camera.fx * 2.0 * radius / depth;
            let Some(rect) = camera.rect_around(&x_wc, &points, margin_px) else {
                continue;
            };
            let frame = camera.render_rect(truth, &view, &rect);
            let surface = depth::back_project(
                camera,
                &frame,
                |class, instance| {
                    class == crate::world::Class::Berries
                        && instance == crate::world::Class::instance_of(i)
                },
                self.spec.wrist.depth_noise_m_per_m2,
                &mut self.head_rng,
            );
            if surface.len() < self.spec.head_min_pixels {
                continue;
            }
            let centroid_c =
                surface.iter().fold(Vector3::zeros(), |a, p| a + p) / surface.len() as f64;
            let centroid = (x_wc * nalgebra::Point3::from(centroid_c)).coords;
            let sigma = self.spec.head_noise_m_per_m * centroid_c.norm();
            found.push(BunchDetection {
                bunch: i,
                position_w: centroid + self.head_rng.normal3(sigma),
                pixels: surface.len(),
            });
        }
        found
    }

    /// A wrist-camera attempt at bunch `i`'s cut point, from the image.
    pub fn wrist_query(
        &mut self,
        truth: &Truth,
        camera: &PinholeCamera,
        i: usize,
    ) -> WristEstimate {
        self.wrist_query_excluding(truth, camera, i, &[], 0.0)
    }

    /// A wrist query that does not take a stem whose cut point lies within `radius_m`
    /// of one of `excluded_w` (W) horizontally, at any height, for the peduncle.
    pub fn wrist_query_excluding(
        &mut self,
        truth: &Truth,
        camera: &PinholeCamera,
        i: usize,
        excluded_w: &[Vector3<f64>],
        radius_m: f64,
    ) -> WristEstimate {
        let (visibility, reason) = self.peduncle_visibility(truth, camera, i);
        let failed = WristEstimate::Failed {
            visibility,
            reason: reason.unwrap_or(Unseen::Occluded),
        };
        let Some(view) = truth.camera_view(&camera.spec.frame) else {
            return failed;
        };
        let points = self.peduncle_points(truth, i);
        let model = self.spec.wrist;
        let Some(e) = wrist::estimate(
            &model,
            truth,
            camera,
            &view,
            wrist::StemQuery {
                bunch: i,
                peduncle_w: &points,
                visible: visibility,
                excluded_w,
                excluded_radius_m: radius_m,
            },
            &mut self.rng,
        ) else {
            return failed;
        };
        WristEstimate::Found {
            cut_point_w: e.cut_point_w,
            visibility,
            distance_m: (e.cut_point_w - view.x_wc.translation.vector).norm(),
            confidence: e.confidence,
            source: e.source,
        }
    }
}
