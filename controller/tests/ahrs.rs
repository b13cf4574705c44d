//! The AHRS alone: it learns a gyro bias at rest, takes each sample's own dt, and
//! refuses bad input with the sample's index.

use nalgebra::{UnitQuaternion, Vector3};
use vinebench_controller::ahrs::{replay, Ahrs, AhrsGains, ImuSample};

/// A still IMU tilted 30° about x, its gyro reading a constant bias.
fn still(bias: Vector3<f64>) -> ImuSample {
    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    ImuSample {
        gyro: bias,
        accel: r.inverse() * Vector3::new(0.0, 0.0, 9.81),
        mag: r.inverse() * Vector3::new(0.0, 24.9, -39.9),
    }
}

#[test]
fn a_turn_on_bias_is_learnt_in_seconds_of_rest() {
    let bias = Vector3::new(0.012, -0.008, 0.015);
    let mut ahrs = Ahrs::new(AhrsGains::default());
    for _ in 0..600 {
        ahrs.update(&still(bias), 0.01).unwrap();
    }
    assert!(ahrs.at_rest());
    let learnt = (ahrs.gyro_bias() - bias).norm();
    assert!(learnt < 5e-4, "bias error {learnt} rad/s after 6 s");
    let truth = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let off = ahrs.orientation().unwrap().angle_to(&truth);
    // Heading converges more slowly than tilt: what the gyro's bias turned it by in
    // the first second is corrected with time constant mag_tau_s (15 s; measured
    // 0.0127 rad left after 6 s).
    assert!(off < 0.02, "attitude error {off} rad");
    // The textbook filter learns it over tens of seconds.
    let d = AhrsGains::default();
    let mut plain = Ahrs::new(AhrsGains::plain(d.k_p, d.k_i, d.k_m));
    for _ in 0..600 {
        plain.update(&still(bias), 0.01).unwrap();
    }
    assert!(!plain.at_rest());
    assert!((plain.gyro_bias() - bias).norm() > 5e-3);
    assert!(plain.orientation().unwrap().angle_to(&truth) > 0.01);
}

#[test]
fn replay_uses_each_samples_own_interval() {
    // A constant turn about z at 0.5 rad/s, sampled at uneven times: no correction
    // (gains 0), so the result is the integral of the gyro over the real intervals.
    let times = [0.0, 0.01, 0.013, 0.03, 0.031, 0.06];
    let samples: Vec<_> = times
        .iter()
        .map(|&t| {
            let mut s = still(Vector3::zeros());
            s.gyro = Vector3::new(0.0, 0.0, 0.5);
            (t, s)
        })
        .collect();
    let q = replay(AhrsGains::plain(0.0, 0.0, 0.0), &samples).unwrap();
    let turned = q[0].inverse() * q[5];
    assert!((turned.angle() - 0.5 * 0.06).abs() < 1e-12);
}

#[test]
fn bad_samples_are_named() {
    let s = still(Vector3::zeros());
    let err = replay(AhrsGains::default(), &[(0.0, s), (0.01, s), (0.01, s)]).unwrap_err();
    assert!(err.to_string().contains("sample 2"), "{err}");
    let mut zero = s;
    zero.accel = Vector3::zeros();
    let err = replay(AhrsGains::default(), &[(0.0, s), (0.01, zero)]).unwrap_err();
    assert!(
        err.to_string().contains("sample 1") && err.to_string().contains("accelerometer"),
        "{err}"
    );
    // A NaN or an infinity in any of the three is refused, naming the sensor (it would
    // otherwise poison the filter's state for good).
    for (what, k) in [("gyro", 0), ("accelerometer", 1), ("magnetometer", 2)] {
        for bad in [f64::NAN, f64::INFINITY] {
            let mut sample = s;
            [&mut sample.gyro, &mut sample.accel, &mut sample.mag][k].y = bad;
            let err = replay(AhrsGains::default(), &[(0.0, s), (0.01, s), (0.02, sample)])
                .unwrap_err()
                .to_string();
            assert!(err.contains("sample 2") && err.contains(what), "{err}");
        }
    }
}

