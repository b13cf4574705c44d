//! Rendering by primitives: each shape the camera may see is intersected only with the
//! pixels its projected bounding box covers, and a depth test keeps the nearest hit.
//!
//! This makes the same frame as one ray per pixel through the whole scene (the
//! reference, [`super::PinholeCamera::render_traced`]): every pixel still gets
//! the exact ray–shape intersection, but a ray meets only the few shapes whose screen
//! box holds its pixel instead of walking the scene's tree, and a compound (a bunch's
//! forty berries) is split into its parts, each with its own small box.

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::*;

use super::ray_hits;
use super::{CameraView, Frame, PinholeCamera, PixelRect};
use crate::adapter::{from_vec, to_vec};
use crate::world::Class;

/// Nearest hit of every pixel so far.
struct DepthBuffer {
    /// Ray parameter of the nearest hit (world units along the unit ray), ∞ if none.
    toi: Vec<Real>,
    /// Index of the target it hit ([`NO_HIT`]: nothing yet).
    hit: Vec<u32>,
}

/// [`DepthBuffer::hit`] of a pixel that has hit nothing.
const NO_HIT: u32 = u32::MAX;

/// The rays of one frame's pixels, and how to project into it.
struct PixelRays<'a> {
    camera: &'a PinholeCamera,
    x_wc: Isometry3<f64>,
    origin: Vector,
    rect: PixelRect,
    /// Unit ray direction per pixel of `rect`, row-major within it.
    dirs: Vec<Vector>,
    /// Depth along the optical axis per unit of ray, per pixel (1 / ‖d_c‖).
    axial: Vec<Real>,
}

impl<'a> PixelRays<'a> {
    fn new(camera: &'a PinholeCamera, x_wc: &Isometry3<f64>, rect: &PixelRect) -> Self {
        let (w, h) = (camera.spec.width_px, camera.spec.height_px);
        let rect = PixelRect {
            col_min: rect.col_min.min(w),
            row_min: rect.row_min.min(h),
            col_max: rect.col_max.min(w),
            row_max: rect.row_max.min(h),
        };
        let n = rect.area();
        let (mut dirs, mut axial) = (Vec::with_capacity(n), Vec::with_capacity(n));
        // The camera's own unit rays, turned into W (in f32, what the ray casts take).
        let to_world = Matrix::from_quat(crate::adapter::to_rot(&x_wc.rotation));
        for row in rect.row_min..rect.row_max {
            for col in rect.col_min..rect.col_max {
                let (d_c, depth_per_ray) = camera.unit_ray(col, row);
                dirs.push(to_world * d_c);
                axial.push(depth_per_ray);
            }
        }
        Self {
            camera,
            x_wc: *x_wc,
            origin: to_vec(&x_wc.translation.vector),
            rect,
            dirs,
            axial,
        }
    }

    fn rect_width(&self) -> usize {
        self.rect.col_max - self.rect.col_min
    }

    /// The pixels of `rect` whose centres may see something inside `aabb` within the
    /// camera's depth range: the projection of the part of the box between the near
    /// plane and the far one (z = `max_range_m`: nothing beyond it is seen, and it
    /// can only hide what lies farther still), one pixel wider each side.
    fn covered(&self, aabb: &Aabb) -> Option<PixelRect> {
        const NEAR_M: f64 = 1e-4;
        let far_m = self.camera.spec.max_range_m;
        let corners: Vec<Vector3<f64>> = aabb
            .vertices()
            .iter()
            .map(|v| {
                self.x_wc
                    .inverse_transform_point(&Point3::from(from_vec(*v)))
                    .coords
            })
            .collect();
        let mut bounds: Option<(f64, f64, f64, f64)> = None;
        let mut add = |p: &Vector3<f64>| {
            let c = self.camera;
            let (u, v) = (c.cx + c.fx * p.x / p.z, c.cy + c.fy * p.y / p.z);
            bounds = Some(match bounds {
                None => (u, v, u, v),
                Some((a, b, cc, d)) => (a.min(u), b.min(v), cc.max(u), d.max(v)),
            });
        };
        // The box ∩ slab is the convex hull of the corners inside the slab and of
        // the points where the box's edges cross its two planes.
        for p in corners.iter().filter(|p| p.z >= NEAR_M && p.z <= far_m) {
            add(p);
        }
        for (a, b) in BOX_EDGES {
            let (p, q) = (&corners[a], &corners[b]);
            for plane in [NEAR_M, far_m] {
                if (p.z - plane) * (q.z - plane) < 0.0 {
                    let s = (plane - p.z) / (q.z - p.z);
                    add(&(p + (q - p) * s));
                }
            }
        }
        let (u0, v0, u1, v1) = bounds?;
        // Pixel k's centre is at k + 0.5.
        let first = |x: f64, lo: usize| ((x - 1.5).ceil().max(lo as f64)) as usize;
        let last = |x: f64, hi: usize| ((x + 0.5).floor() + 1.0).clamp(0.0, hi as f64) as usize;
        let r = &self.rect;
        let covered = PixelRect {
            col_min: first(u0, r.col_min).min(r.col_max),
            row_min: first(v0, r.row_min).min(r.row_max),
            col_max: last(u1, r.col_max),
            row_max: last(v1, r.row_max),
        };
        (covered.col_max > covered.col_min && covered.row_max > covered.row_min).then_some(covered)
    }
}

