//! Leaving a bunch: a harvest pose out of the arm's reach, a bunch given up.

use nalgebra::{Isometry3, Vector3};

use super::machine::Machine;
use super::state::State;
use super::{Observation, Workspace};
use crate::messages::{EventKind, GiveUp, HarvestPose, Unreachable};

impl Machine {
    /// Whether the poses of a harvest at `cut` still ahead are reachable — the view pose
    /// (when `with_view`), the pre-grasp pose and the cut point; if not, the bunch is
    /// said to be out of reach and given up.
    pub(super) fn check_reach(
        &mut self,
        obs: &Observation,
        cut: Vector3<f64>,
        with_view: bool,
        workspace: &dyn Workspace,
    ) -> bool {
        let Some(unreachable) = HarvestPose::ALL
            .into_iter()
            .skip(usize::from(!with_view))
            .find_map(|p| self.unreachable(cut, p, workspace))
        else {
            return true;
        };
        let bunch = self
            .target
            .as_ref()
            .map(|t| t.detection.bunch.to_string())
            .unwrap_or_default();
        let why = GiveUp::OutOfReach(unreachable);
        self.say(&format!("Bunch {bunch} is out of reach."), &why.summary());
        self.give_up(&obs.x_be, why);
        false
    }

    /// The harvest pose `pose` of a harvest at `cut`, when the arm cannot reach it.
    fn unreachable(
        &self,
        cut: Vector3<f64>,
        pose: HarvestPose,
        workspace: &dyn Workspace,
    ) -> Option<Unreachable> {
        let target = self.config.harvest_pose(cut, self.config.back_m(pose));
        let shortfall = workspace.check(&target).err()?;
        Some(Unreachable {
            pose,
            position_b: target.translation.vector,
            shortfall,
        })
    }

    /// Gives the target up: said, recorded (the event's reason is `why` with its
    /// numbers; the transitions give its summary), the gripper opened, and back to the
    /// starting pose before looking for the next bunch (from there the head camera sees
    /// the row).
    pub(super) fn give_up(&mut self, x_be: &Isometry3<f64>, why: GiveUp) {
        let reason = why.summary();
        if let Some(t) = self.target.take() {
            self.done_bunches.push(t.detection.bunch);
            let text = why.to_string();
            self.event(EventKind::GaveUp(t.detection.bunch, why), text);
        }
        self.gaze = None;
        self.release_tool = true;
        let home = self.home.unwrap_or(*x_be);
        let motion = self.move_to(x_be, home);
        self.enter(State::Retreat(motion), &reason, &reason);
    }
}
