//! The reachability map: bunch positions swept over a grid in front of the robot, and
//! for each the on-board workspace check ([`ArmWorkspace`], the supervisor's own) asked
//! for the three harvest poses exactly as the supervisor asks it.
//!
//! A cell is a bunch's cut point on its stem, in the base frame B. The supervisor
//! takes the cut point to lie `peduncle_above_cluster_m` above the head camera's bunch
//! estimate and checks the view pose there when it picks the bunch; once the wrist
//! camera has found the cut point it checks the pre-grasp pose and the cut point
//! there. Both points are the cell's point here. The arm is seen from the profile's
//! initial posture (the supervisor asks from the arm's posture at that moment, which
//! is its starting pose when it picks a bunch).

use std::fmt::Write as _;
use std::str::FromStr;

use nalgebra::{DVector, Isometry3, Vector3};
use rayon::prelude::*;
use vinebench_controller::messages::HarvestPose;
use vinebench_controller::model::RobotModel;
use vinebench_controller::onboard::ArmWorkspace;
use vinebench_controller::supervisor::{SupervisorConfig, Workspace};

/// One axis of the grid: `from:to:step`, m (both ends included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steps {
    /// First value, m.
    pub from_m: f64,
    /// Last value, m (included when the steps land on it).
    pub to_m: f64,
    /// Step, m (positive).
    pub step_m: f64,
}

impl Steps {
    /// The values, `from` first.
    pub fn values(&self) -> Vec<f64> {
        // Round-off must not drop the last value: 0.2 + 20 × 0.05 is 1.2000000000000002.
        let n = ((self.to_m - self.from_m) / self.step_m + 1e-9).floor() as usize;
        (0..=n)
            .map(|i| {
                let v = self.from_m + i as f64 * self.step_m;
                (v * 1e9).round() / 1e9
            })
            .collect()
    }
}

impl FromStr for Steps {
    type Err = String;

    /// `FROM:TO:STEP` (m) or a single value.
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(':').collect();
        let number = |t: &str| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    format!("`{t}` is not a number (expected FROM:TO:STEP in m, e.g. 0.2:1.2:0.05)")
                })
        };
        let steps = match parts.as_slice() {
            [one] => {
                let v = number(one)?;
                Self {
                    from_m: v,
                    to_m: v,
                    step_m: 1.0,
                }
            }
            [a, b, c] => Self {
                from_m: number(a)?,
                to_m: number(b)?,
                step_m: number(c)?,
            },
            _ => {
                return Err(format!(
                    "`{s}`: expected FROM:TO:STEP in m (e.g. 0.2:1.2:0.05) or one value"
                ))
            }
        };
        if steps.step_m <= 0.0 {
            return Err(format!("`{s}`: the step must be positive"));
        }
        if steps.to_m < steps.from_m {
            return Err(format!("`{s}`: TO must not be below FROM"));
        }
        if (steps.to_m - steps.from_m) / steps.step_m > 1000.0 {
            return Err(format!("`{s}`: more than 1000 values; take a larger step"));
        }
        Ok(steps)
    }
}

impl std::fmt::Display for Steps {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.from_m, self.to_m, self.step_m)
    }
}

/// The grid of bunch positions (cut points) in B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Forward, m.
    pub x: Steps,
    /// Left, m.
    pub y: Steps,
    /// Heights above the base frame's origin, m: one panel each.
    pub z: Steps,
}

impl Default for Grid {
    /// x 0.2–1.2 m and y −0.8–0.8 m every 10 cm, at heights 0.8–1.6 m every 20 cm: in
    /// front of the robot, from below a low pergola (TIAGo's bunches, 1.2 m) to a high
    /// one (vinebench's, 1.6 m); 935 cells, a few seconds.
    fn default() -> Self {
        Self {
            x: Steps {
                from_m: 0.2,
                to_m: 1.2,
                step_m: 0.1,
            },
            y: Steps {
                from_m: -0.8,
                to_m: 0.8,
                step_m: 0.1,
            },
            z: Steps {
                from_m: 0.8,
                to_m: 1.6,
                step_m: 0.2,
            },
        }
    }
}

