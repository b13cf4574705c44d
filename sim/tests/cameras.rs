//! Cameras and perception: peduncle visibility is 1.0 unoccluded, 0.0 fully covered,
//! 0.5 ± 0.1 half covered by a leaf; out of view or range is a failure with its reason;
//! depth/segmentation frames show what is there; estimates are noisy, seeded, and only
//! given when the peduncle is really seen.

mod common;

use common::{approach, approach_yaw, settle, world_with_tcp_at};
use nalgebra::Vector3;
use vinebench_sim::perception::wrist::StemSource;
use vinebench_sim::perception::{Perception, PerceptionSpec, WristEstimate};
use vinebench_sim::scene::{Leaf, PoseSpec, Scene, Tendril};
use vinebench_sim::sensors::camera::{class_colour, colour_image, PinholeCamera, Unseen};
use vinebench_sim::world::{Class, VineyardWorld};

/// The default bunch's cut point.
const CUT: [f64; 3] = [0.40, -0.3, 1.59];

/// A world with the TCP 25 cm in front of the cut point, facing it, and `leaves`.
fn looking_at_the_bunch(leaves: Vec<Leaf>) -> (VineyardWorld, PinholeCamera) {
    let mut scene = Scene {
        leaf: leaves,
        ..Scene::default()
    };
    let tcp = Vector3::from(CUT) - Vector3::new(0.25, 0.0, 0.0);
    let mut w = world_with_tcp_at(&mut scene, &approach(tcp), 11);
    settle(&mut w, 20);
    let camera = PinholeCamera::new(&scene.robot.cameras.wrist);
    (w, camera)
}

/// A static leaf facing the camera (normal along x) at `xyz`, `size` wide × high.
fn screen(xyz: [f64; 3], size: [f64; 2]) -> Leaf {
    Leaf {
        pose: PoseSpec {
            xyz,
            rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        },
        size_m: size,
        compliant: false,
        ..Leaf::default()
    }
}

#[test]
fn visibility_of_the_peduncle() {
    let perception = Perception::new(PerceptionSpec::default(), 1);
    let (w, cam) = looking_at_the_bunch(vec![]);
    let (clear, _) = perception.peduncle_visibility(&w.truth(), &cam, 0);
    assert_eq!(clear, 1.0, "unoccluded");

    let (w, cam) = looking_at_the_bunch(vec![screen([0.33, -0.3, 1.59], [0.3, 0.3])]);
    let (covered, why) = perception.peduncle_visibility(&w.truth(), &cam, 0);
    assert_eq!(
        (covered, why),
        (0.0, Some(Unseen::Occluded)),
        "fully covered"
    );

    // A leaf between camera and bunch (clear of the berries) whose top edge hides the
    // lower half of the sampled (free) part of the peduncle, by perspective.
    let points = perception.peduncle_points(&w.truth(), 0);
    let middle = 0.5 * (points[0] + points[points.len() - 1]);
    let eye = w
        .truth()
        .camera_view(&cam.spec.frame)
        .unwrap()
        .x_wc
        .translation
        .vector;
    let leaf_x = 0.30;
    let edge_z = eye.z + (middle.z - eye.z) * (leaf_x - eye.x) / (middle.x - eye.x);
    let (w, cam) = looking_at_the_bunch(vec![screen([leaf_x, -0.3, edge_z - 0.1], [0.2, 0.2])]);
    let (half, _) = perception.peduncle_visibility(&w.truth(), &cam, 0);
    eprintln!("visibility: clear {clear}, covered {covered}, half covered {half}");
    assert!((half - 0.5).abs() <= 0.1, "half covered: {half}");
}

