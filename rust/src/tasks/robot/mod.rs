//! The robot of the neurocontrol task (docs/design.md §4, fastsim's model): a disc on
//! a differential drive, three range finders, a home beacon seen through
//! walls, and the rollout of an Elman controller.
//!
//! Frame: y down, angles `atan2(dy, dx)` in radians. A step reads the sensors
//! at the current pose, runs the network, then moves: the wheels turn by
//! `d_l`, `d_r`; the heading changes by `α = (d_r − d_l) / wheel_distance` and
//! the mid point follows the exact arc (a straight line when |α| < 1e-10). If
//! the disc at the new pose overlaps a wall or leaves the world box
//! `[radius, size − radius]`, the whole pose is restored (sticky walls).
//!
//! The rollout keeps all of its state on the stack and allocates nothing.
//!
//! [`Robot::rollout`] runs one robot and is the reference;
//! [`Robot::rollout_lanes`] (`lanes.rs`, the lane engine) runs up to
//! [`LANES`] robots side by side in SIMD lanes and gives each the
//! reference's bits (see there).

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::elman::{Elman, N_IN, N_WEIGHTS};
use crate::error::{invalid, Result};
use crate::maze::Maze;

/// The robot's and the rollout's parameters; [`RobotParams::paper`] gives
/// the paper's defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotParams {
    /// Start position of the robot's centre.
    pub start: [f64; 2],
    /// Start heading, radians.
    pub heading: f64,
    /// Number of steps of a rollout (a trajectory has `steps + 1` points).
    pub steps: usize,
    /// Radius of the robot's disc.
    pub radius: f64,
    /// Distance between the wheels.
    pub wheel_distance: f64,
    /// Range finders' directions relative to the heading, radians.
    pub laser_angles: [f64; 3],
    /// Range finders' reach.
    pub laser_range: f64,
    /// Home beacon position (seen through walls).
    pub beacon: [f64; 2],
    /// Activation `tanh(gain · a)`.
    pub gain: f64,
    /// Wheel displacement per unit network output.
    pub wheel_scale: f64,
}

impl RobotParams {
    /// The paper's set-up in `maze`: start and beacon at the maze's start,
    /// heading 30°, 1000 steps, radius 4, wheel distance 8, lasers at −45°,
    /// 0°, +45° with range 100, gain 5, wheel scale 2.
    pub fn paper(maze: &Maze) -> RobotParams {
        RobotParams {
            start: maze.start(),
            heading: 30f64.to_radians(),
            steps: 1000,
            radius: 4.0,
            wheel_distance: 8.0,
            laser_angles: [-45f64.to_radians(), 0.0, 45f64.to_radians()],
            laser_range: 100.0,
            beacon: maze.start(),
            gain: 5.0,
            wheel_scale: 2.0,
        }
    }

    /// Check that every number is usable.
    pub fn check(&self) -> Result<()> {
        let fin = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() {
                Ok(())
            } else {
                invalid(format!("{name} must be finite, got {v}"))
            }
        };
        let pos = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                invalid(format!("{name} must be a finite positive number, got {v}"))
            }
        };
        let coord = |name: &str, v: f64| -> Result<()> {
            let m = crate::maze::MAX_COORD;
            if v.is_finite() && v.abs() <= m {
                Ok(())
            } else {
                invalid(format!(
                    "{name} must be a finite number within ±{m:e}, got {v}"
                ))
            }
        };
        coord("start x", self.start[0])?;
        coord("start y", self.start[1])?;
        fin("heading", self.heading)?;
        pos("radius", self.radius)?;
        pos("wheel_distance", self.wheel_distance)?;
        for a in self.laser_angles {
            fin("laser angle", a)?;
        }
        pos("laser_range", self.laser_range)?;
        coord("beacon x", self.beacon[0])?;
        coord("beacon y", self.beacon[1])?;
        fin("gain", self.gain)?;
        fin("wheel_scale", self.wheel_scale)?;
        if self.steps > 100_000_000 {
            return invalid(format!("steps must be at most 1e8, got {}", self.steps));
        }
        Ok(())
    }
}

/// Position and heading (radians, kept in (−π, π]), with the heading's
/// cosine and sine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    cos: f64,
    sin: f64,
}

