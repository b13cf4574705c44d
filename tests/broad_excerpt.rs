//! The on-board AHRS on real sensor data: the two BROAD excerpts of tests/data/broad/
//! (40 s each: fast rotation; motion next to a magnet), scored with BROAD's metric
//! (the error rotation in the earth frame, its total angle, RMS over the motion
//! samples, no alignment: the reference is in the IMU's ENU earth frame). The full
//! benchmark (30 trials, against VQF) is scripts/broad/run.py.

use std::path::Path;

use nalgebra::UnitQuaternion;
use vinebench::imu_data::{parse_orientations, parse_raw};
use vinebench_controller::ahrs::{replay, AhrsGains};

/// Total, heading and inclination RMS errors, degrees, of `gains` on one excerpt.
fn broad_rmse_deg(trial: &str, gains: AhrsGains) -> (f64, f64, f64) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/broad");
    let raw_path = dir.join(format!("{trial}.raw.csv"));
    let truth_path = dir.join(format!("{trial}.truth.csv"));
    let samples = parse_raw(&raw_path, &std::fs::read_to_string(&raw_path).unwrap()).unwrap();
    let truth =
        parse_orientations(&truth_path, &std::fs::read_to_string(&truth_path).unwrap()).unwrap();
    let estimates = replay(gains, &samples).unwrap();
    let (mut total, mut heading, mut inclination) = (0.0, 0.0, 0.0);
    let mut i = 0;
    for (t_s, q_truth) in &truth {
        // The truth's times are the raw file's, written from the same strings.
        while samples[i].0 < *t_s {
            i += 1;
        }
        assert_eq!(
            samples[i].0, *t_s,
            "{trial}: truth time {t_s} s not a sample's"
        );
        let (t, h, c) = broad_errors(&estimates[i], q_truth);
        total += t * t;
        heading += h * h;
        inclination += c * c;
    }
    let rms = |sum: f64| (sum / truth.len() as f64).sqrt().to_degrees();
    (rms(total), rms(heading), rms(inclination))
}

/// BROAD's error angles, rad: of q_est ⊗ q_truth⁻¹ (earth frame), the total angle, the
/// part about up (heading) and the rest (inclination).
fn broad_errors(estimate: &UnitQuaternion<f64>, truth: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let d = estimate * truth.inverse();
    let (w, z) = (d.w, d.k);
    let total = 2.0 * w.abs().min(1.0).acos();
    let heading = 2.0 * (z / w).abs().atan();
    let inclination = 2.0 * (w * w + z * z).sqrt().min(1.0).acos();
    (total, heading, inclination)
}

/// Measured with the defaults: 2.03° total on the fast rotation, 1.83° next to the
/// magnet; the textbook filter (`--plain`) 3.62° and 11.64°, the complementary filter
/// before this one 3.63° and 14.2°. The bounds leave 30 % and 50 %, under both.
#[test]
fn the_on_board_filter_holds_on_real_data() {
    let d = AhrsGains::default();
    for (trial, bound_deg) in [
        ("07_undisturbed_fast_rotation_B", 2.6),
        ("30_disturbed_stationary_magnet_C", 2.8),
    ] {
        let (total, heading, inclination) = broad_rmse_deg(trial, d);
        let (plain, _, _) = broad_rmse_deg(trial, AhrsGains::plain(d.k_p, d.k_i, d.k_m));
        eprintln!(
            "{trial}: total {total:.2}° (heading {heading:.2}°, inclination \
             {inclination:.2}°); textbook {plain:.2}°"
        );
        assert!(total <= bound_deg, "{trial}: {total:.2}° > {bound_deg}°");
    }
}
