//! Low-priority posture task: pull every joint toward a nominal configuration, using
//! whatever redundancy the higher levels leave. Rows: `I q̇ = k (q_nom − q)`.

use nalgebra::{DMatrix, DVector};

use super::{require_positive, Task};
use crate::error::{ControllerError, Result};
use crate::hqp::Rows;
use crate::kinematics::Kinematics;

/// Joint-space posture regulation: n equality rows.
#[derive(Debug, Clone, PartialEq)]
pub struct PostureTask {
    nominal: DVector<f64>,
    gain: f64,
    weight: f64,
}

impl PostureTask {
    /// Pull toward `nominal` with gain `gain` (1/s) and slack weight `weight`.
    pub fn new(nominal: DVector<f64>, gain: f64, weight: f64) -> Result<Self> {
        if nominal.iter().any(|v| !v.is_finite()) {
            return Err(ControllerError::InvalidParameter {
                name: "posture nominal".into(),
                problem: "must be finite".into(),
            });
        }
        require_positive("posture", &[("gain", gain), ("weight", weight)])?;
        Ok(Self {
            nominal,
            gain,
            weight,
        })
    }
}

impl Task for PostureTask {
    type Input<'a> = ();

    fn dim(&self) -> usize {
        self.nominal.len()
    }

    fn update(&self, kinematics: &Kinematics, _: ()) -> Rows {
        let n = self.dim();
        let target = (&self.nominal - kinematics.q()) * self.gain;
        Rows::equality(
            DMatrix::identity(n, n),
            target,
            DVector::from_element(n, self.weight),
        )
    }
}