#[test]
fn gains_are_range_checked_by_key() {
    let bad = AhrsGains {
        rest_gyro_rad_s: -1.0,
        ..AhrsGains::default()
    };
    let err = bad.validate().unwrap_err();
    assert!(err.to_string().contains("rest_gyro_rad_s"), "{err}");
    assert!(AhrsGains::default().validate().is_ok());
    assert!(AhrsGains::plain(0.5, 0.02, 1.0).validate().is_ok());
    // The time to rest may be infinite (never at rest), not NaN or negative.
    for bad in [f64::NAN, -1.0] {
        let gains = AhrsGains {
            rest_min_s: bad,
            ..AhrsGains::default()
        };
        let err = gains.validate().unwrap_err().to_string();
        assert!(err.contains("rest_min_s"), "{err}");
    }
    for fine in [0.0, f64::INFINITY] {
        let gains = AhrsGains {
            rest_min_s: fine,
            ..AhrsGains::default()
        };
        assert!(gains.validate().is_ok(), "rest_min_s = {fine}");
    }
}

#[test]
fn a_time_step_that_is_not_a_positive_number_is_refused() {
    let s = still(Vector3::zeros());
    let mut ahrs = Ahrs::new(AhrsGains::default());
    ahrs.update(&s, 0.0).unwrap(); // the first sample's step is ignored
    for bad in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        let err = ahrs.update(&s, bad).unwrap_err().to_string();
        assert!(err.contains("time step"), "dt = {bad}: {err}");
    }
    assert!(ahrs.update(&s, 0.01).is_ok());
}

#[test]
fn plain_gains_are_the_textbook_filter() {
    let plain = AhrsGains::plain(0.7, 0.03, 0.8);
    assert_eq!((plain.k_p, plain.k_i, plain.k_m), (0.7, 0.03, 0.8));
    assert!(plain.textbook, "Mahony's filter");
    assert!(plain.rest_min_s.is_infinite(), "never at rest");
    assert!(!AhrsGains::default().textbook);
}

/// A filter fed `still_s` of [`still`] with a turn-on bias, then 5 s of a slow turn
/// about the vertical at 0.03 rad/s (steady, ‖a‖ = g: below the rate a first rest
/// accepts, 0.05 rad/s, above the learnt one, 0.01 rad/s). Returns whether it was at
/// rest in the turn after its first half second (the smoothed gyro needs a few tenths
/// to see it), and how far the bias estimate moved over the turn.
fn slow_turn_after(still_s: f64) -> (bool, f64) {
    let bias = Vector3::new(0.012, -0.008, 0.015);
    let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let mut ahrs = Ahrs::new(AhrsGains::default());
    for _ in 0..(still_s / 0.01).round() as usize {
        ahrs.update(&still(bias), 0.01).unwrap();
    }
    let before = ahrs.gyro_bias();
    let rate = 0.03;
    let mut rested = false;
    for k in 1..=500 {
        let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rate * k as f64 * 0.01);
        let r = turned * tilt;
        let sample = ImuSample {
            gyro: r.inverse() * Vector3::new(0.0, 0.0, rate) + bias,
            accel: r.inverse() * Vector3::new(0.0, 0.0, 9.81),
            mag: r.inverse() * Vector3::new(0.0, 24.9, -39.9),
        };
        ahrs.update(&sample, 0.01).unwrap();
        rested |= k > 50 && ahrs.at_rest();
    }
    (rested, (ahrs.gyro_bias() - before).norm())
}