impl Pose {
    pub fn new(x: f64, y: f64, theta: f64) -> Pose {
        let theta = normalize(theta);
        let (sin, cos) = theta.sin_cos();
        Pose {
            x,
            y,
            theta,
            cos,
            sin,
        }
    }

    pub fn position(&self) -> [f64; 2] {
        [self.x, self.y]
    }
}

/// An angle in (−π, π].
#[inline]
fn normalize(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    // One turn off: the common case (a step turns by at most a few radians).
    let b = if a > PI { a - TAU } else { a + TAU };
    if b > -PI && b <= PI {
        return b;
    }
    let mut n = a - TAU * ((a + PI) / TAU).floor();
    if n <= -PI {
        n += TAU;
    }
    if n > PI {
        n -= TAU;
    }
    n
}

/// A robot in a maze: the geometry queries and the rollout.
#[derive(Debug, Clone, Copy)]
pub struct Robot<'a> {
    pub maze: &'a Maze,
    pub params: &'a RobotParams,
    /// (cos, sin) of the laser angles.
    lasers: [[f64; 2]; 3],
}

/// What a rollout leaves: the path length and the final pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rollout {
    pub length: f64,
    pub end: Pose,
}

impl<'a> Robot<'a> {
    pub fn new(maze: &'a Maze, params: &'a RobotParams) -> Robot<'a> {
        // The range finders' candidate lists, built once per maze (a no-op
        // after the first robot).
        maze.prepare_fans(params.laser_range);
        let lasers = params.laser_angles.map(|a| {
            let (s, c) = a.sin_cos();
            [c, s]
        });
        Robot {
            maze,
            params,
            lasers,
        }
    }

    /// The 7 sensor values at `pose`: 3 range finders (`1 − 2·d/range`, −1
    /// when nothing is within range), then the 4 beacon slices (+1 for the
    /// slice the beacon lies in, −1 for the others).
    #[inline]
    pub fn sensors(&self, pose: &Pose) -> [f64; N_IN] {
        self.sensors_by(pose, |o, d, r| self.maze.raycast_fan(o, d, r))
    }

    /// [`Self::sensors`] with the range finders' casts by `fan`.
    #[inline(always)]
    fn sensors_by(
        &self,
        pose: &Pose,
        fan: impl Fn([f64; 2], [[f64; 2]; 3], f64) -> [f64; 3],
    ) -> [f64; N_IN] {
        let p = self.params;
        let mut s = [-1.0; N_IN];
        // The heading's direction turned by each laser's angle.
        let dirs = self
            .lasers
            .map(|[c, s_]| [pose.cos * c - pose.sin * s_, pose.sin * c + pose.cos * s_]);
        let cast = || fan([pose.x, pose.y], dirs, p.laser_range);
        #[cfg(feature = "ablation")]
        let d = super::ablation::casts(cast);
        #[cfg(not(feature = "ablation"))]
        let d = cast();
        for k in 0..3 {
            if d[k].is_finite() {
                s[k] = 1.0 - 2.0 * d[k] / p.laser_range;
            }
        }
        s[3 + self.beacon_slice(pose)] = 1.0;
        s
    }

    /// Index (0..4) of the 90° slice, counted from the heading towards
    /// increasing angles, that holds the beacon.
    ///
    /// This is `floor(((atan2(hy − y, hx − x) − θ) mod 2π) / (π/2))`, computed
    /// without the `atan2`: the beacon's offset turned into the robot's frame
    /// (`u` along the heading, `v` towards increasing angles) falls in slice
    /// 0 for u > 0, v ≥ 0; 1 for u ≤ 0, v > 0; 2 for u < 0, v ≤ 0; 3 for
    /// u ≥ 0, v < 0.
    #[inline]
    pub fn beacon_slice(&self, pose: &Pose) -> usize {
        let b = self.params.beacon;
        let (dx, dy) = (b[0] - pose.x, b[1] - pose.y);
        if dx == 0.0 && dy == 0.0 {
            // On the beacon: atan2(0, 0) = 0.
            let rel = (-pose.theta).rem_euclid(TAU);
            return ((rel / FRAC_PI_2) as usize).min(3);
        }
        let u = dx * pose.cos + dy * pose.sin;
        let v = dy * pose.cos - dx * pose.sin;
        if v > 0.0 || (v == 0.0 && u > 0.0) {
            if u > 0.0 {
                0
            } else {
                1
            }
        } else if u < 0.0 {
            2
        } else {
            3
        }
    }

    /// Whether the disc at (x, y) is blocked: overlaps a wall or leaves the
    /// world box.
    #[inline]
    pub fn blocked(&self, x: f64, y: f64) -> bool {
        let r = self.params.radius;
        let size = self.maze.size();
        !(x >= r && x <= size[0] - r && y >= r && y <= size[1] - r)
            || self.maze.disc_hits([x, y], r)
    }

    /// Move the wheels by `d_l`, `d_r`. Returns the distance the centre moved
    /// (0 when the step is blocked and the pose restored).
    #[inline]
    pub fn step(&self, pose: &mut Pose, d_l: f64, d_r: f64) -> f64 {
        let alpha = (d_r - d_l) / self.params.wheel_distance;
        let next = if alpha.abs() < 1e-10 {
            let d = 0.5 * (d_l + d_r);
            Pose {
                x: pose.x + d * pose.cos,
                y: pose.y + d * pose.sin,
                ..*pose
            }
        } else {
            // The mid point turns by alpha on a circle of radius r.
            let r = (d_l + d_r) / (2.0 * alpha);
            let theta = normalize(pose.theta + alpha);
            let (sin, cos) = theta.sin_cos();
            Pose {
                x: pose.x + r * (sin - pose.sin),
                y: pose.y + r * (pose.cos - cos),
                theta,
                cos,
                sin,
            }
        };
        if next.x == pose.x && next.y == pose.y {
            // Turning in place: the disc covers the same ground.
            *pose = next;
            return 0.0;
        }
        if self.blocked(next.x, next.y) {
            return 0.0;
        }
        let (dx, dy) = (next.x - pose.x, next.y - pose.y);
        let moved = (dx * dx + dy * dy).sqrt();
        *pose = next;
        moved
    }

    /// Run `genome` (92 weights) for `params.steps` steps from the start.
    /// `record` sees every position of the trajectory, the start included
    /// (`steps + 1` calls).
    #[inline]
    pub fn rollout(&self, genome: &[f64], mut record: impl FnMut([f64; 2])) -> Rollout {
        debug_assert_eq!(genome.len(), N_WEIGHTS);
        let p = self.params;
        let mut net = Elman::new(genome, p.gain);
        let mut pose = Pose::new(p.start[0], p.start[1], p.heading);
        record(pose.position());
        let mut length = 0.0;
        let mut x = self.sensors(&pose);
        let mut sensed = pose;
        for _ in 0..p.steps {
            // The sensors are a function of the pose alone: a robot that did
            // not move (blocked, or standing still) reads what it read.
            if pose != sensed {
                x = self.sensors(&pose);
                sensed = pose;
            }
            let y = net.step(&x);
            length += self.step(&mut pose, p.wheel_scale * y[0], p.wheel_scale * y[1]);
            record(pose.position());
        }
        Rollout { length, end: pose }
    }
}