/// The twelve edges of an AABB, by the vertex order of `Aabb::vertices`.
const BOX_EDGES: [(usize, usize); 12] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 0),
    (4, 5),
    (5, 6),
    (6, 7),
    (7, 4),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// What a camera can see at one instant: every shape its rays do not skip, placed in
/// W, with the segmentation value a pixel that sees it gets. Taking one costs a few
/// microseconds (shapes are shared, not copied); rendering it needs no world, so a
/// recording can render on another thread.
#[derive(Clone)]
pub struct Snapshot {
    /// The camera's optical frame in W.
    pub x_wc: Isometry3<f64>,
    shapes: Vec<(SharedShape, Pose, u16)>,
}

impl Snapshot {
    /// The shapes of `world` that `view`'s rays see.
    pub(crate) fn new(world: &PhysicsWorld, view: &CameraView) -> Self {
        let filter = view.filter();
        let shapes = world
            .colliders
            .iter()
            .filter(|(handle, collider)| filter.test(&world.bodies, *handle, collider))
            .map(|(_, collider)| {
                let (class, instance) = Class::decode(collider.user_data);
                let segmentation = class as u16 | ((instance.min(255) as u16) << 8);
                (
                    collider.shared_shape().clone(),
                    *collider.position(),
                    segmentation,
                )
            })
            .collect();
        Self {
            x_wc: view.x_wc,
            shapes,
        }
    }
}

/// Renders the pixels of `rect` of `snapshot` (the rest of the frame stays empty).
pub(crate) fn render(
    snapshot: &Snapshot,
    camera: &PinholeCamera,
    rect: &PixelRect,
    shaded: bool,
) -> Frame {
    let rays = PixelRays::new(camera, &snapshot.x_wc, rect);
    let n = rays.dirs.len();
    let mut buffer = DepthBuffer {
        toi: vec![Real::INFINITY; n],
        hit: vec![NO_HIT; n],
    };
    let max_toi = (camera.spec.max_range_m * 2.0) as Real;
    let mut targets = Vec::new();
    for (shape, pose, segmentation) in &snapshot.shapes {
        collect(shape.as_ref(), pose, *segmentation, &rays, &mut targets);
    }
    // Near to far: a pixel already hit nearer than a shape's box skips that shape.
    targets.sort_by(|a, b| a.min_toi.total_cmp(&b.min_toi));
    for (index, target) in targets.iter().enumerate() {
        let target = Indexed {
            target,
            index: index as u32,
        };
        splat_box(
            &target,
            &target.target.aabb,
            target.target.covered,
            0,
            &rays,
            max_toi,
            &mut buffer,
        );
    }
    let shading = shaded.then(|| shading(&targets, &rays, &buffer));
    resolve(camera, &rays, &buffer, &targets, shading)
}

/// A target and its place in the sorted list (what a pixel's hit records).
struct Indexed<'t, 'a> {
    target: &'t Target<'a>,
    index: u32,
}

/// |cos| between each hit pixel's ray and the surface normal there: one normal per
/// pixel, of its nearest hit only.
fn shading(targets: &[Target], rays: &PixelRays, buffer: &DepthBuffer) -> Vec<f32> {
    buffer
        .hit
        .iter()
        .zip(&buffer.toi)
        .zip(&rays.dirs)
        .map(|((&hit, &toi), &dir)| {
            let Some(target) = targets.get(hit as usize) else {
                return 0.0;
            };
            let ray = Ray::new(target.origin_local, target.to_local * dir);
            target
                .cast_with_normal(&ray, toi * 1.001 + 1e-6)
                .map_or(0.0, |(_, normal)| normal.dot(ray.dir).abs().min(1.0))
        })
        .collect()
}

