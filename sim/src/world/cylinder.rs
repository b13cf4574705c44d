//! A cylinder collider whose world bounding box is computed in closed form.
//!
//! Parry bounds a cylinder by six support-point queries (one per axis and sign, each
//! turning the direction into the cylinder's frame and back). The robot's links are
//! mostly cylinders, every moving link's box is recomputed at every physics step
//! (twice: at the step's start and end poses), and those queries were an eighth of a
//! whole closed-loop run of `look_around` (perf). The box of a cylinder of half-height
//! h and radius r whose axis is the unit vector a reaches h·|a_i| + r·√(1 − a_i²) from
//! its centre along axis i: a handful of operations. Everything else (contacts, rays, point queries, mass) is the
//! wrapped cylinder's own, so contacts are generated as before.

use rapier3d::parry::bounding_volume::{Aabb, BoundingSphere};
use rapier3d::parry::mass_properties::MassProperties;
use rapier3d::parry::math::{Pose, Real, Vector};
use rapier3d::parry::query::{PointProjection, PointQuery, Ray, RayCast, RayIntersection};
use rapier3d::parry::shape::{
    Cylinder, FeatureId, PolygonalFeatureMap, Shape, ShapeType, SupportMap, TypedShape,
};
use rapier3d::prelude::{Collider, SharedShape};

/// A [`Cylinder`] (axis along its local y) with a closed-form world bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BoxedCylinder(pub Cylinder);

impl BoxedCylinder {
    /// The cylinder's bounding box at `pose`.
    fn world_aabb(&self, pose: &Pose) -> Aabb {
        let Cylinder {
            half_height,
            radius,
        } = self.0;
        let axis = pose.rotation * Vector::Y;
        let reach = |a: Real| half_height * a.abs() + radius * (1.0 - a * a).max(0.0).sqrt();
        let half = Vector::new(reach(axis.x), reach(axis.y), reach(axis.z));
        let centre = pose.translation;
        Aabb::new(centre - half, centre + half)
    }
}

/// `collider`'s shape, if it is a plain cylinder, replaced by a [`BoxedCylinder`].
pub(crate) fn box_cylinder(collider: &mut Collider) {
    if let Some(cylinder) = collider.shape().as_cylinder().copied() {
        collider.set_shape(SharedShape::new(BoxedCylinder(cylinder)));
    }
}

/// The cylinder of `shape`, plain or boxed.
pub(crate) fn as_cylinder(shape: &dyn Shape) -> Option<&Cylinder> {
    shape
        .as_cylinder()
        .or_else(|| shape.as_shape::<BoxedCylinder>().map(|b| &b.0))
}

impl RayCast for BoxedCylinder {
    fn cast_local_ray_and_get_normal(
        &self,
        ray: &Ray,
        max_time_of_impact: Real,
        solid: bool,
    ) -> Option<RayIntersection> {
        self.0
            .cast_local_ray_and_get_normal(ray, max_time_of_impact, solid)
    }
}

impl PointQuery for BoxedCylinder {
    fn project_local_point(&self, pt: Vector, solid: bool) -> PointProjection {
        self.0.project_local_point(pt, solid)
    }

    fn project_local_point_and_get_feature(&self, pt: Vector) -> (PointProjection, FeatureId) {
        self.0.project_local_point_and_get_feature(pt)
    }
}

impl Shape for BoxedCylinder {
    fn compute_local_aabb(&self) -> Aabb {
        self.0.local_aabb()
    }

    fn compute_local_bounding_sphere(&self) -> BoundingSphere {
        self.0.local_bounding_sphere()
    }

    fn compute_aabb(&self, position: &Pose) -> Aabb {
        self.world_aabb(position)
    }

    fn clone_dyn(&self) -> Box<dyn Shape> {
        Box::new(*self)
    }

    fn scale_dyn(&self, scale: Vector, num_subdivisions: u32) -> Option<Box<dyn Shape>> {
        self.0.scale_dyn(scale, num_subdivisions)
    }

    fn mass_properties(&self, density: Real) -> MassProperties {
        self.0.mass_properties(density)
    }

    fn is_convex(&self) -> bool {
        true
    }

    fn shape_type(&self) -> ShapeType {
        ShapeType::Custom
    }