#[test]
fn out_of_view_or_range_is_a_failure_with_its_reason() {
    let perception = Perception::new(PerceptionSpec::default(), 1);
    // Looking sideways (+y... away from the bunch): out of view.
    let mut scene = Scene::default();
    let tcp = Vector3::from(CUT) - Vector3::new(0.25, 0.0, 0.0);
    let mut w = world_with_tcp_at(&mut scene, &approach_yaw(tcp, -1.2), 11);
    settle(&mut w, 5);
    let cam = PinholeCamera::new(&scene.robot.cameras.wrist);
    assert_eq!(
        perception.peduncle_visibility(&w.truth(), &cam, 0),
        (0.0, Some(Unseen::OutOfView))
    );
    // In view but beyond a 0.3 m maximum range.
    let (w, _) = looking_at_the_bunch(vec![]);
    let mut short = Scene::default().robot.cameras.wrist;
    short.max_range_m = 0.3;
    let cam = PinholeCamera::new(&short);
    assert_eq!(
        perception.peduncle_visibility(&w.truth(), &cam, 0),
        (0.0, Some(Unseen::OutOfRange))
    );
}

#[test]
fn depth_and_segmentation_frames_show_the_scene() {
    let (w, cam) = looking_at_the_bunch(vec![screen([0.33, -0.2, 1.5], [0.1, 0.1])]);
    let view = w.truth().camera_view(&cam.spec.frame).unwrap();
    let x_wc = view.x_wc;
    let frame = cam.render(&w.truth(), &view);
    assert_eq!(frame.depth_m.len(), 160 * 120);
    let class = |c: Class| {
        frame
            .segmentation
            .iter()
            .filter(|&&s| (s & 0xff) as u8 == c as u8)
            .count()
    };
    let (peduncle, berries, leaf) = (
        class(Class::Peduncle),
        class(Class::Berries),
        class(Class::Leaf),
    );
    eprintln!("pixels: peduncle {peduncle}, berries {berries}, leaf {leaf}");
    assert!(peduncle > 0 && berries > 50 && leaf > 50);
    // Peduncle pixels lie at the peduncle's depth.
    let cut_depth = x_wc
        .inverse_transform_point(&nalgebra::Point3::from(Vector3::from(CUT)))
        .z;
    for (i, &s) in frame.segmentation.iter().enumerate() {
        if (s & 0xff) as u8 == Class::Peduncle as u8 {
            assert!(
                (frame.depth_m[i] as f64 - cut_depth).abs() < 0.02,
                "depth {} vs {cut_depth}",
                frame.depth_m[i]
            );
        }
    }
}

/// A shaded render sees what a plain one sees (same depth, same segmentation) and adds
/// a shading factor per hit pixel; the colour image paints each class its colour times
/// that light, the sky where nothing is in range.
#[test]
fn the_colour_image_is_the_classes_shaded() {
    let (w, cam) = looking_at_the_bunch(vec![screen([0.33, -0.2, 1.5], [0.1, 0.1])]);
    let view = w.truth().camera_view(&cam.spec.frame).unwrap();
    let plain = cam.render(&w.truth(), &view);
    let shaded = cam.render_shaded(&w.truth(), &view);
    assert_eq!(plain.depth_m, shaded.depth_m);
    assert_eq!(plain.segmentation, shaded.segmentation);
    assert!(plain.shading.is_empty());
    assert_eq!(shaded.shading.len(), shaded.depth_m.len());
    let rgb = colour_image(&shaded);
    assert_eq!(rgb.len(), 3 * shaded.depth_m.len());
    let (mut berry_light, mut sky) = (Vec::new(), 0);
    for (i, &seg) in shaded.segmentation.iter().enumerate() {
        let (class, _) = Class::decode(u128::from(seg));
        let px = [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]];
        let cos = shaded.shading[i];
        if class == Class::None {
            assert_eq!(cos, 0.0);
            assert_eq!(px, class_colour(Class::None));
            sky += 1;
            continue;
        }
        assert!((0.0..=1.0).contains(&cos), "{cos}");
        let light = 0.35 + 0.65 * cos;
        for (c, base) in px.iter().zip(class_colour(class)) {
            assert!((f32::from(*c) - f32::from(base) * light).abs() <= 0.5 + 1e-3);
        }
        if class == Class::Berries {
            berry_light.push(cos);
        }
    }
    assert!(sky > 100, "sky pixels {sky}");
    // Round berries face the camera in the middle and turn away at their rims.
    let (lo, hi) = berry_light
        .iter()
        .fold((f32::INFINITY, 0.0f32), |(lo, hi), &c| {
            (lo.min(c), hi.max(c))
        });
    assert!(hi > 0.9 && lo < 0.5, "berry shading {lo}..{hi}");
}

