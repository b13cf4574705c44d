//! Ray hits on cylinders, boxes and capsules in closed form, for the renderer.
//!
//! Parry casts rays on a cylinder by GJK on its support map, iteratively: for the
//! robot's links, cylinders all, that was a quarter of a camera frame, and off by
//! millimetres near the rims. A capped cylinder is the intersection of an infinite one
//! (a quadratic in the ray parameter) and a slab (two planes), so the hit is the later
//! of the two entries. A box is three slabs; Parry's general segment clipping was the
//! camera thread's largest item once cylinders were done (the ground fills half of
//! the head camera's frame). A capsule (wires, canes, tendrils, peduncles) is cast in
//! its own frame, its segment on y: an infinite cylinder, and the sphere of the end
//! the cylinder's entry lies beyond (Parry's general-segment version did cross products
//! for every pixel: a quarter of the wrist camera's frame).

use rapier3d::prelude::*;

/// The ray parameter of the first point of `cylinder` (axis along local y, solid: a
/// ray starting inside hits at 0) on `ray` (in the cylinder's frame) no farther than
/// `max_toi`, and the outward normal there (zero for a ray starting inside).
pub(crate) fn cylinder(cylinder: &Cylinder, ray: &Ray, max_toi: Real) -> Option<(Real, Vector)> {
    let (o, d) = (ray.origin, ray.dir);
    let (r, h) = (cylinder.radius, cylinder.half_height);
    // Inside the infinite cylinder: a t² + b t + c ≤ 0.
    let a = d.x * d.x + d.z * d.z;
    let b = 2.0 * (o.x * d.x + o.z * d.z);
    let c = o.x * o.x + o.z * o.z - r * r;
    let (side_in, side_out) = if a <= Real::EPSILON {
        if c > 0.0 {
            return None;
        }
        (Real::NEG_INFINITY, Real::INFINITY)
    } else {
        let discriminant = b * b - 4.0 * a * c;
        if discriminant < 0.0 {
            return None;
        }
        let root = discriminant.sqrt();
        ((-b - root) / (2.0 * a), (-b + root) / (2.0 * a))
    };
    // Between the caps: |o.y + t d.y| ≤ h.
    let (slab_in, slab_out) = if d.y.abs() <= Real::EPSILON {
        if o.y.abs() > h {
            return None;
        }
        (Real::NEG_INFINITY, Real::INFINITY)
    } else {
        let (t1, t2) = ((-h - o.y) / d.y, (h - o.y) / d.y);
        (t1.min(t2), t1.max(t2))
    };
    let enter = entry(side_in.max(slab_in), side_out.min(slab_out), max_toi)?;
    if enter == 0.0 {
        return Some((0.0, Vector::ZERO));
    }
    let p = o + d * enter;
    let normal = if side_in >= slab_in {
        Vector::new(p.x, 0.0, p.z) / r
    } else {
        Vector::new(0.0, -d.y.signum(), 0.0)
    };
    Some((enter, normal))
}

/// The ray parameter of the first point of `cuboid` (centred, axis-aligned in its
/// frame; solid) on `ray` no farther than `max_toi`, and the outward normal there
/// (zero for a ray starting inside).
pub(crate) fn cuboid(cuboid: &Cuboid, ray: &Ray, max_toi: Real) -> Option<(Real, Vector)> {
    let (enter, near) = cuboid_entry(cuboid, ray, max_toi)?;
    if enter == 0.0 {
        return Some((0.0, Vector::ZERO));
    }
    let axis = if near.x == enter {
        Vector::X
    } else if near.y == enter {
        Vector::Y
    } else {
        Vector::Z
    };
    Some((enter, axis * -(axis.dot(ray.dir)).signum()))
}

/// [`cuboid`]'s ray parameter alone (most pixels need the depth only).
#[inline]
pub(crate) fn cuboid_toi(cuboid: &Cuboid, ray: &Ray, max_toi: Real) -> Option<Real> {
    cuboid_entry(cuboid, ray, max_toi).map(|(enter, _)| enter)
}

