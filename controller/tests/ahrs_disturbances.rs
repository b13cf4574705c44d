//! The AHRS under the disturbances of a steel pergola and a working hand, on
//! synthetic data: an IMU turning smoothly about all three axes (as a forearm does,
//! up to ~40 °/s), read by a noiseless gyro and accelerometer and a magnetometer in
//! the earth field (47 µT, 58° dip) plus a disturbance from t = 20 s:
//!
//! * a field step of +30 % in norm (a horizontal 39 µT added: the heading it points
//!   to turns 57°), for 15 s;
//! * a dip change of 20° (58° → 38°, the same norm, its heading 25° off), for 15 s;
//! * a 2 s magnet pass (a horizontal 212 µT at its peak, raised cosine);
//! * a 5 g tap (49 m/s² sideways for 20 ms, then a 30 Hz ring for 0.2 s).
//!
//! Each test bounds the heading and tilt error during and after the disturbance, and
//! runs the same data with the rejection switched off (norm and dip tolerances
//! infinite; for the tap, a low pass of 20 ms, which trusts each reading) to show the
//! bound would be missed. Bounds: measured with a margin (numbers in each test).

use nalgebra::{UnitQuaternion, Vector3};
use vinebench_controller::ahrs::{Ahrs, AhrsGains, ImuSample};

const DT: f64 = 0.01;
const DURATION_S: f64 = 60.0;
const START_S: f64 = 20.0;

/// The earth field, µT (east, north, up).
fn earth_field() -> Vector3<f64> {
    let dip = 58f64.to_radians();
    47.0 * Vector3::new(0.0, dip.cos(), -dip.sin())
}

/// The IMU's true attitude (body → earth) at `t_s`: still for 2 s, then smooth turns.
fn attitude(t_s: f64) -> UnitQuaternion<f64> {
    let s = (t_s - 2.0).max(0.0);
    let ramp = (s / 2.0).min(1.0);
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), ramp * 0.8 * (0.41 * s).sin())
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3 + ramp * 0.4 * (0.67 * s).sin())
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), ramp * 0.3 * (0.93 * s).sin())
}

/// A disturbance: the field added (earth frame, µT) and the specific force added
/// (body frame, m/s²) at `t_s`.
type Disturbance = fn(f64) -> (Vector3<f64>, Vector3<f64>);

fn sample(t_s: f64, disturbance: Disturbance) -> ImuSample {
    let r = attitude(t_s);
    // The body rate over the interval that ends here (the filter integrates each
    // sample over its own), from the attitude.
    let gyro = (attitude(t_s - DT).inverse() * r).scaled_axis() / DT;
    let (field, force) = disturbance(t_s);
    ImuSample {
        gyro,
        accel: r.inverse() * Vector3::new(0.0, 0.0, 9.81) + force,
        mag: r.inverse() * (earth_field() + field),
    }
}

/// Largest heading and tilt errors (rad) during [START_S, START_S + during_s) and
/// after it, to the end.
#[derive(Debug, Clone, Copy)]
struct Errors {
    heading_during: f64,
    tilt_during: f64,
    heading_after: f64,
    tilt_after: f64,
    /// The fraction of the samples during it that the filter found disturbed.
    flagged_during: f64,
}

/// Heading and tilt parts of the error between an estimate and the truth (BROAD's
/// definitions: the error rotation in the earth frame, split about up).
fn heading_and_tilt(estimate: &UnitQuaternion<f64>, truth: &UnitQuaternion<f64>) -> (f64, f64) {
    let d = estimate * truth.inverse();
    let (w, z) = (d.w.abs(), if d.w < 0.0 { -d.k } else { d.k });
    let heading = 2.0 * (z / w).atan().abs();
    let tilt = 2.0 * (w * w + z * z).sqrt().min(1.0).acos();
    (heading, tilt)
}

fn run(gains: AhrsGains, disturbance: Disturbance, during_s: f64) -> Errors {
    let mut ahrs = Ahrs::new(gains);
    let mut e = Errors {
        heading_during: 0.0,
        tilt_during: 0.0,
        heading_after: 0.0,
        tilt_after: 0.0,
        flagged_during: 0.0,
    };
    let mut during = 0;
    let steps = (DURATION_S / DT).round() as usize;
    for k in 0..=steps {
        let t = k as f64 * DT;
        let q = ahrs.update(&sample(t, disturbance), DT).unwrap();
        // The error at the start of the disturbance is the undisturbed filter's: count
        // what it adds from there.
        if t < START_S {
            continue;
        }
        let (heading, tilt) = heading_and_tilt(&q, &attitude(t));
        if t < START_S + during_s {
            during += 1;
            e.flagged_during += f64::from(u8::from(ahrs.field_disturbed()));
            e.heading_during = e.heading_during.max(heading);
            e.tilt_during = e.tilt_during.max(tilt);
        } else {
            e.heading_after = e.heading_after.max(heading);
            e.tilt_after = e.tilt_after.max(tilt);
        }
    }
    e.flagged_during /= f64::from(during.max(1));
    eprintln!(
        "heading {:.2}° / tilt {:.2}° during, heading {:.2}° / tilt {:.2}° after",
        e.heading_during.to_degrees(),
        e.tilt_during.to_degrees(),
        e.heading_after.to_degrees(),
        e.tilt_after.to_degrees()
    );
    e
}