/// The wrist estimate comes from the rendered depth and segmentation: seeded, close to
/// the truth when the stem is in plain sight at the working distances 0.25–0.6 m
/// (bias and spread printed: they are the figures the issue asks for), and a failure
/// when a screen hides the stem.
#[test]
fn wrist_estimates_from_the_image_bias_and_spread_by_distance() {
    for camera_distance_m in [0.25, 0.35, 0.45, 0.6] {
        let tcp = Vector3::from(CUT) - Vector3::new(camera_distance_m - 0.10, 0.0, 0.0);
        let mut scene = Scene::default();
        let mut w = world_with_tcp_at(&mut scene, &approach(tcp), 11);
        settle(&mut w, 20);
        let cam = PinholeCamera::new(&scene.robot.cameras.wrist);
        let truth = w.truth().bunch(0).unwrap().cut_point_w();
        let mut a = Perception::new(PerceptionSpec::default(), 5);
        let mut b = Perception::new(PerceptionSpec::default(), 5);
        let mut estimates = Vec::new();
        let mut distance = 0.0;
        for _ in 0..100 {
            let (ea, eb) = (
                a.wrist_query(&w.truth(), &cam, 0),
                b.wrist_query(&w.truth(), &cam, 0),
            );
            assert_eq!(ea, eb, "same seed, same answers");
            if let WristEstimate::Found {
                cut_point_w,
                distance_m,
                source,
                ..
            } = ea
            {
                assert_eq!(source, StemSource::Peduncle);
                estimates.push(cut_point_w);
                distance = distance_m;
            }
        }
        let found = estimates.len();
        assert!(
            found >= 95,
            "{found} of 100 queries found the stem at {camera_distance_m} m"
        );
        let mean = estimates.iter().fold(Vector3::zeros(), |a, p| a + p) / found as f64;
        let bias = mean - truth;
        let spread = (estimates
            .iter()
            .map(|p| (p - mean).norm_squared())
            .sum::<f64>()
            / found as f64)
            .sqrt();
        eprintln!(
            "camera {camera_distance_m:.2} m (cut point at {distance:.2} m): {found}/100 found, \
             bias [{:.1} {:.1} {:.1}] mm (|{:.1}| mm), spread {:.1} mm RMS",
            bias.x * 1e3,
            bias.y * 1e3,
            bias.z * 1e3,
            bias.norm() * 1e3,
            spread * 1e3
        );
        assert!(
            bias.norm() < 0.012,
            "bias {bias:?} at {camera_distance_m} m"
        );
        assert!(spread < 0.012, "spread {spread} at {camera_distance_m} m");
    }
    let (w, cam) = looking_at_the_bunch(vec![screen([0.33, -0.3, 1.59], [0.3, 0.3])]);
    let mut a = Perception::new(PerceptionSpec::default(), 5);
    assert!(matches!(
        a.wrist_query(&w.truth(), &cam, 0),
        WristEstimate::Failed {
            reason: Unseen::Occluded,
            ..
        }
    ));
}