/// One primitive to draw, in the frame of the rays.
struct Target<'a> {
    shape: &'a dyn Shape,
    /// The shape, when it is a cylinder or a box (cast in closed form, not by Parry).
    closed_form: ClosedForm,
    /// The segmentation value of its pixels (never 0: a shape's class is not None).
    segmentation: u16,
    aabb: Aabb,
    covered: PixelRect,
    /// No ray can meet the shape before this (distance from the camera to its box).
    min_toi: Real,
    /// The camera's optical centre in the shape's frame.
    origin_local: Vector,
    /// World → shape-frame rotation, for the rays' directions.
    to_local: Matrix,
}

/// A shape whose ray hits [`ray_hits`] computes.
enum ClosedForm {
    Cylinder(Cylinder),
    Cuboid(Cuboid),
    /// A capsule, its target's frame turned to the capsule's canonical one.
    Capsule(ray_hits::CanonicalCapsule),
    /// Any other shape: Parry casts the ray.
    None,
}

impl ClosedForm {
    /// The closed form of `shape`, and the pose in the shape's frame of the frame its
    /// rays must be cast in (identity but for capsules).
    fn of(shape: &dyn Shape) -> (Self, Option<Pose>) {
        if let Some(c) = crate::world::cylinder::as_cylinder(shape) {
            (Self::Cylinder(*c), None)
        } else if let Some(c) = shape.as_cuboid() {
            (Self::Cuboid(*c), None)
        } else if let Some((c, frame)) = shape.as_capsule().and_then(ray_hits::CanonicalCapsule::of)
        {
            (Self::Capsule(c), Some(frame))
        } else {
            (Self::None, None)
        }
    }
}

impl Target<'_> {
    /// The ray parameter of the first hit of `ray` (in the shape's frame) within
    /// `max_toi`.
    fn cast(&self, ray: &Ray, max_toi: Real) -> Option<Real> {
        match &self.closed_form {
            ClosedForm::None => self.shape.cast_local_ray(ray, max_toi, true),
            ClosedForm::Capsule(c) => ray_hits::capsule_hit(c, ray, max_toi).map(|(toi, _)| toi),
            ClosedForm::Cuboid(c) => ray_hits::cuboid_toi(c, ray, max_toi),
            ClosedForm::Cylinder(c) => ray_hits::cylinder(c, ray, max_toi).map(|(toi, _)| toi),
        }
    }

    /// The first hit and the normal there.
    fn cast_with_normal(&self, ray: &Ray, max_toi: Real) -> Option<(Real, Vector)> {
        match &self.closed_form {
            ClosedForm::Cylinder(c) => ray_hits::cylinder(c, ray, max_toi),
            ClosedForm::Cuboid(c) => ray_hits::cuboid(c, ray, max_toi),
            ClosedForm::Capsule(c) => ray_hits::capsule_hit(c, ray, max_toi)
                .map(|(toi, part)| (toi, ray_hits::capsule_normal(ray, toi, part))),
            ClosedForm::None => self
                .shape
                .cast_local_ray_and_get_normal(ray, max_toi, true)
                .map(|hit| (hit.time_of_impact, hit.normal)),
        }
    }
}

/// The primitives of `shape` at `pose` the camera may see (a compound's parts each on
/// their own, with their own small boxes).
fn collect<'a>(
    shape: &'a dyn Shape,
    pose: &Pose,
    segmentation: u16,
    rays: &PixelRays,
    targets: &mut Vec<Target<'a>>,
) {
    let aabb = shape.compute_aabb(pose);
    let Some(covered) = rays.covered(&aabb) else {
        return;
    };
    if let Some(compound) = shape.as_compound() {
        for (part_pose, part) in compound.shapes() {
            collect(
                part.as_ref(),
                &(*pose * *part_pose),
                segmentation,
                rays,
                targets,
            );
        }
        return;
    }
    let nearest = rays.origin.clamp(aabb.mins, aabb.maxs);
    let (closed_form, frame) = ClosedForm::of(shape);
    let pose = frame.map_or(*pose, |frame| *pose * frame);
    targets.push(Target {
        shape,
        closed_form,
        segmentation,
        aabb,
        covered,
        min_toi: (nearest - rays.origin).length(),
        origin_local: pose.inverse_transform_point(rays.origin),
        to_local: Matrix::from_quat(pose.rotation.inverse()),
    });
}

