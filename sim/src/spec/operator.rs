//! How the synthetic operator's hand pulls the tool while hand-guiding (part of the
//! operator's configuration); the hand itself is `world::hand`.

/// How the operator's hand pulls (human-like defaults).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HandParams {
    /// Spring toward the target, N/m (default 300).
    pub stiffness_n_m: f64,
    /// Damping, N·s/m (default 40).
    pub damping_ns_m: f64,
    /// Largest force, N (default 30).
    pub max_force_n: f64,
    /// Reaction lag of the applied force and torque, s (default 0.1).
    pub lag_s: f64,
    /// Spring turning the tool's up axis to the vertical, N·m/rad (default 6; 0: the
    /// hand does not turn the tool, and lets go of it whatever its tilt).
    pub turn_stiffness_nm_rad: f64,
    /// Damping of the tool's turning, N·m·s/rad (default 0.5).
    pub turn_damping_nms_rad: f64,
    /// Largest torque of the wrist, N·m (default 4: a comfortable grip, well under
    /// the 8–10 N·m a wrist can give).
    pub max_torque_nm: f64,
    /// A person stops pushing one way after this long without the tool moving, s
    /// (default 5: a few seconds of a firm push, then they conclude it is stuck).
    pub stuck_s: f64,
    /// The tool counts as moving once it is this far from where it was, m (default
    /// 0.01: what a person sees of a tool in their hand).
    pub stuck_m: f64,
    /// ... or turned this much, rad (default 0.05).
    pub stuck_rad: f64,
    /// How far aside the via point of another try lies, m (default 0.10).
    pub detour_m: f64,
    /// Other tries per hand-guiding episode before the person lets go (default 1).
    pub max_detours: u32,
}

impl Default for HandParams {
    fn default() -> Self {
        Self {
            stiffness_n_m: 300.0,
            damping_ns_m: 40.0,
            max_force_n: 30.0,
            lag_s: 0.1,
            turn_stiffness_nm_rad: 6.0,
            turn_damping_nms_rad: 0.5,
            max_torque_nm: 4.0,
            stuck_s: 5.0,
            stuck_m: 0.01,
            stuck_rad: 0.05,
            detour_m: 0.10,
            max_detours: 1,
        }
    }
}

impl HandParams {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), vinebench_controller::params::ParamError> {
        let mut c = vinebench_controller::params::Checker::new();
        c.positive("stiffness_n_m", self.stiffness_n_m);
        c.non_negative("damping_ns_m", self.damping_ns_m);
        c.positive("max_force_n", self.max_force_n);
        c.non_negative("lag_s", self.lag_s);
        c.non_negative("turn_stiffness_nm_rad", self.turn_stiffness_nm_rad);
        c.non_negative("turn_damping_nms_rad", self.turn_damping_nms_rad);
        c.non_negative("max_torque_nm", self.max_torque_nm);
        c.positive("stuck_s", self.stuck_s);
        c.positive("stuck_m", self.stuck_m);
        c.positive("stuck_rad", self.stuck_rad);
        c.positive("detour_m", self.detour_m);
        c.finish()
    }
}