/// A tendril beside a half-hidden peduncle is taken for it: the estimate is plainly
/// wrong, as a real detector's can be.
#[test]
fn a_tendril_beside_a_hidden_stem_is_taken_for_the_peduncle() {
    let mut scene = Scene {
        tendril: vec![Tendril {
            from_m: [0.40, -0.26, 1.64],
            to_m: [0.40, -0.26, 1.56],
            radius_m: 0.002,
        }],
        // The upper part of the stem hidden (a leaf just in front of it).
        leaf: vec![screen([0.37, -0.3, 1.605], [0.04, 0.03])],
        ..Scene::default()
    };
    let tcp = Vector3::from(CUT) - Vector3::new(0.25, 0.0, 0.0);
    let mut w = world_with_tcp_at(&mut scene, &approach(tcp), 11);
    settle(&mut w, 20);
    let cam = PinholeCamera::new(&scene.robot.cameras.wrist);
    let mut p = Perception::new(PerceptionSpec::default(), 7);
    let mut wrong = 0;
    for _ in 0..50 {
        if let WristEstimate::Found {
            source: StemSource::Tendril,
            cut_point_w,
            ..
        } = p.wrist_query(&w.truth(), &cam, 0)
        {
            wrong += 1;
            let truth = w.truth().bunch(0).unwrap().cut_point_w();
            assert!(
                (cut_point_w - truth).norm() > 0.03,
                "a tendril estimate is off by cm"
            );
        }
    }
    eprintln!("the tendril was taken for the peduncle {wrong} times of 50");
    // The rest of the time nothing is confident enough: the query fails.
    assert!(wrong >= 40, "{wrong}");

    // Told where the gripper closed on nothing (the tendril's estimate), the detector
    // leaves that stem alone: the query then finds the peduncle or fails, never the
    // tendril. Excluding a point far from every stem changes nothing.
    let Some(missed) = (0..20).find_map(|_| match p.wrist_query(&w.truth(), &cam, 0) {
        WristEstimate::Found {
            source: StemSource::Tendril,
            cut_point_w,
            ..
        } => Some(cut_point_w),
        _ => None,
    }) else {
        panic!("the tendril was never taken");
    };
    let truth = w.truth();
    // The same stem seen from elsewhere gives a cut point higher or lower on it: a
    // missed point 6 cm above the estimate excludes the tendril just as well.
    let above = missed + Vector3::new(0.0, 0.0, 0.06);
    for k in 0..50 {
        let excluded = if k % 2 == 0 { missed } else { above };
        let e = p.wrist_query_excluding(&truth, &cam, 0, &[excluded], 0.02);
        assert!(
            !matches!(
                e,
                WristEstimate::Found {
                    source: StemSource::Tendril,
                    ..
                }
            ),
            "the excluded tendril taken again"
        );
    }
    // Horizontally far from every stem (the exclusion is a vertical cylinder).
    let far = missed + Vector3::new(0.0, 0.5, 0.0);
    let (mut plain, mut excluding_far) = (
        Perception::new(PerceptionSpec::default(), 9),
        Perception::new(PerceptionSpec::default(), 9),
    );
    for _ in 0..10 {
        assert_eq!(
            plain.wrist_query(&truth, &cam, 0),
            excluding_far.wrist_query_excluding(&truth, &cam, 0, &[far], 0.02),
        );
    }
}

/// The head camera, tilted down toward the canopy, detects the bunch with a rough
/// position (σ = 3 % of the distance per axis); behind a large leaf it does not.
#[test]
fn the_head_camera_finds_the_bunch_roughly() {
    let run = |leaves: Vec<Leaf>| {
        let mut scene = Scene {
            leaf: leaves,
            ..Scene::default()
        };
        scene.robot.initial_positions = [
            ("head_tilt_joint".into(), 0.45),
            ("torso_lift_joint".into(), 0.1),
        ]
        .into_iter()
        .collect();
        let w = VineyardWorld::new(&scene, 3).unwrap();
        let head = PinholeCamera::new(&scene.robot.cameras.head);
        let mut p = Perception::new(PerceptionSpec::default(), 9);
        let truth = w.truth().bunch(0).unwrap().cluster_center_w();
        let found: Vec<_> = (0..100).map(|_| p.head_query(&w.truth(), &head)).collect();
        (found, truth)
    };
    let (found, truth) = run(vec![]);
    let errors: Vec<f64> = found
        .iter()
        .map(|d| {
            assert_eq!(d.len(), 1, "{d:?}");
            (d[0].position_w - truth).norm()
        })
        .collect();
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    eprintln!("head estimate RMS error {:.1} cm", rms * 100.0);
    assert!(rms > 0.01 && rms < 0.06, "{rms}");
    let (hidden, _) = run(vec![screen([0.25, -0.3, 1.5], [0.5, 0.5])]);
    assert!(hidden.iter().all(|d| d.is_empty()), "seen through a leaf");
}