/// The default filter with its magnetic rejection switched off.
fn no_rejection() -> AhrsGains {
    AhrsGains {
        mag_norm_tolerance: 1e9,
        mag_dip_tolerance_rad: 1e9,
        ..AhrsGains::default()
    }
}

fn in_window(t_s: f64, length_s: f64) -> bool {
    (START_S..START_S + length_s).contains(&t_s)
}

fn field_step(t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
    // |b + d| = 1.3 |b| with d ⟂ b: d = √0.69 · 47 µT, east.
    let d = Vector3::new(0.69f64.sqrt() * 47.0, 0.0, 0.0);
    let on = in_window(t_s, 15.0);
    (if on { d } else { Vector3::zeros() }, Vector3::zeros())
}

fn dip_change(t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (dip, heading) = (38f64.to_radians(), 25f64.to_radians());
    let turned = 47.0
        * Vector3::new(
            dip.cos() * heading.sin(),
            dip.cos() * heading.cos(),
            -dip.sin(),
        );
    let on = in_window(t_s, 15.0);
    (
        if on {
            turned - earth_field()
        } else {
            Vector3::zeros()
        },
        Vector3::zeros(),
    )
}

fn magnet_pass(t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
    let bump = if in_window(t_s, 2.0) {
        0.5 * (1.0 - (std::f64::consts::PI * (t_s - START_S)).cos())
    } else {
        0.0
    };
    (Vector3::new(150.0, -150.0, 0.0) * bump, Vector3::zeros())
}

fn tap(t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
    let s = t_s - START_S;
    let force = if (0.0..0.02).contains(&s) {
        Vector3::new(5.0 * 9.81, 0.0, 0.0)
    } else if (0.02..0.22).contains(&s) {
        // The ring after the knock, decaying.
        Vector3::new(0.0, 20.0, 10.0)
            * (2.0 * std::f64::consts::PI * 30.0 * s).sin()
            * (-s / 0.05).exp()
    } else {
        Vector3::zeros()
    };
    (Vector3::zeros(), force)
}

#[test]
fn a_field_step_of_30_percent_is_rejected() {
    let e = run(AhrsGains::default(), field_step, 15.0);
    // Measured 1.22° heading / 0.16° tilt during, 1.21° / 0.17° after (the filter's own
    // error on this motion: the same without the step); no rejection: 36.4° heading.
    assert!(e.heading_during.to_degrees() < 2.0, "{e:?}");
    assert!(e.heading_after.to_degrees() < 2.0, "{e:?}");
    assert!(
        e.tilt_during.to_degrees() < 1.0 && e.tilt_after.to_degrees() < 1.0,
        "{e:?}"
    );
    assert!(e.flagged_during > 0.95, "{e:?}");
    let off = run(no_rejection(), field_step, 15.0);
    assert!(off.heading_during.to_degrees() > 10.0, "{off:?}");
}

#[test]
fn a_dip_change_of_20_degrees_is_rejected() {
    let e = run(AhrsGains::default(), dip_change, 15.0);
    // Measured 1.22° / 0.16° during, 1.21° / 0.17° after; no rejection: 15.5° heading.
    assert!(e.heading_during.to_degrees() < 2.0, "{e:?}");
    assert!(e.heading_after.to_degrees() < 2.0, "{e:?}");
    assert!(
        e.tilt_during.to_degrees() < 1.0 && e.tilt_after.to_degrees() < 1.0,
        "{e:?}"
    );
    assert!(e.flagged_during > 0.95, "{e:?}");
    let off = run(no_rejection(), dip_change, 15.0);
    assert!(off.heading_during.to_degrees() > 10.0, "{off:?}");
}

#[test]
fn a_two_second_magnet_pass_is_rejected() {
    let e = run(AhrsGains::default(), magnet_pass, 2.0);
    // Measured 1.07° / 0.15° during, 1.06° / 0.16° after; no rejection: 11.9° heading
    // after.
    assert!(e.heading_during.to_degrees() < 2.0, "{e:?}");
    assert!(e.heading_after.to_degrees() < 2.0, "{e:?}");
    assert!(
        e.tilt_during.to_degrees() < 1.0 && e.tilt_after.to_degrees() < 1.0,
        "{e:?}"
    );
    let off = run(no_rejection(), magnet_pass, 2.0);
    assert!(off.heading_after.to_degrees() > 2.0, "{off:?}");
}

#[test]
fn a_5_g_tap_tilts_the_estimate_little() {
    let e = run(AhrsGains::default(), tap, 1.0);
    // Measured 1.97° tilt in the tap's second, 2.12° at most after it (the low pass
    // takes in the knock's 0.65 m/s² and lets it out over its 3 s), heading 0.37° /
    // 0.54°; each reading trusted: 16.4° of tilt.
    assert!(e.tilt_during.to_degrees() < 3.0, "{e:?}");
    assert!(e.tilt_after.to_degrees() < 3.0, "{e:?}");
    assert!(
        e.heading_during.to_degrees() < 2.0 && e.heading_after.to_degrees() < 2.0,
        "{e:?}"
    );
    // The low pass switched off: each reading trusted as it comes.
    let trusting = run(
        AhrsGains {
            accel_tau_s: 0.02,
            ..AhrsGains::default()
        },
        tap,
        1.0,
    );
    assert!(trusting.tilt_during.to_degrees() > 6.0, "{trusting:?}");
}