#[test]
fn a_slow_turn_after_the_bias_is_learnt_is_not_taken_for_it() {
    // Rest starts 0.8 s in (0.5 s of alignment, then `rest_min_s`); the bias counts as
    // learnt after 3 `bias_rest_s` of it, so at 4.3 s, not yet at 2.8 s.
    let (rested, moved) = slow_turn_after(6.0);
    eprintln!("after 6 s still: bias estimate moved {moved:.5} rad/s over the turn");
    assert!(!rested, "the slow turn was taken for a rest");
    assert!(moved < 5e-3, "bias estimate moved {moved} rad/s");
    assert!(!slow_turn_after(4.3).0, "3.5 s at rest: learnt");
    // Not yet learnt, a steady 0.03 rad/s may be a bias: it is taken for a rest.
    let (rested, moved) = slow_turn_after(2.8);
    assert!(
        rested && moved > 0.01,
        "2 s at rest: not learnt ({moved} rad/s)"
    );
}

#[test]
fn a_rest_after_a_turn_is_found_and_its_bias_learnt() {
    // 1 s still, 1 s turning at 0.5 rad/s about the vertical, then still: the smoothed
    // gyro must follow the turn and come back for the rest to be found.
    let bias = Vector3::new(0.012, -0.008, 0.015);
    let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let mut ahrs = Ahrs::new(AhrsGains::default());
    let mut heading = 0.0;
    let mut rested_while_turning = false;
    for k in 0..700 {
        let turning = (100..200).contains(&k);
        let rate = if turning { 0.5 } else { 0.0 };
        heading += rate * 0.01;
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading) * tilt;
        let sample = ImuSample {
            gyro: r.inverse() * Vector3::new(0.0, 0.0, rate) + bias,
            accel: r.inverse() * Vector3::new(0.0, 0.0, 9.81),
            mag: r.inverse() * Vector3::new(0.0, 24.9, -39.9),
        };
        ahrs.update(&sample, 0.01).unwrap();
        rested_while_turning |= turning && k > 110 && ahrs.at_rest();
    }
    assert!(
        !rested_while_turning,
        "a 0.5 rad/s turn was taken for a rest"
    );
    assert!(ahrs.at_rest(), "not at rest 5 s after the turn");
    let learnt = (ahrs.gyro_bias() - bias).norm();
    assert!(learnt < 1e-3, "bias error {learnt} rad/s");
}

/// The still IMU of [`still`] (no bias) after a first sample whose field reading is
/// turned `heading_rad` about the vertical: the filter starts that far off in heading.
fn started_off_in_heading(gains: AhrsGains, heading_rad: f64) -> Ahrs {
    let mut first = still(Vector3::zeros());
    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading_rad);
    first.mag = r.inverse() * (turn * Vector3::new(0.0, 24.9, -39.9));
    let mut ahrs = Ahrs::new(gains);
    ahrs.update(&first, 0.01).unwrap();
    ahrs
}

#[test]
fn the_magnetometer_corrects_heading_without_tilting() {
    let truth = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let up_truth = truth.inverse() * Vector3::z();
    let mut ahrs = started_off_in_heading(AhrsGains::default(), 1.0);
    let start = ahrs.orientation().unwrap().angle_to(&truth);
    assert!((start - 1.0).abs() < 1e-9, "starts {start} rad off");
    let (mut worst_tilt, mut off_after_2_s) = (0.0_f64, f64::NAN);
    for k in 0..1000 {
        let q = ahrs.update(&still(Vector3::zeros()), 0.01).unwrap();
        worst_tilt = worst_tilt.max((q.inverse() * Vector3::z()).angle(&up_truth));
        if k == 199 {
            off_after_2_s = q.angle_to(&truth);
        }
    }
    let off = ahrs.orientation().unwrap().angle_to(&truth);
    eprintln!("heading-only: {off_after_2_s:.4} rad off after 2 s, {off:.5} after 10 s");
    // Mahony's m̂ × R̂ᵀb would tilt it by tenths of a radian on the way.
    assert!(worst_tilt < 1e-6, "tilted by {worst_tilt} rad");
    // The start's running mean of the heading begins with the first correction: the
    // first sample's heading is replaced, not averaged (measured < 1e-4 rad after 2 s).
    assert!(
        off_after_2_s < 1e-3,
        "heading {off_after_2_s} rad off after 2 s"
    );
    assert!(off < 1e-3, "heading still {off} rad off after 10 s");
}