impl Grid {
    /// Every cell's point, height by height, then x, then y.
    pub fn points(&self) -> Vec<Vector3<f64>> {
        let (xs, ys) = (self.x.values(), self.y.values());
        let mut points = Vec::with_capacity(xs.len() * ys.len() * self.z.values().len());
        for z in self.z.values() {
            for &x in &xs {
                for &y in &ys {
                    points.push(Vector3::new(x, y, z));
                }
            }
        }
        points
    }
}

/// One cell: its point (B) and which harvest poses the workspace check accepts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// The cut point, B, m.
    pub point_m: Vector3<f64>,
    /// The view pose is reachable.
    pub view: bool,
    /// The pre-grasp pose is reachable.
    pub pre_grasp: bool,
    /// The cut point is reachable.
    pub cut: bool,
}

impl Cell {
    /// All three: the supervisor would harvest a bunch here.
    pub fn all(&self) -> bool {
        self.view && self.pre_grasp && self.cut
    }

    /// Which of the three (view, pre-grasp, cut).
    pub fn which(&self) -> [bool; 3] {
        [self.view, self.pre_grasp, self.cut]
    }
}

/// The three harvest poses (B) of a bunch whose cut point is `cut_point_m`, as the
/// supervisor computes them: each `back_m` before its point along the approach axis,
/// in the harvest orientation. The view pose's point is the supervisor's estimate of
/// the cut point, which is the cut point here.
pub fn harvest_poses(
    supervisor: &SupervisorConfig,
    cut_point_m: Vector3<f64>,
) -> [(HarvestPose, Isometry3<f64>); 3] {
    HarvestPose::ALL.map(|pose| {
        (
            pose,
            supervisor.harvest_pose(cut_point_m, supervisor.back_m(pose)),
        )
    })
}

/// What the workspace check says of a bunch at `cut_point_m` with the arm at `q`.
pub fn check_cell(
    model: &RobotModel,
    q: &DVector<f64>,
    supervisor: &SupervisorConfig,
    cut_point_m: Vector3<f64>,
) -> Cell {
    let workspace = ArmWorkspace::new(model, q, supervisor.reach_tolerance);
    let [view, pre_grasp, cut] =
        harvest_poses(supervisor, cut_point_m).map(|(_, pose)| workspace.reachable(&pose));
    Cell {
        point_m: cut_point_m,
        view,
        pre_grasp,
        cut,
    }
}

/// The reachability of every cell of a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachMap {
    /// The grid swept.
    pub grid: Grid,
    /// Every cell, in [`Grid::points`]' order.
    pub cells: Vec<Cell>,
}

/// Where all three poses are reachable at one height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// The height, m.
    pub z_m: f64,
    /// Cells where all three are reachable.
    pub cells: usize,
    /// Cells at this height.
    pub of: usize,
    /// Their x range and y range, m (None without such a cell).
    pub x_m: Option<(f64, f64)>,
    /// ...
    pub y_m: Option<(f64, f64)>,
}

impl ReachMap {
    /// Sweeps `grid` with the arm at `q` (on every core).
    pub fn sweep(
        model: &RobotModel,
        q: &DVector<f64>,
        supervisor: &SupervisorConfig,
        grid: &Grid,
    ) -> Self {
        let cells = grid
            .points()
            .into_par_iter()
            .map(|p| check_cell(model, q, supervisor, p))
            .collect();
        Self { grid: *grid, cells }
    }

    /// The heights, with their cells.
    pub fn by_height(&self) -> Vec<(f64, Vec<&Cell>)> {
        self.grid
            .z
            .values()
            .into_iter()
            .map(|z| {
                let cells = self
                    .cells
                    .iter()
                    .filter(|c| (c.point_m.z - z).abs() < 1e-9)
                    .collect();
                (z, cells)
            })
            .collect()
    }