/// Where `ray` enters `cuboid` (see [`entry`]), and each axis's near plane's ray
/// parameter.
#[inline]
fn cuboid_entry(cuboid: &Cuboid, ray: &Ray, max_toi: Real) -> Option<(Real, Vector)> {
    let (o, d, he) = (ray.origin, ray.dir, cuboid.half_extents);
    // Per axis, the ray parameters of its two planes (±∞ for a ray along them: inside
    // the slab it never leaves it, outside it never enters).
    let inv = Vector::ONE / d;
    let (t1, t2) = ((-he - o) * inv, (he - o) * inv);
    let (near, far) = (t1.min(t2), t1.max(t2));
    // (A ray lying exactly in a face plane gives 0 · ∞; such a graze may go either way.)
    let enter = entry(near.max_element(), far.min_element(), max_toi)?;
    Some((enter, near))
}

/// A capsule in its own frame: the segment from (0, −half_height, 0) to
/// (0, half_height, 0), swept by a ball of `radius`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CanonicalCapsule {
    pub half_height: Real,
    pub radius: Real,
}

impl CanonicalCapsule {
    /// `capsule` as a canonical one, and the pose of the canonical frame in the
    /// capsule's (its segment's middle, y along the segment); None for a capsule of
    /// zero length (a ball).
    pub(crate) fn of(capsule: &Capsule) -> Option<(Self, Pose)> {
        let (a, b) = (capsule.segment.a, capsule.segment.b);
        let axis = (b - a).try_normalize()?;
        let frame = Pose::from_parts(0.5 * (a + b), Rotation::from_rotation_arc(Vector::Y, axis));
        let capsule = Self {
            half_height: 0.5 * (b - a).length(),
            radius: capsule.radius,
        };
        Some((capsule, frame))
    }
}

/// Where a ray meets a capsule (what [`capsule_hit`] found).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum CapsulePart {
    /// The ray starts inside.
    Inside,
    /// The cylindrical side.
    Side,
    /// The sphere around the end at this y.
    End(Real),
}

/// The ray parameter of the first point of `capsule` (solid) on `ray` (in the capsule's
/// frame) no farther than `max_toi`, and the part it meets there ([`capsule_normal`]
/// turns that into the normal: most pixels need the depth only).
pub(crate) fn capsule_hit(
    capsule: &CanonicalCapsule,
    ray: &Ray,
    max_toi: Real,
) -> Option<(Real, CapsulePart)> {
    let (o, d) = (ray.origin, ray.dir);
    let (r, h) = (capsule.radius, capsule.half_height);
    let axial = o.y.clamp(-h, h);
    let (ox, oy, oz) = (o.x, o.y - axial, o.z);
    if ox * ox + oy * oy + oz * oz <= r * r {
        return Some((0.0, CapsulePart::Inside));
    }
    // The infinite cylinder around the segment: a t² + 2 b t + c = 0.
    let a = d.x * d.x + d.z * d.z;
    let b = o.x * d.x + o.z * d.z;
    let c = o.x * o.x + o.z * o.z - r * r;
    let beyond_end = if c <= 0.0 {
        // Inside it, beyond an end: only that end's sphere can come first.
        o.y
    } else {
        if a <= Real::EPSILON {
            return None; // along the axis, outside the cylinder
        }
        let discriminant = b * b - a * c;
        if discriminant < 0.0 {
            return None; // misses the cylinder that holds the capsule
        }
        let t = (-b - discriminant.sqrt()) / a;
        if t < 0.0 {
            return None; // outside and moving away
        }
        let y = o.y + t * d.y;
        if y.abs() <= h {
            return (t <= max_toi).then_some((t, CapsulePart::Side));
        }
        y
    };
    let end = h.copysign(beyond_end);
    let oc = Vector::new(o.x, o.y - end, o.z);
    let (dd, bs) = (d.length_squared(), oc.dot(d));
    let discriminant = bs * bs - dd * (oc.length_squared() - r * r);
    if discriminant < 0.0 {
        return None;
    }
    let t = (-bs - discriminant.sqrt()) / dd;
    (t >= 0.0 && t <= max_toi).then_some((t, CapsulePart::End(end)))
}

