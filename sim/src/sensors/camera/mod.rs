//! Pinhole RGB-D cameras: visibility rays and rendered frames.
//!
//! Intrinsics follow from the field of view and resolution: f_x = (w/2) / tan(hfov/2),
//! f_y = (h/2) / tan(vfov/2), principal point at the image centre. Optical frame: z
//! forward, x right, y down. Depth is the z coordinate in that frame (as an RGB-D
//! sensor reports it), 0 where nothing lies within range. Segmentation stores the
//! hit collider's class (low byte) and instance (high byte). A shaded render also keeps
//! each pixel's |cos| between the ray and the surface normal, from which
//! [`colour_image`] paints a colour image: class colours with Lambert shading from a
//! light at the camera (what the recording shows beside depth and segmentation).

pub mod raster;
mod ray_hits;

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::*;

use crate::adapter::to_vec;
use crate::spec::CameraSpec;
pub use crate::world::CameraView;
use crate::world::{Class, Truth};
pub use raster::Snapshot;

/// A pinhole camera model.
#[derive(Debug, Clone, PartialEq)]
pub struct PinholeCamera {
    /// Its description.
    pub spec: CameraSpec,
    /// Focal lengths and principal point, px.
    pub fx: f64,
    /// See `fx`.
    pub fy: f64,
    /// See `fx`.
    pub cx: f64,
    /// See `fx`.
    pub cy: f64,
    /// Every pixel's unit ray in the optical frame and its depth per unit of ray
    /// (1 / ‖d_c‖), row-major: a frame only rotates them.
    unit_rays: Vec<(Vector, Real)>,
}

/// One rendered depth + segmentation frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Depth along the optical axis, m, row-major; 0 where nothing is in range.
    pub depth_m: Vec<f32>,
    /// Class (low byte) and instance (high byte) of what each pixel sees; 0 = nothing.
    pub segmentation: Vec<u16>,
    /// |cos| of the angle between each pixel's ray and the surface it hit (0 where
    /// nothing); empty unless the frame was rendered shaded.
    pub shading: Vec<f32>,
}

/// The colour of a class in [`colour_image`], 8-bit RGB.
pub fn class_colour(class: Class) -> [u8; 3] {
    match class {
        Class::None => [205, 222, 238],
        Class::Robot => [178, 180, 186],
        Class::Tool => [88, 90, 100],
        Class::Leaf => [62, 142, 52],
        Class::Berries => [112, 42, 92],
        Class::Peduncle => [150, 120, 45],
        Class::Pergola => [128, 128, 128],
        Class::Container => [60, 92, 165],
        Class::Ground => [126, 104, 80],
        Class::Cane => [104, 72, 42],
        Class::Tendril => [160, 180, 70],
    }
}

/// A colour image of a shaded frame, 8-bit RGB row-major: each pixel its class colour
/// times (0.35 + 0.65 |cos|), a pale sky where nothing is in range. An unshaded frame
/// gets flat class colours.
pub fn colour_image(frame: &Frame) -> Vec<u8> {
    // Every class's colour once (a segmentation value's low byte is its class).
    let palette: [[u8; 3]; 256] = std::array::from_fn(|b| class_colour(Class::decode(b as u128).0));
    let mut rgb = vec![0u8; frame.segmentation.len() * 3];
    for (i, (&seg, pixel)) in frame
        .segmentation
        .iter()
        .zip(rgb.chunks_exact_mut(3))
        .enumerate()
    {
        let class_byte = (seg & 0xff) as usize;
        let colour = palette[class_byte];
        let light = match (class_byte, frame.shading.get(i)) {
            (0, _) | (_, None) => 1.0,
            (_, Some(&cos)) => 0.35 + 0.65 * cos,
        };
        for (out, c) in pixel.iter_mut().zip(colour) {
            *out = (f32::from(c) * light + 0.5).min(255.0) as u8;
        }
    }
    rgb
}

/// A rectangle of pixels: columns `col_min..col_max`, rows `row_min..row_max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub col_min: usize,
    /// First row.
    pub row_min: usize,
    /// One past the last column.
    pub col_max: usize,
    /// One past the last row.
    pub row_max: usize,
}

impl PixelRect {
    /// Number of pixels.
    pub fn area(&self) -> usize {
        self.col_max.saturating_sub(self.col_min) * self.row_max.saturating_sub(self.row_min)
    }
}

/// Why a point is not seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unseen {
    /// Outside the field of view.
    OutOfView,
    /// Nearer than the minimum or farther than the maximum range.
    OutOfRange,
    /// Something lies on the ray.
    Occluded,
}

