//! Bad parameters are errors that name the parameter, never a panic or a silently
//! unsafe controller (γ·Ts > 1 would let the CBF overshoot a joint limit).

mod common;

use common::right_arm;
use vinebench_controller::tasks::admittance::{AdmittanceGains, AdmittanceTask};
use vinebench_controller::tasks::camera_centering::CameraCenteringTask;
use vinebench_controller::tasks::joint_limits::JointLimitBox;
use vinebench_controller::tasks::teleoperation::TeleopPositionTask;
use vinebench_controller::tick::{ArmController, ControllerConfig};

fn message<T>(r: vinebench_controller::Result<T>) -> String {
    match r {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_parameters_name_themselves() {
    let model = right_arm();
    assert!(message(JointLimitBox::new(&model, 150.0, 0.01, 1e-3)).contains("gamma"));
    assert!(message(JointLimitBox::new(&model, 20.0, 0.0, 1e-3)).contains("ts_s"));
    assert!(message(JointLimitBox::new(&model, 20.0, 0.01, -1.0)).contains("margin"));
    let negative = AdmittanceGains {
        k_d: [253.0, -1.0, 253.0, 27.0, 27.0, 27.0],
        ..AdmittanceGains::PAPER
    };
    assert!(message(AdmittanceTask::new(negative)).contains("k_d"));
    let nan = AdmittanceGains {
        k_m: [f64::NAN; 6],
        ..AdmittanceGains::PAPER
    };
    assert!(message(AdmittanceTask::new(nan)).contains("k_m"));
    assert!(message(TeleopPositionTask::new(f64::NAN, 0.2, 1.0)).contains("teleoperation gain"));
    assert!(message(CameraCenteringTask::new(
        &model,
        "left_wrist_camera",
        1.0,
        1.0
    ))
    .contains("left_wrist_camera"));
    let config = ControllerConfig {
        cbf_gamma: 1000.0,
        ..ControllerConfig::default()
    };
    assert!(message(ArmController::new(model, &config)).contains("gamma"));
}

/// Each parameter struct's `validate()` names the key at fault, with the struct's path
/// in front once nested; defaults are valid.
#[test]
fn validation_names_the_key() {
    use vinebench_controller::onboard::EstimatorConfig;
    use vinebench_controller::params::Checker;
    use vinebench_controller::supervisor::SupervisorConfig;
    assert_eq!(ControllerConfig::default().validate(), Ok(()));
    assert_eq!(SupervisorConfig::default().validate(), Ok(()));
    assert_eq!(EstimatorConfig::default().validate(), Ok(()));
    let key = |r: Result<(), vinebench_controller::params::ParamError>| r.unwrap_err().key;
    let mut c = ControllerConfig::default();
    c.gains.k_d[2] = -5.0;
    assert_eq!(key(c.validate()), "gains.k_d");
    let c = ControllerConfig {
        cbf_gamma: 200.0, // γ·Ts = 2
        ..ControllerConfig::default()
    };
    assert_eq!(key(c.validate()), "cbf_gamma");
    let mut c = ControllerConfig::default();
    c.hqp.max_iterations = 0;
    assert_eq!(key(c.validate()), "hqp.max_iterations");
    let c = ControllerConfig {
        teleop_max_speed_m_s: f64::NAN,
        ..ControllerConfig::default()
    };
    assert_eq!(key(c.validate()), "teleop_max_speed_m_s");
    for (field, set) in [
        (
            "max_queries",
            (|s: &mut SupervisorConfig| s.max_queries = 0) as fn(&mut SupervisorConfig),
        ),
        ("release_s", |s| s.release_s = 0.0),
        ("min_segment_s", |s| s.min_segment_s = -1.0),
        ("lift_m", |s| s.lift_m = -0.1),
        ("open_gripper_wait_s", |s| {
            s.open_gripper_wait_s = f64::INFINITY
        }),
    ] {
        let mut s = SupervisorConfig::default();
        set(&mut s);
        assert_eq!(key(s.validate()), field);
    }
    let e = EstimatorConfig {
        calibration_s: -0.5,
        ..EstimatorConfig::default()
    };
    assert_eq!(key(e.validate()), "calibration_s");
    // Nesting prefixes the path; the first failure wins.
    let mut checker = Checker::new();
    checker.positive("first", 1.0);
    checker.nested("controller", c_with_bad_margin().validate());
    checker.positive("later", -1.0);
    let err = checker.finish().unwrap_err();
    assert_eq!(err.key, "controller.limit_margin");
    assert!(
        err.to_string()
            .starts_with("key `controller.limit_margin`: "),
        "{err}"
    );
    let mut checker = Checker::new();
    checker.finite("v", &[1.0, f64::NAN]);
    assert_eq!(checker.finish().unwrap_err().key, "v[1]");
    let mut checker = Checker::new();
    checker.within("f", 1.5, 0.0, 1.0);
    checker.at_least("n", 3, 1);
    assert_eq!(checker.finish().unwrap_err().key, "f");
    // The bounds themselves are inside; one step out is not.
    let mut checker = Checker::new();
    checker.within("lo", 0.0, 0.0, 1.0);
    checker.within("mid", 0.5, 0.0, 1.0);
    checker.within("hi", 1.0, 0.0, 1.0);
    checker.at_least("n", 1, 1);
    checker.positive_all("v", &[1.0, 2.0]);
    assert_eq!(checker.finish(), Ok(()));
    for (key, check) in [
        (
            "below",
            (|c: &mut Checker| c.within("below", -1e-9, 0.0, 1.0)) as fn(&mut Checker),
        ),
        ("count", |c| c.at_least("count", 0, 1)),
        ("v[1]", |c| c.positive_all("v", &[1.0, 0.0])),
    ] {
        let mut checker = Checker::new();
        check(&mut checker);
        assert_eq!(checker.finish().unwrap_err().key, key);
    }
}

fn c_with_bad_margin() -> ControllerConfig {
    ControllerConfig {
        limit_margin: -1e-3,
        ..ControllerConfig::default()
    }
}
