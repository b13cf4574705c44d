//! The wrist camera's cut-point estimate, computed from the rendered image.
//!
//! 1. Render depth and segmentation only around the bunch asked about (the peduncle's
//!    projection enlarged by `roi_margin_m` at its depth): what the query needs.
//! 2. Depth as a D435-like sensor gives it: σ_z = `depth_noise_m_per_m2` · z², and a
//!    pixel on a depth edge (a neighbour `edge_jump_m` nearer or farther, or empty)
//!    reads nothing with probability `edge_dropout`.
//! 3. A detector proposes stem-like pixel groups: the bunch's peduncle, canes, tendrils,
//!    other bunches' peduncles. Each gets a confidence: the peduncle `peduncle_score`
//!    times the fraction of it in sight; a confuser its class's score times how much of
//!    it is in sight (up to `confuser_full_px` pixels); plus Gaussian noise of
//!    `score_noise`. The best group above `confidence_threshold` is taken for the
//!    peduncle — it may be a cane or a tendril: the estimate is then plainly wrong.
//! 4. The chosen pixels are back-projected; a line through them gives the stem's upper
//!    and lower ends in sight, and the cut point lies `cut_fraction` of the way down.
//!    A partly hidden stem biases the estimate, as it does for a real detector.

use nalgebra::{Matrix3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use vinebench_controller::params::{Checker, ParamError};

use crate::rng::Rng;
use crate::sensors::camera::{CameraView, Frame, PinholeCamera};
use crate::world::{Class, Truth};

/// The image model of the wrist estimate (the scenario file's `[perception.wrist]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct WristImageModel {
    /// Depth noise σ_z = k z², k in 1/m (default 0.004: a D435 at 0.4 m, ≈ 0.6 mm).
    pub depth_noise_m_per_m2: f64,
    /// Probability that a pixel on a depth edge reads no depth (default 0.3).
    pub edge_dropout: f64,
    /// Depth step between neighbours that makes an edge, m (default 0.02).
    pub edge_jump_m: f64,
    /// Margin of the rendered region around the peduncle, m at its depth (default 0.06).
    pub roi_margin_m: f64,
    /// Confidence of a fully seen peduncle (default 0.9).
    pub peduncle_score: f64,
    /// Confidence of a tendril or another bunch's peduncle in full sight (default 0.65).
    pub tendril_score: f64,
    /// Confidence of a cane in full sight (default 0.2: thicker and straighter than a
    /// peduncle, rarely mistaken for one).
    pub cane_score: f64,
    /// Noise of every confidence (σ; default 0.08).
    pub score_noise: f64,
    /// A group is taken for the peduncle only above this confidence (default 0.5: a
    /// peduncle needs a bit more than half of it in sight).
    pub confidence_threshold: f64,
    /// Pixels at which a confuser looks as stem-like as it can (default 12).
    pub confuser_full_px: usize,
    /// Fewest pixels with depth a group needs to be considered (default 3).
    pub min_pixels: usize,
    /// Where the cut point lies between the stem's upper and lower ends in sight
    /// (default 0.35, the bunches' default `cut_fraction`).
    pub cut_fraction: f64,
}

impl Default for WristImageModel {
    fn default() -> Self {
        Self {
            depth_noise_m_per_m2: 0.004,
            edge_dropout: 0.3,
            edge_jump_m: 0.02,
            roi_margin_m: 0.06,
            peduncle_score: 0.9,
            tendril_score: 0.65,
            cane_score: 0.2,
            score_noise: 0.08,
            confidence_threshold: 0.5,
            confuser_full_px: 12,
            min_pixels: 3,
            cut_fraction: 0.35,
        }
    }
}

