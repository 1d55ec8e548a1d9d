//! Ring exits: through which gap a trajectory last leaves each ring.

use serde::{Deserialize, Serialize};

/// A circular ring wall: centre, centre-line radius and its exits as angular
/// intervals `[from, to]` in degrees (maze frame, y down; `to < from` wraps).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ring {
    pub center: [f64; 2],
    pub radius: f64,
    pub exits: Vec<[f64; 2]>,
}

fn norm_deg(a: f64) -> f64 {
    a.rem_euclid(360.0)
}

impl Ring {
    pub(crate) fn check(&self) -> Result<(), String> {
        let ok = self.center.iter().all(|v| v.is_finite())
            && self.radius.is_finite()
            && self.radius > 0.0
            && self.exits.iter().flatten().all(|v| v.is_finite());
        if !ok {
            return Err("centre, radius and exit angles must be finite, radius > 0".into());
        }
        if self.exits.len() > 255 {
            return Err("at most 255 exits per ring".into());
        }
        Ok(())
    }

    /// Exit number (1-based) of a crossing at `angle_deg`: the interval that
    /// holds it, else the exit whose interval is angularly nearest (only a path
    /// through a wall crosses outside every gap).
    pub fn exit_at(&self, angle_deg: f64) -> u8 {
        let a = norm_deg(angle_deg);
        let mut best = (f64::INFINITY, 0u8);
        for (k, [from, to]) in self.exits.iter().enumerate() {
            let width = norm_deg(to - from);
            let off = norm_deg(a - from);
            if off <= width {
                return (k + 1) as u8;
            }
            // Angular distance to the nearer end of the interval.
            let d = (off - width).min(360.0 - off);
            if d < best.0 {
                best = (d, (k + 1) as u8);
            }
        }
        best.1
    }

    fn dist(&self, p: [f64; 2]) -> f64 {
        let (dx, dy) = (p[0] - self.center[0], p[1] - self.center[1]);
        (dx * dx + dy * dy).sqrt()
    }

    /// The exit of this ring a trajectory leaves through: the exit at its last
    /// outward crossing of the ring's circle, 0 when it ends inside.
    pub fn trajectory_exit(&self, traj: &[[f64; 2]]) -> u8 {
        let Some(&end) = traj.last() else { return 0 };
        if self.dist(end) <= self.radius {
            return 0;
        }
        let (cx, cy, r2) = (self.center[0], self.center[1], self.radius * self.radius);
        for s in traj.windows(2).rev() {
            let (ax, ay) = (s[0][0] - cx, s[0][1] - cy);
            let (dx, dy) = (s[1][0] - s[0][0], s[1][1] - s[0][1]);
            // |a + t d|^2 = r^2; the larger root is the outward crossing.
            let qa = dx * dx + dy * dy;
            if qa == 0.0 {
                continue;
            }
            let qb = 2.0 * (ax * dx + ay * dy);
            let qc = ax * ax + ay * ay - r2;
            let disc = qb * qb - 4.0 * qa * qc;
            if disc < 0.0 {
                continue;
            }
            let t = (-qb + disc.sqrt()) / (2.0 * qa);
            if (0.0..=1.0).contains(&t) {
                let (px, py) = (ax + t * dx, ay + t * dy);
                return self.exit_at(py.atan2(px).to_degrees());
            }
        }
        // Ends outside but never crossed: it started outside the ring.
        0
    }
}

/// Whether a path ending at `end` has escaped: it ends outside the last ring
/// (never, for a maze without rings).
pub fn escaped(rings: &[Ring], end: [f64; 2]) -> bool {
    rings.last().is_some_and(|r| r.dist(end) > r.radius)
}

/// Exits of every ring, and whether the trajectory ends outside the last ring.
pub fn trajectory_exits(rings: &[Ring], traj: &[[f64; 2]]) -> (Vec<u8>, bool) {
    let exits: Vec<u8> = rings.iter().map(|r| r.trajectory_exit(traj)).collect();
    (exits, traj.last().is_some_and(|&end| escaped(rings, end)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring() -> Ring {
        Ring {
            center: [0.0, 0.0],
            radius: 10.0,
            exits: vec![[350.0, 10.0], [80.0, 100.0]],
        }
    }

    #[test]
    fn wrapping_intervals_and_nearest() {
        let r = ring();
        assert_eq!(r.exit_at(0.0), 1);
        assert_eq!(r.exit_at(355.0), 1);
        assert_eq!(r.exit_at(-5.0), 1);
        assert_eq!(r.exit_at(90.0), 2);
        assert_eq!(r.exit_at(60.0), 2);
        assert_eq!(r.exit_at(30.0), 1);
    }

    #[test]
    fn last_outward_crossing_counts() {
        let r = ring();
        // Out at 0 deg, back in, out at 90 deg.
        let t = [[0.0, 0.0], [20.0, 0.0], [0.0, 0.0], [0.0, 20.0]];
        assert_eq!(r.trajectory_exit(&t), 2);
        assert_eq!(r.trajectory_exit(&t[..2]), 1);
        assert_eq!(r.trajectory_exit(&t[..3]), 0);
        // One segment that cuts through the circle twice: leaves at 90 deg side.
        let chord = [[-5.0, -20.0], [-5.0, 20.0]];
        assert_eq!(r.trajectory_exit(&chord), 2);
        let (ex, esc) = trajectory_exits(&[r], &t);
        assert_eq!((ex, esc), (vec![2], true));
    }
}