/// The outward normal where `ray` meets `part` at `t` (zero from inside).
pub(crate) fn capsule_normal(ray: &Ray, t: Real, part: CapsulePart) -> Vector {
    let p = ray.point_at(t);
    match part {
        CapsulePart::Inside => Vector::ZERO,
        CapsulePart::Side => Vector::new(p.x, 0.0, p.z).normalize_or_zero(),
        CapsulePart::End(y) => Vector::new(p.x, p.y - y, p.z).normalize_or_zero(),
    }
}

/// Where a ray enters a convex shape whose points it holds for parameters in
/// [`enter`, `exit`]: 0 from inside, none when it misses (an empty or NaN interval, or
/// one behind it) or enters beyond `max_toi`.
fn entry(enter: Real, exit: Real, max_toi: Real) -> Option<Real> {
    let crosses = enter.partial_cmp(&exit).is_some_and(|o| o.is_le());
    if !crosses || exit < 0.0 {
        return None;
    }
    Some(enter.max(0.0)).filter(|&t| t <= max_toi)
}

#[cfg(test)]
mod tests {
    use super::{cuboid as cuboid_hit, cylinder as cylinder_hit, *};

    /// A seeded uniform generator (xorshift).
    fn uniform_source(mut state: u64) -> impl FnMut(Real, Real) -> Real {
        move |lo, hi| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64) as Real
        }
    }

    /// Random rays at random boxes: the same hits and normals as Parry's (exact for
    /// boxes too, by a general segment clipping).
    #[test]
    fn box_hits_agree_with_parrys() {
        let mut uniform = uniform_source(0x9e37_79b9_7f4a_7c15);
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..20_000 {
            let cuboid = Cuboid::new(Vector::new(
                uniform(0.001, 0.3),
                uniform(0.001, 0.3),
                uniform(0.001, 0.3),
            ));
            let origin = Vector::new(uniform(-0.6, 0.6), uniform(-0.6, 0.6), uniform(-0.6, 0.6));
            let aim = Vector::new(uniform(-0.3, 0.3), uniform(-0.3, 0.3), uniform(-0.3, 0.3));
            let ray = Ray::new(origin, (aim - origin).normalize());
            let ours = cuboid_hit(&cuboid, &ray, 2.0);
            let parry = cuboid.cast_local_ray_and_get_normal(&ray, 2.0, true);
            match (ours, parry) {
                (Some((t, n)), Some(hit)) => {
                    hits += 1;
                    assert!(
                        (t - hit.time_of_impact).abs() < 1e-5,
                        "toi {t} vs {}",
                        hit.time_of_impact
                    );
                    let p = ray.point_at(t);
                    let at_edge = (0..3)
                        .filter(|&k| (p[k].abs() - cuboid.half_extents[k]).abs() < 1e-5)
                        .count()
                        > 1;
                    assert!(
                        t == 0.0 || at_edge || (n - hit.normal).length() < 1e-6,
                        "{n:?} vs {:?}",
                        hit.normal
                    );
                }
                (None, None) => misses += 1,
                (ours, parry) => panic!("ours {ours:?}, parry {parry:?} for {ray:?} on {cuboid:?}"),
            }
        }
        assert!(
            hits > 2_000 && misses > 2_000,
            "{hits} hits, {misses} misses"
        );
    }

    /// Random rays at random cylinders: the first point of the ray inside the cylinder,
    /// found by stepping along it, is where the cast hits; the normal is the surface's
    /// there. (Parry's GJK cast is off by millimetres near the rims.)
    #[test]
    fn hits_are_the_first_point_inside_and_normals_the_surfaces() {
        let mut uniform = uniform_source(0x2545_f491_4f6c_dd1d);
        const STEP: Real = 2e-4;
        let (mut hits, mut misses, mut capped) = (0, 0, 0);
        for _ in 0..2_000 {
            let cylinder = Cylinder::new(uniform(0.01, 0.3), uniform(0.01, 0.1));
            let origin = Vector::new(uniform(-0.6, 0.6), uniform(-0.6, 0.6), uniform(-0.6, 0.6));
            let aim = Vector::new(uniform(-0.1, 0.1), uniform(-0.3, 0.3), uniform(-0.1, 0.1));
            let dir = (aim - origin).normalize();
            let inside = |t: Real| {
                let p = origin + dir * t;
                p.y.abs() <= cylinder.half_height
                    && p.x * p.x + p.z * p.z <= cylinder.radius * cylinder.radius
            };
            let stepped = (0..10_000).map(|k| k as Real * STEP).find(|&t| inside(t));
            match (
                cylinder_hit(&cylinder, &Ray::new(origin, dir), 2.0),
                stepped,
            ) {
                (Some((t, n)), Some(first)) => {
                    hits += 1;
                    assert!(
                        t <= first + 1e-5 && t > first - STEP - 1e-5,
                        "cast {t}, stepped {first}"
                    );
                    if t > 0.0 {
                        let p = origin + dir * t;
                        let radial = (p.x * p.x + p.z * p.z).sqrt();
                        let on_side = (radial - cylinder.radius).abs() < 1e-4;
                        let on_cap = (p.y.abs() - cylinder.half_height).abs() < 1e-4;
                        let side_normal = Vector::new(p.x, 0.0, p.z) / radial;
                        let cap_normal = Vector::new(0.0, p.y.signum(), 0.0);
                        assert!(
                            (on_side && (n - side_normal).length() < 1e-3)
                                || (on_cap && (n - cap_normal).length() < 1e-6),
                            "normal {n:?} at {p:?} on {cylinder:?}"
                        );
                        if n.y != 0.0 {
                            capped += 1;
                        }
                    }
                }
                (None, None) => misses += 1,
                // A ray that only grazes it is inside for less than a step.
                (Some((t, _)), None) => assert!(
                    !inside(t + STEP),
                    "cast {t} but no step inside, for {origin:?} {dir:?} on {cylinder:?}"
                ),
                (None, Some(first)) => panic!("stepped inside at {first}, cast missed"),
            }
        }
        assert!(
            hits > 200 && misses > 200 && capped > 20,
            "{hits} hits, {misses} misses, {capped} on a cap"
        );
    }

    #[test]
    fn rays_from_inside_hit_at_once_and_rays_beyond_reach_or_beside_miss() {
        let cylinder = Cylinder::new(0.1, 0.05);
        let up = Ray::new(Vector::ZERO, Vector::Y);
        assert_eq!(cylinder_hit(&cylinder, &up, 1.0), Some((0.0, Vector::ZERO)));
        let at = Ray::new(Vector::new(1.0, 0.0, 0.0), -Vector::X);
        let (t, n) = cylinder_hit(&cylinder, &at, 2.0).unwrap();
        assert!((t - 0.95).abs() < 1e-6 && (n - Vector::X).length() < 1e-6);
        assert_eq!(cylinder_hit(&cylinder, &at, 0.9), None);
        let away = Ray::new(Vector::new(1.0, 0.0, 0.0), Vector::X);
        assert_eq!(cylinder_hit(&cylinder, &away, 10.0), None);
        // Boxes, with rays along their axes (the other two slabs never entered or left).
        let cuboid = Cuboid::new(Vector::splat(0.1));
        assert_eq!(cuboid_hit(&cuboid, &up, 1.0), Some((0.0, Vector::ZERO)));
        let (t, n) = cuboid_hit(&cuboid, &at, 2.0).unwrap();
        assert!((t - 0.9).abs() < 1e-6 && n == Vector::X, "{t} {n:?}");
        assert_eq!(cuboid_hit(&cuboid, &at, 0.8), None);
        assert_eq!(cuboid_hit(&cuboid, &away, 10.0), None);
        let beside = Ray::new(Vector::new(1.0, 0.5, 0.0), -Vector::X);
        assert_eq!(cuboid_hit(&cuboid, &beside, 10.0), None);
        let from_below = Ray::new(Vector::new(0.0, 0.0, -1.0), Vector::Z);
        assert_eq!(
            cuboid_hit(&cuboid, &from_below, 10.0).map(|h| h.1),
            Some(-Vector::Z)
        );
    }

    /// Random rays at random capsules on arbitrary segments, cast in the canonical
    /// frame: the same hits as Parry's closed form, and normals from the segment to the
    /// hit (Parry's own normals are the reference's too).
    #[test]
    fn capsule_hits_agree_with_parrys() {
        let mut uniform = uniform_source(0x1234_5678_9abc_def1);
        let (mut hits, mut misses, mut on_ends, mut inside) = (0, 0, 0, 0);
        for _ in 0..20_000 {
            let point = |u: &mut dyn FnMut(Real, Real) -> Real, e: Real| {
                Vector::new(u(-e, e), u(-e, e), u(-e, e))
            };
            let capsule = Capsule::new(
                point(&mut uniform, 0.3),
                point(&mut uniform, 0.3),
                uniform(0.005, 0.1),
            );
            let origin = point(&mut uniform, 0.6);
            let aim = point(&mut uniform, 0.3);
            let ray = Ray::new(origin, (aim - origin).normalize());
            let parry = capsule.cast_local_ray_and_get_normal(&ray, 2.0, true);
            let (canonical, frame) = CanonicalCapsule::of(&capsule).unwrap();
            let local = Ray::new(
                frame.inverse_transform_point(ray.origin),
                frame.rotation.inverse() * ray.dir,
            );
            let ours = capsule_hit(&canonical, &local, 2.0)
                .map(|(t, part)| (t, capsule_normal(&local, t, part)));
            match (ours, parry) {
                (Some((t, n)), Some(hit)) => {
                    hits += 1;
                    // f32, and a frame change: 0.05 mm on grazing rays a metre long.
                    assert!(
                        (t - hit.time_of_impact).abs() < 5e-5,
                        "toi {t} vs Parry's {} on {capsule:?}",
                        hit.time_of_impact
                    );
                    if t == 0.0 {
                        inside += 1;
                        continue;
                    }
                    let n_w = frame.rotation * n;
                    assert!(
                        (n_w - hit.normal).length() < 1e-3,
                        "{n_w:?} vs {:?}",
                        hit.normal
                    );
                    let p = local.point_at(t);
                    if p.y.abs() > canonical.half_height {
                        on_ends += 1;
                    }
                }
                (None, None) => misses += 1,
                (ours, parry) => panic!("ours {ours:?}, Parry's {parry:?} on {capsule:?}, {ray:?}"),
            }
        }
        assert!(
            hits > 2_000 && misses > 2_000 && on_ends > 200 && inside > 20,
            "{hits} hits, {misses} misses, {on_ends} on an end, {inside} from inside"
        );
        // Beyond max_toi, and a ball-like capsule of no length has no canonical frame.
        let c = CanonicalCapsule {
            half_height: 0.1,
            radius: 0.05,
        };
        let at = Ray::new(Vector::new(1.0, 0.0, 0.0), -Vector::X);
        assert_eq!(capsule_hit(&c, &at, 0.9), None);
        assert!(capsule_hit(&c, &at, 1.0).is_some_and(|(t, _)| (t - 0.95).abs() < 1e-6));
        let along = Ray::new(Vector::new(0.0, 1.0, 0.0), -Vector::Y);
        let (t, part) = capsule_hit(&c, &along, 2.0).unwrap();
        let n = capsule_normal(&along, t, part);
        assert!(
            (t - 0.85).abs() < 1e-6 && (n - Vector::Y).length() < 1e-6,
            "{t} {n:?}"
        );
        assert!(CanonicalCapsule::of(&Capsule::new(Vector::ZERO, Vector::ZERO, 0.1)).is_none());
    }
}