impl WristImageModel {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        for (key, v) in [
            ("depth_noise_m_per_m2", self.depth_noise_m_per_m2),
            ("edge_jump_m", self.edge_jump_m),
            ("score_noise", self.score_noise),
        ] {
            c.non_negative(key, v);
        }
        c.positive("roi_margin_m", self.roi_margin_m);
        for (key, v) in [
            ("edge_dropout", self.edge_dropout),
            ("peduncle_score", self.peduncle_score),
            ("tendril_score", self.tendril_score),
            ("cane_score", self.cane_score),
            ("confidence_threshold", self.confidence_threshold),
            ("cut_fraction", self.cut_fraction),
        ] {
            c.within(key, v, 0.0, 1.0);
        }
        c.at_least("confuser_full_px", self.confuser_full_px as u64, 1);
        c.at_least("min_pixels", self.min_pixels as u64, 1);
        c.finish()
    }
}

/// What the detector took for the peduncle (ground truth, for the record and tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StemSource {
    /// The peduncle of the bunch asked about.
    Peduncle,
    /// Another bunch's peduncle.
    OtherPeduncle,
    /// A cane.
    Cane,
    /// A tendril or thin stem.
    Tendril,
}

/// The detector's pick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StemEstimate {
    /// Estimated cut point, W, m.
    pub cut_point_w: Vector3<f64>,
    /// The detector's confidence.
    pub confidence: f64,
    /// Pixels with depth behind the estimate.
    pub pixels: usize,
    /// What it really was.
    pub source: StemSource,
}

/// One group of stem-like pixels.
struct Group {
    source: StemSource,
    class: Class,
    instance: u32,
    points_c: Vec<Vector3<f64>>,
}

/// The bunch a wrist query is about.
#[derive(Debug, Clone, Copy)]
pub struct StemQuery<'a> {
    /// Its index in the scene.
    pub bunch: usize,
    /// Points along its peduncle, W (where to render).
    pub peduncle_w: &'a [Vector3<f64>],
    /// Fraction of the peduncle in sight (the detector's confidence grows with it).
    pub visible: f64,
    /// Where the peduncle is known not to be (W): a group whose cut point lies within
    /// `excluded_radius_m` of one of these horizontally, at any height, is not taken
    /// (the robot grasped there and closed on nothing; stems hang).
    pub excluded_w: &'a [Vector3<f64>],
    /// See `excluded_w`, m.
    pub excluded_radius_m: f64,
}

/// Estimates the cut point of the bunch of `query` from the wrist image.
pub fn estimate(
    model: &WristImageModel,
    truth: &Truth,
    camera: &PinholeCamera,
    view: &CameraView,
    query: StemQuery,
    rng: &mut Rng,
) -> Option<StemEstimate> {
    let StemQuery {
        bunch,
        peduncle_w,
        visible,
        excluded_w,
        excluded_radius_m,
    } = query;
    let x_wc = &view.x_wc;
    let depth = peduncle_w
        .iter()
        .map(|p| x_wc.inverse_transform_point(&Point3::from(*p)).z)
        .fold(f64::INFINITY, f64::min)
        .max(camera.spec.min_range_m);
    let margin_px = camera.fx * model.roi_margin_m / depth;
    let rect = camera.rect_around(x_wc, peduncle_w, margin_px)?;
    let frame = camera.render_rect(truth, view, &rect);
    let groups = stem_groups(model, camera, &frame, bunch, rng);
    let candidates: Vec<(f64, Group)> = groups
        .into_iter()
        .filter(|g| g.points_c.len() >= model.min_pixels)
        .map(|g| {
            let prior = match g.source {
                StemSource::Peduncle => model.peduncle_score * visible,
                StemSource::Cane => {
                    model.cane_score
                        * (g.points_c.len() as f64 / model.confuser_full_px as f64).min(1.0)
                }
                StemSource::OtherPeduncle | StemSource::Tendril => {
                    model.tendril_score
                        * (g.points_c.len() as f64 / model.confuser_full_px as f64).min(1.0)
                }
            };
            let confidence = (prior + model.score_noise * rng.normal()).clamp(0.0, 1.0);
            (confidence, g)
        })
        .filter(|(confidence, _)| *confidence >= model.confidence_threshold)
        .collect();
    // A vertical cylinder around each missed point: stems hang, and seen from another
    // viewpoint the same stem's estimated cut point slides along it (another part of
    // it is in sight), so a ball around the missed point would let the same tendril be
    // taken again a few centimetres higher or lower.
    let excluded = |p_w: &Vector3<f64>| {
        excluded_w
            .iter()
            .any(|q| (q - p_w).xy().norm() <= excluded_radius_m)
    };
    let (confidence, group, cut_point_w) = candidates
        .into_iter()
        .filter_map(|(confidence, g)| {
            let cut_c = cut_point(&g.points_c, model.cut_fraction, x_wc)?;
            let cut_w = (x_wc * Point3::from(cut_c)).coords;
            (!excluded(&cut_w)).then_some((confidence, g, cut_w))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))?;
    Some(StemEstimate {
        cut_point_w,
        confidence,
        pixels: group.points_c.len(),
        source: group.source,
    })
}