    fn as_typed_shape(&self) -> TypedShape<'_> {
        TypedShape::Custom(self)
    }

    fn ccd_thickness(&self) -> Real {
        self.0.ccd_thickness()
    }

    fn ccd_angular_thickness(&self) -> Real {
        self.0.ccd_angular_thickness()
    }

    fn as_support_map(&self) -> Option<&dyn SupportMap> {
        Some(&self.0 as &dyn SupportMap)
    }

    fn as_polygonal_feature_map(&self) -> Option<(&dyn PolygonalFeatureMap, Real)> {
        Some((&self.0 as &dyn PolygonalFeatureMap, 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::parry::bounding_volume::details::support_map_aabb;
    use rapier3d::prelude::Rotation;

    /// The closed-form box is Parry's support-map box, to f32 round-off, at random
    /// poses (axis-aligned ones included), and the shape answers as the cylinder does.
    #[test]
    fn the_closed_form_box_is_parrys_box() {
        let mut seed = 7u64;
        let mut uniform = |lo: f32, hi: f32| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((seed >> 40) as f32 / (1u64 << 24) as f32)
        };
        for k in 0..2000 {
            let cylinder = Cylinder::new(uniform(0.01, 0.4), uniform(0.005, 0.1));
            let rotation = match k {
                0 => Rotation::IDENTITY,
                1 => Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
                _ => Rotation::from_scaled_axis(Vector::new(
                    uniform(-3.0, 3.0),
                    uniform(-3.0, 3.0),
                    uniform(-3.0, 3.0),
                )),
            };
            let pose = Pose::from_parts(
                Vector::new(uniform(-2.0, 2.0), uniform(-2.0, 2.0), uniform(0.0, 2.0)),
                rotation,
            );
            let ours = BoxedCylinder(cylinder).compute_aabb(&pose);
            let parrys = support_map_aabb(&pose, &cylinder);
            let tolerance = 1e-5 * (1.0 + pose.translation.abs().max_element());
            for (a, b) in [(ours.mins, parrys.mins), (ours.maxs, parrys.maxs)] {
                assert!(
                    (a - b).abs().max_element() < tolerance,
                    "{k}: {ours:?} vs {parrys:?}"
                );
            }
        }
        let c = Cylinder::new(0.2, 0.05);
        let boxed = BoxedCylinder(c);
        let ray = Ray::new(Vector::new(0.3, 0.1, 0.0), Vector::new(-1.0, 0.0, 0.0));
        assert_eq!(
            boxed.cast_local_ray(&ray, 10.0, true),
            c.cast_local_ray(&ray, 10.0, true)
        );
        assert_eq!(boxed.mass_properties(2.0), c.mass_properties(2.0));
        let point = Vector::new(0.1, 0.3, -0.02);
        let projected = |p: PointProjection| (p.point, p.is_inside);
        assert_eq!(
            projected(boxed.project_local_point(point, true)),
            projected(c.project_local_point(point, true))
        );
        let (ours, feature) = boxed.project_local_point_and_get_feature(point);
        let (theirs, their_feature) = c.project_local_point_and_get_feature(point);
        assert_eq!(
            (projected(ours), feature),
            (projected(theirs), their_feature)
        );
        assert_eq!(boxed.compute_local_aabb(), c.compute_local_aabb());
        assert_eq!(
            boxed.compute_local_bounding_sphere(),
            c.compute_local_bounding_sphere()
        );
        assert_eq!(boxed.ccd_thickness(), c.ccd_thickness());
        assert_eq!(boxed.ccd_angular_thickness(), c.ccd_angular_thickness());
        assert!(boxed.is_convex() && boxed.shape_type() == ShapeType::Custom);
        // Contacts go through the cylinder's own support and feature maps.
        let direction = Vector::new(0.3, -1.0, 0.2);
        assert_eq!(
            boxed
                .as_support_map()
                .map(|s| s.local_support_point(direction)),
            Some(c.local_support_point(direction))
        );
        assert_eq!(boxed.as_polygonal_feature_map().map(|(_, r)| r), Some(0.0));
        assert_eq!(as_cylinder(&boxed), Some(&c));
        assert_eq!(as_cylinder(&c), Some(&c));
    }
}