#[test]
fn the_textbook_filter_tilts_on_the_way_and_learns_a_bias_by_its_integral() {
    // Mahony's magnetometer error, started a radian off in heading: it tilts the
    // estimate while the heading comes back (what the heading-only error avoids).
    let truth = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let up_truth = truth.inverse() * Vector3::z();
    let mut ahrs = started_off_in_heading(AhrsGains::plain(0.5, 0.0, 1.0), 1.0);
    let mut worst_tilt: f64 = 0.0;
    for _ in 0..3000 {
        let q = ahrs.update(&still(Vector3::zeros()), 0.01).unwrap();
        worst_tilt = worst_tilt.max((q.inverse() * Vector3::z()).angle(&up_truth));
    }
    let off = ahrs.orientation().unwrap().angle_to(&truth);
    eprintln!("textbook: tilted up to {worst_tilt:.4} rad, {off:.4} rad off after 30 s");
    assert!(worst_tilt > 0.02, "tilted only {worst_tilt} rad");
    // It comes back, slowly: its heading gain is weakened by cos²(dip) (measured
    // 0.12 rad left after 30 s, where the heading-only error leaves 1e-3 after 10 s).
    assert!(off < 0.3, "still {off} rad off after 30 s");
    // Its integral learns a constant gyro bias, slowly (k_p / k_i = 10 s).
    let bias = Vector3::new(0.012, -0.008, 0.015);
    let mut plain = Ahrs::new(AhrsGains::plain(0.5, 0.05, 1.0));
    for _ in 0..6000 {
        plain.update(&still(bias), 0.01).unwrap();
    }
    let left = (plain.gyro_bias() - bias).norm() / bias.norm();
    assert!(
        left < 0.2,
        "{:.0} % of the bias left after 60 s",
        100.0 * left
    );
}

#[test]
fn the_start_up_aligns_on_the_mean_reading() {
    // A still IMU shaken sideways: its accelerometer reads ±5 m/s² along body x in
    // turn, 0.47 rad of tilt either way, with no rotation for the gyro to see.
    let shaken = |k: usize| {
        let mut s = still(Vector3::zeros());
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
        let sideways = if k % 2 == 0 { 5.0 } else { -5.0 };
        s.accel = r.inverse() * Vector3::new(sideways, 0.0, 9.81);
        s
    };
    let truth = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let mut aligned = Ahrs::new(AhrsGains::default());
    let first = aligned.update(&shaken(0), 0.01).unwrap().angle_to(&truth);
    for k in 1..=50 {
        aligned.update(&shaken(k), 0.01).unwrap();
    }
    let off = aligned.orientation().unwrap().angle_to(&truth);
    // Measured 0.028 rad: the 51 readings' mean is 0.1 m/s² to one side.
    assert!(off < 0.04, "aligned {off} rad off after 0.5 s");
    assert!(first > 0.2, "the first sample alone is {first} rad off");
}

#[test]
fn the_alignment_follows_a_turn_it_averages_over() {
    // The IMU turns at 0.4 rad/s about a tilted axis through the alignment and on:
    // each reading is the still one of its own attitude, so the mean in the first
    // sample's frame is exact only if the gyro carries every reading back correctly.
    let axis = nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8));
    let rate_rad_s = 0.4;
    let start = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let attitude = |t: f64| start * UnitQuaternion::from_axis_angle(&axis, rate_rad_s * t);
    let sample = |t: f64| {
        let r = attitude(t);
        ImuSample {
            gyro: axis.into_inner() * rate_rad_s,
            accel: r.inverse() * Vector3::new(0.0, 0.0, 9.81),
            mag: r.inverse() * Vector3::new(0.0, 24.9, -39.9),
        }
    };
    let mut ahrs = Ahrs::new(AhrsGains::default());
    // Through the start's running means (accel_tau_s) and on.
    for k in 0..=500 {
        let t = k as f64 * 0.01;
        let q = ahrs.update(&sample(t), 0.01).unwrap();
        let off = q.angle_to(&attitude(t));
        // The means are taken in the gyro's frame: exact if it carries each reading
        // back correctly.
        assert!(off < 1e-9, "{off} rad off at t = {t} s");
    }
}