impl PinholeCamera {
    /// The camera of `spec`.
    pub fn new(spec: &CameraSpec) -> Self {
        let (w, h) = (spec.width_px as f64, spec.height_px as f64);
        let mut camera = Self {
            spec: spec.clone(),
            fx: 0.5 * w / (0.5 * spec.hfov_deg.to_radians()).tan(),
            fy: 0.5 * h / (0.5 * spec.vfov_deg.to_radians()).tan(),
            cx: 0.5 * w,
            cy: 0.5 * h,
            unit_rays: Vec::new(),
        };
        camera.unit_rays = (0..spec.height_px)
            .flat_map(|row| (0..spec.width_px).map(move |col| (col, row)))
            .map(|(col, row)| {
                let d_c = camera.pixel_direction(col, row);
                let length = d_c.norm();
                (to_vec(&(d_c / length)), (1.0 / length) as Real)
            })
            .collect();
        camera
    }

    /// Pixel (`col`, `row`)'s unit ray in the optical frame and its depth per unit of
    /// ray.
    pub(crate) fn unit_ray(&self, col: usize, row: usize) -> (Vector, Real) {
        self.unit_rays[row * self.spec.width_px + col]
    }

    /// Pixel coordinates and depth of a point, if it is in the field of view and range.
    pub fn project(
        &self,
        x_wc: &Isometry3<f64>,
        p_w: &Vector3<f64>,
    ) -> Result<(f64, f64, f64), Unseen> {
        let p = x_wc.inverse_transform_point(&Point3::from(*p_w));
        if p.z <= 0.0 {
            return Err(Unseen::OutOfView);
        }
        let (u, v) = (self.cx + self.fx * p.x / p.z, self.cy + self.fy * p.y / p.z);
        if u < 0.0 || v < 0.0 || u > self.spec.width_px as f64 || v > self.spec.height_px as f64 {
            return Err(Unseen::OutOfView);
        }
        if p.z < self.spec.min_range_m || p.z > self.spec.max_range_m {
            return Err(Unseen::OutOfRange);
        }
        Ok((u, v, p.z))
    }

    /// Whether `p_w` is seen: in view, in range, and no collider (other than `target`)
    /// on the ray from the optical centre.
    pub fn sees(
        &self,
        truth: &Truth,
        view: &CameraView,
        p_w: &Vector3<f64>,
        target: ColliderHandle,
    ) -> Result<(), Unseen> {
        self.project(&view.x_wc, p_w)?;
        let origin = view.x_wc.translation.vector;
        let to = p_w - origin;
        let distance = to.norm();
        let ray = Ray::new(to_vec(&origin), to_vec(&(to / distance)));
        let filter = view.filter().exclude_collider(target);
        match truth
            .physics()
            .cast_ray(&ray, (distance - 1e-4).max(0.0) as Real, true, filter)
        {
            Some(_) => Err(Unseen::Occluded),
            None => Ok(()),
        }
    }

    /// Fraction of `points` seen (see [`Self::sees`]) and, if none is, why the most
    /// common failure happened.
    pub fn visibility(
        &self,
        truth: &Truth,
        view: &CameraView,
        points: &[Vector3<f64>],
        target: ColliderHandle,
    ) -> (f64, Option<Unseen>) {
        if points.is_empty() {
            return (0.0, Some(Unseen::OutOfView));
        }
        let mut seen = 0usize;
        let mut why = [0usize; 3];
        for p in points {
            match self.sees(truth, view, p, target) {
                Ok(()) => seen += 1,
                Err(Unseen::OutOfView) => why[0] += 1,
                Err(Unseen::OutOfRange) => why[1] += 1,
                Err(Unseen::Occluded) => why[2] += 1,
            }
        }
        let fraction = seen as f64 / points.len() as f64;
        let reason = (seen == 0).then(|| {
            let k = (0..3).max_by_key(|&k| why[k]).unwrap_or(0);
            [Unseen::OutOfView, Unseen::OutOfRange, Unseen::Occluded][k]
        });
        (fraction, reason)
    }

    /// The ray through the centre of pixel (`col`, `row`) in the optical frame, scaled
    /// to z = 1.
    pub fn pixel_direction(&self, col: usize, row: usize) -> Vector3<f64> {
        Vector3::new(
            (col as f64 + 0.5 - self.cx) / self.fx,
            (row as f64 + 0.5 - self.cy) / self.fy,
            1.0,
        )
    }

    /// Renders depth and segmentation: for every pixel, what the ray through its centre
    /// meets first (by primitives, see [`raster`]).
    pub fn render(&self, truth: &Truth, view: &CameraView) -> Frame {
        self.render_pixels(truth, view, &self.all_pixels(), false)
    }

    /// A full frame with shading (for [`colour_image`]); costs a little more per ray.
    pub fn render_shaded(&self, truth: &Truth, view: &CameraView) -> Frame {
        self.render_pixels(truth, view, &self.all_pixels(), true)
    }

    /// The reference renderer: one ray per pixel through the whole scene's query
    /// pipeline. [`Self::render`] must give the same frame (the camera tests compare
    /// them); this one is kept to check it and to measure it against.
    pub fn render_traced(&self, truth: &Truth, view: &CameraView, shaded: bool) -> Frame {
        self.trace_pixels(truth, view, &self.all_pixels(), shaded)
    }

