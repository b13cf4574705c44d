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