/// The fraction of pixels where two frames differ: another class, depth by more than
/// 1 mm, or shading by more than 0.01 (where both are shaded).
fn frame_difference(
    a: &vinebench_sim::sensors::camera::Frame,
    b: &vinebench_sim::sensors::camera::Frame,
) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let shading = |f: &vinebench_sim::sensors::camera::Frame, i: usize| f.shading.get(i).copied();
    let differing = (0..a.depth_m.len())
        .filter(|&i| {
            let shade = match (shading(a, i), shading(b, i)) {
                (Some(x), Some(y)) => (x - y).abs() > 0.01,
                _ => false,
            };
            a.segmentation[i] != b.segmentation[i]
                || (a.depth_m[i] - b.depth_m[i]).abs() > 1e-3
                || shade
        })
        .count();
    differing as f64 / a.depth_m.len() as f64
}

#[test]
fn rendering_by_primitives_gives_the_traced_frame() {
    let tendril = Tendril {
        from_m: [0.41, -0.25, 1.63],
        to_m: [0.39, -0.27, 1.50],
        radius_m: 0.002,
    };
    let leaves = vec![
        screen([0.30, -0.34, 1.55], [0.10, 0.12]),
        Leaf {
            pose: PoseSpec {
                xyz: [0.33, -0.22, 1.60],
                rpy: [0.3, 0.2, 1.2],
            },
            ..Leaf::default()
        },
    ];
    let mut scene = Scene {
        leaf: leaves,
        tendril: vec![tendril],
        ..Scene::default()
    };
    let mut cases = 0;
    for (offset, yaw) in [
        ([0.25, 0.0, 0.0], 0.0),
        ([0.32, 0.1, -0.05], 0.3),
        ([0.2, -0.08, 0.06], -0.4),
    ] {
        let tcp = Vector3::from(CUT) - Vector3::from(offset);
        let mut w = world_with_tcp_at(&mut scene, &approach_yaw(tcp, yaw), 11);
        settle(&mut w, 5);
        let truth = w.truth();
        for spec in [&scene.robot.cameras.wrist, &scene.robot.cameras.head] {
            let camera = PinholeCamera::new(spec);
            let view = truth.camera_view(&spec.frame).unwrap();
            for shaded in [false, true] {
                let traced = camera.render_traced(&truth, &view, shaded);
                let fast = if shaded {
                    camera.render_shaded(&truth, &view)
                } else {
                    camera.render(&truth, &view)
                };
                let seen = traced.segmentation.iter().filter(|&&s| s != 0).count();
                let differing = frame_difference(&traced, &fast);
                eprintln!(
                    "{} yaw {yaw}, shaded {shaded}: {seen} px hit, {:.3} % differ",
                    spec.frame,
                    100.0 * differing
                );
                assert!(seen > 200, "{}: the view should show the scene", spec.frame);
                // Only pixels whose centre grazes an edge may differ (f32 round-off).
                assert!(
                    differing < 0.002,
                    "{}: {:.3} % of pixels differ",
                    spec.frame,
                    100.0 * differing
                );
                cases += 1;
            }
        }
    }
    assert_eq!(cases, 12);
}