    fn all_pixels(&self) -> PixelRect {
        PixelRect {
            col_min: 0,
            row_min: 0,
            col_max: self.spec.width_px,
            row_max: self.spec.height_px,
        }
    }

    /// The pixels around the projections of `points_w`, enlarged by `margin_px`, or
    /// `None` if no point projects in front of the camera.
    pub fn rect_around(
        &self,
        x_wc: &Isometry3<f64>,
        points_w: &[Vector3<f64>],
        margin_px: f64,
    ) -> Option<PixelRect> {
        let mut bounds: Option<(f64, f64, f64, f64)> = None;
        for p in points_w {
            let c = x_wc.inverse_transform_point(&Point3::from(*p));
            if c.z <= 1e-3 {
                continue;
            }
            let (u, v) = (self.cx + self.fx * c.x / c.z, self.cy + self.fy * c.y / c.z);
            bounds = Some(match bounds {
                None => (u, v, u, v),
                Some((a, b, cc, d)) => (a.min(u), b.min(v), cc.max(u), d.max(v)),
            });
        }
        let (u0, v0, u1, v1) = bounds?;
        let clamp = |x: f64, hi: usize| x.clamp(0.0, hi as f64) as usize;
        let rect = PixelRect {
            col_min: clamp((u0 - margin_px).floor(), self.spec.width_px),
            row_min: clamp((v0 - margin_px).floor(), self.spec.height_px),
            col_max: clamp((u1 + margin_px).ceil(), self.spec.width_px),
            row_max: clamp((v1 + margin_px).ceil(), self.spec.height_px),
        };
        (rect.col_max > rect.col_min && rect.row_max > rect.row_min).then_some(rect)
    }

    /// Renders only the pixels of `rect` (the rest of the frame stays empty): what a
    /// query needs, at a fraction of a full frame's cost.
    pub fn render_rect(&self, truth: &Truth, view: &CameraView, rect: &PixelRect) -> Frame {
        self.render_pixels(truth, view, rect, false)
    }

    fn render_pixels(
        &self,
        truth: &Truth,
        view: &CameraView,
        rect: &PixelRect,
        shaded: bool,
    ) -> Frame {
        raster::render(&self.snapshot(truth, view), self, rect, shaded)
    }

    /// What this camera sees from `view` now, to render later (on any thread).
    pub fn snapshot(&self, truth: &Truth, view: &CameraView) -> Snapshot {
        Snapshot::new(truth.physics(), view)
    }

    /// A full frame of a snapshot (shaded: see [`Self::render_shaded`]).
    pub fn render_snapshot(&self, snapshot: &Snapshot, shaded: bool) -> Frame {
        raster::render(snapshot, self, &self.all_pixels(), shaded)
    }

    fn trace_pixels(
        &self,
        truth: &Truth,
        view: &CameraView,
        rect: &PixelRect,
        shaded: bool,
    ) -> Frame {
        let world = truth.physics();
        let x_wc = &view.x_wc;
        let (w, h) = (self.spec.width_px, self.spec.height_px);
        let mut depth_m = vec![0.0f32; w * h];
        let mut segmentation = vec![0u16; w * h];
        let mut shading = if shaded {
            vec![0.0f32; w * h]
        } else {
            Vec::new()
        };
        let origin = to_vec(&x_wc.translation.vector);
        let max_toi = self.spec.max_range_m * 2.0;
        let query = world.query_pipeline_with_filter(view.filter());
        for row in rect.row_min..rect.row_max.min(h) {
            for col in rect.col_min..rect.col_max.min(w) {
                let d_c = self.pixel_direction(col, row);
                let d_w = x_wc.rotation * d_c;
                let length = d_w.norm();
                let ray = Ray::new(origin, to_vec(&(d_w / length)));
                let hit = if shaded {
                    query
                        .cast_ray_and_get_normal(&ray, max_toi as Real, true)
                        .map(|(handle, hit)| {
                            let cos = hit.normal.dot(ray.dir).abs() as f32;
                            (handle, hit.time_of_impact, cos)
                        })
                } else {
                    query
                        .cast_ray(&ray, max_toi as Real, true)
                        .map(|(handle, toi)| (handle, toi, 0.0))
                };
                if let Some((handle, toi, cos)) = hit {
                    // Along the optical axis the ray has gone toi / ‖d_c‖ (d_c has z = 1).
                    let z = toi as f64 / length;
                    if z >= self.spec.min_range_m && z <= self.spec.max_range_m {
                        let i = row * w + col;
                        depth_m[i] = z as f32;
                        let (class, instance) = Class::decode(world.colliders[handle].user_data);
                        segmentation[i] = class as u16 | ((instance.min(255) as u16) << 8);
                        if shaded {
                            shading[i] = cos.min(1.0);
                        }
                    }
                }
            }
        }
        Frame {
            width: w,
            height: h,
            depth_m,
            segmentation,
            shading,
        }
    }
}
