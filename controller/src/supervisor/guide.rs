//! HandGuide: the operator's contact on the tool, its release (back to A at
//! "close gripper"), and the stall of a contact that does not move the tool.

use nalgebra::Isometry3;

use super::machine::Machine;
use super::state::{Guiding, Motion, StallWindow, State, ToolWait};
use super::{GiveUp, Observation};

impl Machine {
    /// Hand-guide: once the wrench has stayed below threshold for `release_s` after a
    /// contact, A resumes at "close gripper"; no contact for `guide_timeout_s` gives up,
    /// and so does a contact that has not moved the tool for `guide_stall_s`.
    pub(super) fn hand_guide(&mut self, g: &mut Guiding, obs: &Observation) {
        let c = &self.config;
        let force_n = obs.wrench.fixed_rows::<3>(0).norm();
        let contact = force_n > c.contact_force_n
            || obs.wrench.fixed_rows::<3>(3).norm() > c.contact_torque_nm;
        let (release_s, guide_timeout_s) = (c.release_s, c.guide_timeout_s);
        if contact {
            g.last_contact_s = Some(self.now);
            if let Some(why) = self.stalled(g, &obs.x_be, force_n) {
                self.say(
                    "I cannot be guided there; I leave this bunch.",
                    &why.to_string(),
                );
                self.give_up(&obs.x_be, why);
                return;
            }
        }
        match g.last_contact_s {
            Some(t) if self.now - t >= release_s => {
                let wait = ToolWait {
                    motion: Motion::hold(&obs.x_be, self.now),
                    sent: false,
                };
                self.enter(
                    State::CloseGripper(wait),
                    &format!("no wrench above threshold for {release_s} s"),
                    "the operator let go at the cut point",
                );
            }
            None if self.now - g.since_s > guide_timeout_s => {
                self.say(
                    "Nobody guided me; I leave this bunch.",
                    "hand-guiding timed out",
                );
                let why = GiveUp::GuideTimeout {
                    timeout_s: guide_timeout_s,
                };
                self.give_up(&obs.x_be, why);
            }
            _ => {}
        }
    }

    /// A contact this tick (with `force_n`): why to give up, once the wrench has stayed
    /// above threshold for `guide_stall_s` while the TCP at `x_be` stayed within
    /// `guide_stall_m` and `guide_stall_rad` of where it was. Moving farther starts the
    /// count again from there; gaps in the contact shorter than `release_s` (longer ones
    /// end G) do not.
    fn stalled(&self, g: &mut Guiding, x_be: &Isometry3<f64>, force_n: f64) -> Option<GiveUp> {
        let c = &self.config;
        let now = self.now;
        let w = g.stall.get_or_insert_with(|| StallWindow::new(now, *x_be));
        let moved_m = (x_be.translation.vector - w.at.translation.vector).norm();
        let turned_rad = w.at.rotation.angle_to(&x_be.rotation);
        if moved_m > c.guide_stall_m || turned_rad > c.guide_stall_rad {
            *w = StallWindow::new(now, *x_be);
        } else {
            w.moved_m = w.moved_m.max(moved_m);
        }
        w.force_sum_n += force_n;
        w.ticks += 1;
        let held_s = now - w.since_s;
        (held_s >= c.guide_stall_s).then(|| GiveUp::GuideStalled {
            force_n: w.force_sum_n / f64::from(w.ticks),
            held_s,
            moved_m: w.moved_m,
        })
    }
}