/// The tilt error of a filter fed `samples` (at 100 Hz) of an IMU held still at
/// [`still`]'s attitude, after the last one.
fn tilt_after(gains: AhrsGains, samples: impl Iterator<Item = ImuSample>) -> f64 {
    let truth = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let mut ahrs = Ahrs::new(gains);
    let mut q = UnitQuaternion::identity();
    for s in samples {
        q = ahrs.update(&s, 0.01).unwrap();
    }
    (q.inverse() * Vector3::z()).angle(&(truth.inverse() * Vector3::z()))
}

/// The largest tilt error of a filter fed `samples` (at 100 Hz) of an IMU held still
/// at [`still`]'s attitude.
fn worst_tilt(gains: AhrsGains, samples: impl Iterator<Item = ImuSample>) -> f64 {
    let truth = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let mut ahrs = Ahrs::new(gains);
    samples
        .map(|s| {
            let q = ahrs.update(&s, 0.01).unwrap();
            (q.inverse() * Vector3::z()).angle(&(truth.inverse() * Vector3::z()))
        })
        .fold(0.0, f64::max)
}

/// [`still`] with the specific force `f_earth` (earth frame) in place of gravity's.
fn still_with(f_earth: Vector3<f64>) -> ImuSample {
    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    ImuSample {
        accel: r.inverse() * f_earth,
        ..still(Vector3::zeros())
    }
}

#[test]
fn a_back_and_forth_translation_is_not_taken_for_gravity() {
    // 5 s still, then 10 s of ±5 m/s² along earth x at 1 Hz (a hand moved briskly
    // sideways, no rotation): the low pass in the gyro's frame averages it out.
    let run = |gains: AhrsGains| {
        let g = Vector3::new(0.0, 0.0, 9.81);
        let samples = (0..1500).map(move |k| {
            let t = k as f64 * 0.01;
            let push = if t < 5.0 {
                0.0
            } else {
                5.0 * (std::f64::consts::TAU * t).sin()
            };
            still_with(g + Vector3::new(push, 0.0, 0.0))
        });
        worst_tilt(gains, samples)
    };
    let d = AhrsGains::default();
    let low_passed = run(d);
    let textbook = run(AhrsGains::plain(d.k_p, d.k_i, d.k_m));
    eprintln!("worst tilt: {low_passed:.4} rad low-passed, {textbook:.4} rad textbook");
    // Measured 0.026 rad (the first swing, before the low pass's two stages average
    // it) and 0.063 rad.
    assert!(low_passed < 0.035, "low-passed: {low_passed} rad");
    assert!(textbook > 2.0 * low_passed, "textbook: {textbook} rad");
}

#[test]
fn a_vibration_on_an_arc_does_not_bias_the_tilt() {
    // ±3 m/s² sideways with ∓1 m/s² up, alternating sample by sample, as a hand
    // swinging on an arc: the readings' mean is gravity, but their directions'
    // mean leans to the +3 side (it is the shorter reading).
    let run = |gains: AhrsGains| {
        let samples = (0..1000).map(|k| {
            let s = if k % 2 == 0 { 1.0 } else { -1.0 };
            still_with(Vector3::new(3.0 * s, 0.0, 9.81 - s))
        });
        tilt_after(gains, samples)
    };
    let d = AhrsGains::default();
    let low_passed = run(d);
    let textbook = run(AhrsGains::plain(d.k_p, d.k_i, d.k_m));
    eprintln!("tilt bias: {low_passed:.4} rad low-passed, {textbook:.4} rad textbook");
    // The low pass averages the readings, not their directions.
    assert!(low_passed < 0.005, "low-passed: {low_passed} rad");
    assert!(textbook > 0.01, "textbook: {textbook} rad");
}