    /// Where all three are reachable, per height.
    pub fn regions(&self) -> Vec<Region> {
        let span = |v: &mut dyn Iterator<Item = f64>| {
            v.fold(None, |r: Option<(f64, f64)>, x| {
                Some(r.map_or((x, x), |(lo, hi)| (lo.min(x), hi.max(x))))
            })
        };
        self.by_height()
            .into_iter()
            .map(|(z_m, cells)| {
                let all: Vec<&&Cell> = cells.iter().filter(|c| c.all()).collect();
                Region {
                    z_m,
                    cells: all.len(),
                    of: cells.len(),
                    x_m: span(&mut all.iter().map(|c| c.point_m.x)),
                    y_m: span(&mut all.iter().map(|c| c.point_m.y)),
                }
            })
            .collect()
    }

    /// Cells where any of the three is reachable.
    pub fn any_reachable(&self) -> usize {
        self.cells
            .iter()
            .filter(|c| c.view || c.pre_grasp || c.cut)
            .count()
    }

    /// The CSV: `x_m,y_m,z_m,view,pre_grasp,cut`, one row per cell (1 reachable, 0 not).
    pub fn csv(&self) -> String {
        let mut out = String::from("x_m,y_m,z_m,view,pre_grasp,cut\n");
        for c in &self.cells {
            let b = |v: bool| u8::from(v);
            let _ = writeln!(
                out,
                "{},{},{},{},{},{}",
                c.point_m.x,
                c.point_m.y,
                c.point_m.z,
                b(c.view),
                b(c.pre_grasp),
                b(c.cut)
            );
        }
        out
    }

    /// The region where all three are reachable, height by height, as text.
    pub fn region_text(&self) -> String {
        let mut out = String::new();
        for r in self.regions() {
            match (r.x_m, r.y_m) {
                (Some((x0, x1)), Some((y0, y1))) => {
                    let _ = writeln!(
                        out,
                        "  z = {:.2} m: all three reachable at x {x0:.2} … {x1:.2} m, y {y0:.2} … {y1:.2} m ({} of {} cells)",
                        r.z_m, r.cells, r.of
                    );
                }
                _ => {
                    let _ = writeln!(
                        out,
                        "  z = {:.2} m: nowhere all three reachable (0 of {} cells)",
                        r.z_m, r.of
                    );
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_parse_and_keep_their_last_value() {
        let s: Steps = "0.2:1.2:0.05".parse().unwrap();
        let v = s.values();
        assert_eq!(v.len(), 21);
        assert_eq!(v[20], 1.2);
        assert_eq!("1.25".parse::<Steps>().unwrap().values(), vec![1.25]);
        for bad in ["1:0:0.1", "0:1:0", "0:1", "a:1:0.1", "0:1:-1", "0:100:0.01"] {
            assert!(bad.parse::<Steps>().is_err(), "{bad}");
        }
    }

    #[test]
    fn regions_span_the_cells_where_all_three_are_reachable() {
        let grid = Grid {
            x: "0:0.2:0.1".parse().unwrap(),
            y: "0:0.1:0.1".parse().unwrap(),
            z: "1".parse().unwrap(),
        };
        let cells = grid
            .points()
            .into_iter()
            .map(|p| Cell {
                point_m: p,
                view: p.x > 0.05,
                pre_grasp: true,
                cut: p.y < 0.05,
            })
            .collect();
        let map = ReachMap { grid, cells };
        let r = map.regions();
        assert_eq!(r.len(), 1);
        assert_eq!((r[0].cells, r[0].of), (2, 6));
        assert_eq!(r[0].x_m, Some((0.1, 0.2)));
        assert_eq!(r[0].y_m, Some((0.0, 0.0)));
        assert!(map.csv().contains("\n0.1,0,1,1,1,1\n"), "{}", map.csv());
    }
}