/// Boxes whose screen rectangle is smaller than this are drawn as they are, px.
const SPLIT_MIN_PX: usize = 192;
/// How often a box may be halved (a long wire seen end-on, the ground).
const MAX_SPLIT_DEPTH: u32 = 8;

/// Draws `target` over the pixels `covered` of the part of it inside `aabb`; a box
/// whose halves cover clearly fewer pixels than it (a long thin shape seen slanting:
/// its rectangle is mostly empty) is halved along its longest side first.
fn splat_box(
    target: &Indexed,
    aabb: &Aabb,
    covered: PixelRect,
    depth: u32,
    rays: &PixelRays,
    max_toi: Real,
    buffer: &mut DepthBuffer,
) {
    if covered.area() > SPLIT_MIN_PX && depth < MAX_SPLIT_DEPTH {
        let (a, b) = halves(aabb);
        let (ca, cb) = (rays.covered(&a), rays.covered(&b));
        let area = |c: &Option<PixelRect>| c.map_or(0, |c| c.area());
        if 5 * (area(&ca) + area(&cb)) < 4 * covered.area() {
            for (half, c) in [(a, ca), (b, cb)] {
                if let Some(c) = c {
                    splat_box(target, &half, c, depth + 1, rays, max_toi, buffer);
                }
            }
            return;
        }
    }
    fill(target, covered, rays, max_toi, buffer);
}

/// The two halves of `aabb` across its longest side.
fn halves(aabb: &Aabb) -> (Aabb, Aabb) {
    let extents = aabb.maxs - aabb.mins;
    let axis = if extents.x >= extents.y && extents.x >= extents.z {
        0
    } else if extents.y >= extents.z {
        1
    } else {
        2
    };
    let middle = 0.5 * (aabb.mins[axis] + aabb.maxs[axis]);
    let (mut low, mut high) = (*aabb, *aabb);
    low.maxs[axis] = middle;
    high.mins[axis] = middle;
    (low, high)
}

/// Intersects the target with every pixel of `covered` not already hit nearer than
/// its box, keeping nearer hits.
fn fill(
    indexed: &Indexed,
    covered: PixelRect,
    rays: &PixelRays,
    max_toi: Real,
    buffer: &mut DepthBuffer,
) {
    let target = indexed.target;
    let width = rays.rect_width();
    for row in covered.row_min..covered.row_max {
        let row_start = (row - rays.rect.row_min) * width;
        for col in covered.col_min..covered.col_max {
            let i = row_start + col - rays.rect.col_min;
            if buffer.toi[i] <= target.min_toi {
                continue;
            }
            let ray = Ray::new(target.origin_local, target.to_local * rays.dirs[i]);
            let limit = buffer.toi[i].min(max_toi);
            if let Some(toi) = target.cast(&ray, limit) {
                if toi < buffer.toi[i] {
                    buffer.toi[i] = toi;
                    buffer.hit[i] = indexed.index;
                }
            }
        }
    }
}

/// Depth along the optical axis (within range), class and shading of every pixel's
/// nearest hit.
fn resolve(
    camera: &PinholeCamera,
    rays: &PixelRays,
    buffer: &DepthBuffer,
    targets: &[Target],
    shading: Option<Vec<f32>>,
) -> Frame {
    let (w, h) = (camera.spec.width_px, camera.spec.height_px);
    let mut frame = Frame {
        width: w,
        height: h,
        depth_m: vec![0.0; w * h],
        segmentation: vec![0; w * h],
        shading: if shading.is_some() {
            vec![0.0; w * h]
        } else {
            Vec::new()
        },
    };
    let width = rays.rect_width();
    for (k, (&toi, &hit)) in buffer.toi.iter().zip(&buffer.hit).enumerate() {
        let Some(target) = targets.get(hit as usize) else {
            continue;
        };
        let (row, col) = (rays.rect.row_min + k / width, rays.rect.col_min + k % width);
        // Along the optical axis the unit ray has gone toi / ‖d_c‖ (d_c has z = 1).
        let z = (toi * rays.axial[k]) as f64;
        if z < camera.spec.min_range_m || z > camera.spec.max_range_m {
            continue;
        }
        let i = row * w + col;
        frame.depth_m[i] = z as f32;
        frame.segmentation[i] = target.segmentation;
        if let Some(cos) = &shading {
            frame.shading[i] = cos[k];
        }
    }
    frame
}