mod lanes;

pub use lanes::{LaneRollout, LANES, NARROW};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maze::multimodal::multimodal;

    fn open(size: f64) -> Maze {
        Maze::new([size, size], [size / 2.0, size / 2.0], vec![], vec![]).unwrap()
    }

    #[test]
    fn normalize_keeps_angles_in_range() {
        for a in [-10.0, -PI, -3.0, 0.0, 3.0, PI, 3.5, 7.0, 100.0] {
            let n = normalize(a);
            assert!(n > -PI && n <= PI, "{a} -> {n}");
            assert!(((a - n) / TAU - ((a - n) / TAU).round()).abs() < 1e-9);
        }
    }

    #[test]
    fn straight_and_arc_moves() {
        let m = open(400.0);
        let p = RobotParams::paper(&m);
        let r = Robot::new(&m, &p);
        let mut pose = Pose::new(100.0, 100.0, FRAC_PI_2);
        assert_eq!(r.step(&mut pose, 2.0, 2.0), 2.0);
        assert!((pose.x - 100.0).abs() < 1e-12 && (pose.y - 102.0).abs() < 1e-12);
        // A quarter circle of the mid point: d_l = (R - 4)·π/2, d_r = (R + 4)·π/2.
        let big = 20.0;
        let mut pose = Pose::new(100.0, 100.0, 0.0);
        let q = FRAC_PI_2;
        let moved = r.step(&mut pose, (big - 4.0) * q, (big + 4.0) * q);
        // Heading 0 (along +x), turning towards +y: centre of the circle at (100, 120).
        assert!(
            (pose.x - 120.0).abs() < 1e-9 && (pose.y - 120.0).abs() < 1e-9,
            "{pose:?}"
        );
        assert!((pose.theta - q).abs() < 1e-12);
        assert!((moved - big * 2f64.sqrt()).abs() < 1e-9);
        // Spin in place.
        let mut pose = Pose::new(100.0, 100.0, 0.0);
        assert_eq!(r.step(&mut pose, -1.0, 1.0), 0.0);
        assert_eq!((pose.x, pose.y), (100.0, 100.0));
        assert!((pose.theta - 0.25).abs() < 1e-15);
    }

    #[test]
    fn world_box_and_walls_block() {
        let m = open(400.0);
        let p = RobotParams::paper(&m);
        let r = Robot::new(&m, &p);
        // Each side of the box [4, 396]^2: one step of 2 towards it from 5
        // away is blocked and leaves the pose as it was.
        for (x, y, th) in [
            (395.0, 100.0, 0.0),
            (5.0, 100.0, PI),
            (100.0, 395.0, FRAC_PI_2),
            (100.0, 5.0, -FRAC_PI_2),
        ] {
            let mut pose = Pose::new(x, y, th);
            assert_eq!(r.step(&mut pose, 2.0, 2.0), 0.0);
            assert_eq!(pose, Pose::new(x, y, th));
            // Half a step fits.
            assert!((r.step(&mut pose, 1.0, 1.0) - 1.0).abs() < 1e-12);
        }
        let m = multimodal();
        let p = RobotParams::paper(&m);
        let r = Robot::new(&m, &p);
        // Ring 1's inner face is at 49.8 (chords a little closer).
        let mut pose = Pose::new(244.0, 200.0, 0.0);
        let before = pose;
        assert_eq!(r.step(&mut pose, 2.0, 1.9), 0.0);
        assert_eq!(pose, before);
    }

    #[test]
    fn sensors_by_hand() {
        let m = multimodal();
        let p = RobotParams::paper(&m);
        let r = Robot::new(&m, &p);
        // From the centre straight along 0°: ring 1's inner face (49.8, the
        // chord up to 0.2 nearer).
        let s = r.sensors(&Pose::new(200.0, 200.0, 0.0));
        let want = 1.0 - 2.0 * 49.8 / 100.0;
        assert!(s[1] >= want && s[1] < want + 0.0041, "{s:?}");
        // Outside ring 3 looking down and away: nothing within 100.
        let s = r.sensors(&Pose::new(200.0, 390.0, FRAC_PI_2));
        assert_eq!(&s[..3], &[-1.0, -1.0, -1.0]);
        // Beacon at (200, 200) seen from (300, 200) lies at angle π.
        for k in 0..4 {
            let theta = PI - (k as f64 + 0.5) * FRAC_PI_2;
            let pose = Pose::new(300.0, 200.0, theta);
            assert_eq!(r.beacon_slice(&pose), k);
            let s = r.sensors(&pose);
            for i in 0..4 {
                assert_eq!(s[3 + i], if i == k { 1.0 } else { -1.0 });
            }
        }
        // The beacon exactly on an axis of the robot's frame (heading 0, so
        // u and v are exact): ahead 0, left (+y) 1, behind 2, right 3; the
        // formula puts each boundary angle in the slice it starts.
        for (x, y, k) in [
            (100.0, 200.0, 0),
            (200.0, 100.0, 1),
            (300.0, 200.0, 2),
            (200.0, 300.0, 3),
        ] {
            let pose = Pose::new(x, y, 0.0);
            let rel = (200.0f64 - y).atan2(200.0 - x).rem_euclid(TAU);
            assert_eq!(((rel / FRAC_PI_2) as usize).min(3), k);
            assert_eq!(r.beacon_slice(&pose), k, "beacon from ({x}, {y})");
        }
        // Against the atan2 formula, at poses around the beacon and on it.
        let mut rng = crate::rng::Rng::new(11);
        let mut rnd = || rng.next();
        for n in 0..20_000 {
            let (x, y) = if n % 100 == 0 {
                (200.0, 200.0)
            } else {
                (400.0 * rnd(), 400.0 * rnd())
            };
            let pose = Pose::new(x, y, 20.0 * rnd() - 10.0);
            let rel = ((200.0 - y).atan2(200.0 - x) - pose.theta).rem_euclid(TAU);
            let want = ((rel / FRAC_PI_2) as usize).min(3);
            assert_eq!(r.beacon_slice(&pose), want, "{pose:?}");
        }
    }

    #[test]
    fn zero_genome_stands_still() {
        let m = multimodal();
        let p = RobotParams::paper(&m);
        let r = Robot::new(&m, &p);
        let mut n = 0;
        let out = r.rollout(&[0.0; N_WEIGHTS], |q| {
            assert_eq!(q, [200.0, 200.0]);
            n += 1;
        });
        assert_eq!(n, 1001);
        assert_eq!(out.length, 0.0);
    }

    #[test]
    fn rollout_is_the_plain_loop() {
        // The reference reads the sensors at every step; the rollout skips
        // the read when the pose did not change. Random genomes, whose wheels
        // depend on the sensors, must give the same trajectory.
        let m = multimodal();
        let p = RobotParams::paper(&m);
        let r = Robot::new(&m, &p);
        let mut rng = crate::rng::Rng::new(5);
        for _ in 0..12 {
            let g = rng.vec(N_WEIGHTS, -3.0, 3.0);
            let mut traj = vec![];
            let out = r.rollout(&g, |q| traj.push(q));
            let mut net = Elman::new(&g, p.gain);
            let mut pose = Pose::new(p.start[0], p.start[1], p.heading);
            let mut want = vec![pose.position()];
            for _ in 0..p.steps {
                let y = net.step(&r.sensors(&pose));
                r.step(&mut pose, p.wheel_scale * y[0], p.wheel_scale * y[1]);
                want.push(pose.position());
            }
            assert_eq!(traj, want);
            assert_eq!(out.end, pose);
        }
    }

    #[test]
    fn equal_bias_drives_straight_until_the_wall() {
        let m = multimodal();
        for deg in [0.0f64, 30.0, 90.0, 270.0] {
            let mut p = RobotParams::paper(&m);
            p.heading = deg.to_radians();
            let r = Robot::new(&m, &p);
            let mut g = [0.0; N_WEIGHTS];
            g[90] = 3.0;
            g[91] = 3.0;
            let step = 2.0 * 15f64.tanh();
            let mut traj = vec![];
            let out = r.rollout(&g, |q| traj.push(q));
            let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
            let d = ((out.end.x - 200.0).powi(2) + (out.end.y - 200.0).powi(2)).sqrt();
            // Along the heading, and the disc one more step on would overlap.
            assert!(((out.end.x - 200.0) * s - (out.end.y - 200.0) * c).abs() < 1e-9);
            assert!(!m.disc_hits(out.end.position(), 4.0));
            let on = [out.end.x + step * c, out.end.y + step * s];
            assert!(
                m.disc_hits(on, 4.0),
                "{deg}: stopped at {d} short of the wall"
            );
            assert!((out.length - d).abs() < 1e-9);
            // 270° and 30° leave ring 1 through exits 1 and 2 and meet ring 2
            // (inner face 94.1); 0° and 90° meet ring 1 (inner face 49.8).
            let want = if deg == 270.0 || deg == 30.0 {
                94.1 - 4.0
            } else {
                49.8 - 4.0
            };
            assert!(d <= want && d > want - step - 0.25, "{deg}: {d}");
            assert_eq!(*traj.last().unwrap(), out.end.position());
        }
    }
}