/// The stem-like pixel groups of the frame, back-projected with sensor depth noise and
/// edge dropouts (camera frame).
fn stem_groups(
    model: &WristImageModel,
    camera: &PinholeCamera,
    frame: &Frame,
    bunch: usize,
    rng: &mut Rng,
) -> Vec<Group> {
    let (w, h) = (frame.width, frame.height);
    let mut groups: Vec<Group> = Vec::new();
    for row in 0..h {
        for col in 0..w {
            let i = row * w + col;
            let z = frame.depth_m[i] as f64;
            if z <= 0.0 {
                continue;
            }
            let (class, instance) = Class::decode(frame.segmentation[i] as u128);
            let source = match class {
                Class::Peduncle if instance == Class::instance_of(bunch) => StemSource::Peduncle,
                Class::Peduncle => StemSource::OtherPeduncle,
                Class::Cane => StemSource::Cane,
                Class::Tendril => StemSource::Tendril,
                _ => continue,
            };
            if on_edge(frame, row, col, model.edge_jump_m) && rng.uniform() < model.edge_dropout {
                continue;
            }
            let p = super::depth::pixel_point(camera, row, col, z, model.depth_noise_m_per_m2, rng);
            match groups
                .iter_mut()
                .find(|g| g.class == class && g.instance == instance)
            {
                Some(g) => g.points_c.push(p),
                None => groups.push(Group {
                    source,
                    class,
                    instance,
                    points_c: vec![p],
                }),
            }
        }
    }
    groups
}

/// Whether a neighbour of the pixel is empty or `jump_m` nearer or farther.
fn on_edge(frame: &Frame, row: usize, col: usize, jump_m: f64) -> bool {
    let z = frame.depth_m[row * frame.width + col] as f64;
    let neighbours = [
        (row.wrapping_sub(1), col),
        (row + 1, col),
        (row, col.wrapping_sub(1)),
        (row, col + 1),
    ];
    neighbours.iter().any(|&(r, c)| {
        if r >= frame.height || c >= frame.width {
            return true;
        }
        let n = frame.depth_m[r * frame.width + c] as f64;
        n <= 0.0 || (n - z).abs() > jump_m
    })
}

/// The cut point on the line through `points_c` (camera frame): between the stem's upper
/// and lower ends in sight, `fraction` of the way down ("up" is the world's +z).
fn cut_point(
    points_c: &[Vector3<f64>],
    fraction: f64,
    x_wc: &nalgebra::Isometry3<f64>,
) -> Option<Vector3<f64>> {
    let n = points_c.len() as f64;
    let mean = points_c.iter().fold(Vector3::zeros(), |a, p| a + p) / n;
    let scatter = points_c.iter().fold(Matrix3::zeros(), |a, p| {
        let d = p - mean;
        a + d * d.transpose()
    });
    let eigen = scatter.symmetric_eigen();
    let k = eigen.eigenvalues.imax();
    let mut axis = eigen.eigenvectors.column(k).into_owned();
    let up_c = x_wc.inverse_transform_vector(&Vector3::z());
    if axis.dot(&up_c) < 0.0 {
        axis = -axis;
    }
    let (low, high) = points_c
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let t = (p - mean).dot(&axis);
            (lo.min(t), hi.max(t))
        });
    if !(low.is_finite() && high.is_finite()) {
        return None;
    }
    Some(mean + axis * (high - fraction * (high - low)))
}
