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
//! [`Robot::rollout_lanes`] runs up to [`LANES`] robots side by side in SIMD
//! lanes and gives each the reference's bits (see there).

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::elman::{Elman, ElmanLanes, N_IN, N_OUT, N_WEIGHTS};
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

/// Most robots [`Robot::rollout_lanes`] steps side by side: two AVX-512
/// registers of 8 `f64` lanes, or four AVX2 ones. The Elman step is a chain
/// of dependent operations (the activation's polynomial, its division)
/// that the lanes' independent chains hide: 16 lanes measured ×1.06–1.10
/// (random genomes), ×1.09 (evolved) and ×1.2 (Sobol) faster than 8 with
/// AVX-512, and ×1.01 / — / ×1.15 with AVX2, on a Skylake Xeon; 32 lanes
/// were slower than 16 (registers spilled).
pub const LANES: usize = 16;

/// The lanes of a group of at most 8 robots (one AVX-512 register, two
/// AVX2 ones): a small batch, or a batch cut into more groups to share
/// among threads ([`crate::tasks::neurocontrol`]), does not run a wide
/// group's padding lanes.
pub const NARROW: usize = 8;

impl<'a> Robot<'a> {
    /// Run up to [`LANES`] genomes (`genomes` flat, rows of 92) side by side;
    /// `record(lane, position)` sees every lane's positions, the start
    /// included, step by step (lane order within a step). Returns one
    /// [`Rollout`] per lane; entries past the number of genomes are
    /// padding. The same as [`Robot::start_lanes`], then
    /// [`LaneRollout::advance`] over all steps.
    ///
    /// Each lane gives exactly the bits of [`Robot::rollout`] on its genome:
    /// the Elman networks, the arc move and the world-box test run in
    /// vectors with the reference's operations in the reference's order
    /// (multiply and add never fused); what diverges between robots (the ray
    /// casts of lanes that moved, the wall test, `sin_cos` of lanes that
    /// turned) runs per lane with the reference's scalar code.
    ///
    /// How: the rollout is plain `[f64; LANES]` loops, compiled once per
    /// instruction set (AVX-512, AVX2, baseline) and picked at run time
    /// with `is_x86_feature_detected!`; the Elman step, most of the vector
    /// work, is `std::arch` intrinsics (`elman::simd`: left to
    /// the autovectoriser it gathered the weights and ran slower than the
    /// scalar reference). Not `wide`: it picks its implementation from the
    /// compile-time target features, so the portable wheel (baseline
    /// x86-64) would get its SSE2 code even on AVX-512 machines; run-time
    /// dispatch is what the wheel needs.
    pub fn rollout_lanes(
        &self,
        genomes: &[f64],
        mut record: impl FnMut(usize, [f64; 2]),
    ) -> [Rollout; LANES] {
        let mut run = self.start_lanes(genomes, &mut record);
        run.advance(self.params.steps, &mut record);
        run.finish()
    }

    /// Up to [`LANES`] robots at their start, to be stepped by
    /// [`LaneRollout::advance`] in as many pieces as the caller likes (the
    /// bits do not depend on the pieces); `record` sees the start.
    pub fn start_lanes(
        &self,
        genomes: &[f64],
        mut record: impl FnMut(usize, [f64; 2]),
    ) -> LaneRollout<'a> {
        let n = genomes.len() / N_WEIGHTS;
        assert!(
            (1..=LANES).contains(&n) && genomes.len() == n * N_WEIGHTS,
            "rollout_lanes takes 1 to {LANES} genomes of {N_WEIGHTS} weights"
        );
        let state = if n <= NARROW {
            Lanes::Narrow(LaneState::start(
                self,
                padded_rows(genomes, n),
                n,
                &mut record,
            ))
        } else {
            Lanes::Wide(LaneState::start(
                self,
                padded_rows(genomes, n),
                n,
                &mut record,
            ))
        };
        LaneRollout {
            robot: *self,
            state,
        }
    }
}

/// The `L` lanes' genomes for the `n` rows of `genomes`: padding lanes
/// repeat the last genome (nothing of theirs is recorded).
fn padded_rows<const L: usize>(genomes: &[f64], n: usize) -> [&[f64]; L] {
    std::array::from_fn(|l| &genomes[l.min(n - 1) * N_WEIGHTS..][..N_WEIGHTS])
}

/// Up to [`LANES`] robots part-way through their rollouts (see
/// [`Robot::start_lanes`]). A batch's rollouts are advanced a piece at a
/// time so that threads can share out the last pieces of every rollout
/// rather than whole rollouts (`Neurocontrol`'s evaluation).
#[derive(Debug, Clone)]
pub struct LaneRollout<'a> {
    robot: Robot<'a>,
    state: Lanes,
}

/// A group's lanes: [`NARROW`] for up to that many robots, else [`LANES`].
#[derive(Debug, Clone)]
enum Lanes {
    Narrow(LaneState<NARROW>),
    Wide(LaneState<LANES>),
}

impl LaneRollout<'_> {
    /// Steps still to run.
    pub fn steps_left(&self) -> usize {
        let done = match &self.state {
            Lanes::Narrow(s) => s.done,
            Lanes::Wide(s) => s.done,
        };
        self.robot.params.steps - done
    }

    /// Run the next `steps` steps (at most [`Self::steps_left`]);
    /// `record(lane, position)` sees each new position.
    pub fn advance(&mut self, steps: usize, mut record: impl FnMut(usize, [f64; 2])) {
        let steps = steps.min(self.steps_left());
        match &mut self.state {
            Lanes::Narrow(s) => advance::<NARROW, 1, _>(&self.robot, s, steps, &mut record),
            Lanes::Wide(s) => advance::<LANES, 2, _>(&self.robot, s, steps, &mut record),
        }
    }

    /// Path lengths and poses so far, one per lane (the rollouts' results
    /// once [`Self::steps_left`] is 0); a narrow group's are padded with
    /// its last lane's.
    pub fn finish(&self) -> [Rollout; LANES] {
        match &self.state {
            Lanes::Narrow(s) => {
                let r = s.rollouts();
                std::array::from_fn(|l| r[l.min(NARROW - 1)])
            }
            Lanes::Wide(s) => s.rollouts(),
        }
    }
}

/// [`LaneState::advance`] of `L` = 8 `G` lanes in the copy for the CPU's
/// instruction set (AVX-512, AVX2, or the baseline).
fn advance<const L: usize, const G: usize, F: FnMut(usize, [f64; 2])>(
    robot: &Robot<'_>,
    state: &mut LaneState<L>,
    steps: usize,
    record: &mut F,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has the instruction sets the function is
            // compiled for.
            return unsafe { advance_avx512::<L, G, F>(robot, state, steps, record) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: as above.
            return unsafe { advance_avx2::<L, G, F>(robot, state, steps, record) };
        }
    }
    state.advance(robot, steps, record, ElmanLanes::step)
}

/// A copy of [`LaneState::advance`] compiled for one instruction set, its
/// networks stepped by that set's Elman kernel: one definition for both
/// sets.
macro_rules! advance_for {
    ($name:ident, $features:literal, $kernel:ident) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        unsafe fn $name<const L: usize, const G: usize, F: FnMut(usize, [f64; 2])>(
            robot: &Robot<'_>,
            state: &mut LaneState<L>,
            steps: usize,
            record: &mut F,
        ) {
            state.advance(robot, steps, record, |net, x| {
                // SAFETY: this function runs only where the CPU has the
                // instruction sets it is compiled for.
                unsafe { super::elman::simd::$kernel::step::<L, G>(net, x) }
            })
        }
    };
}
advance_for!(advance_avx512, "avx512f,avx512vl,avx512dq,avx2,fma", avx512);
advance_for!(advance_avx2, "avx2,fma", avx2);

/// The lanes' networks, poses (position, heading and its cosine and sine),
/// path lengths, last sensor readings, whether each pose changed in the
/// last step (its sensors are then stale: the reference's `pose != sensed`),
/// and each lane's memory of its last turns and wall tests.
#[derive(Debug, Clone)]
struct LaneState<const L: usize> {
    net: ElmanLanes<L>,
    n: usize,
    done: usize,
    px: [f64; L],
    py: [f64; L],
    th: [f64; L],
    co: [f64; L],
    si: [f64; L],
    length: [f64; L],
    x: [[f64; L]; N_IN],
    changed: [bool; L],
    /// `sin_cos` by the heading's bits.
    turns: [Recent<u64, (f64, f64)>; L],
    /// Whether a disc hits a wall, by its centre's bits.
    discs: [Recent<[u64; 2], bool>; L],
}

impl<const L: usize> LaneState<L> {
    fn start<F: FnMut(usize, [f64; 2])>(
        robot: &Robot<'_>,
        rows: [&[f64]; L],
        n: usize,
        record: &mut F,
    ) -> LaneState<L> {
        let p = robot.params;
        let start = Pose::new(p.start[0], p.start[1], p.heading);
        for l in 0..n {
            record(l, start.position());
        }
        let s0 = robot.sensors(&start);
        LaneState {
            net: ElmanLanes::<L>::new(rows, p.gain),
            n,
            done: 0,
            px: [start.x; L],
            py: [start.y; L],
            th: [start.theta; L],
            co: [start.cos; L],
            si: [start.sin; L],
            length: [0.0; L],
            x: std::array::from_fn(|i| [s0[i]; L]),
            changed: [false; L],
            // Keys are bits (0 and −0 turn differently). sin_cos(0) is
            // (0, 1) exactly (C99 Annex F). No NaN is tested against the
            // walls: a disc at NaN is outside the world box.
            turns: [Recent::new(0f64.to_bits(), (0.0, 1.0)); L],
            discs: [Recent::new([f64::NAN.to_bits(); 2], false); L],
        }
    }

    fn rollouts(&self) -> [Rollout; L] {
        std::array::from_fn(|l| Rollout {
            length: self.length[l],
            end: Pose {
                x: self.px[l],
                y: self.py[l],
                theta: self.th[l],
                cos: self.co[l],
                sin: self.si[l],
            },
        })
    }

    /// `steps` steps of the lane rollout (see [`Robot::rollout_lanes`]) with
    /// the networks' step `net_step`; inlined into each instruction set's
    /// copy. The state is copied to locals for the loop and back after it,
    /// so the loop keeps it in registers as a single rollout did.
    #[inline(always)]
    fn advance<F: FnMut(usize, [f64; 2])>(
        &mut self,
        robot: &Robot<'_>,
        steps: usize,
        record: &mut F,
        mut net_step: impl FnMut(&mut ElmanLanes<L>, &[[f64; L]; N_IN]) -> [[f64; L]; N_OUT],
    ) {
        let p = robot.params;
        let n = self.n;
        let (mut px, mut py) = (self.px, self.py);
        let (mut th, mut co, mut si) = (self.th, self.co, self.si);
        let mut length = self.length;
        let mut x = self.x;
        let mut changed = self.changed;
        let net = &mut self.net;
        let (ws, wd, r_disc) = (p.wheel_scale, p.wheel_distance, p.radius);
        let size = robot.maze.size();
        let sin_cos = |t: f64| {
            #[cfg(feature = "ablation")]
            return super::ablation::sin_cos(t);
            #[cfg(not(feature = "ablation"))]
            t.sin_cos()
        };
        let (mut turns, mut discs) = (self.turns, self.discs);
        for _ in 0..steps {
            for l in 0..L {
                if changed[l] {
                    let pose = Pose {
                        x: px[l],
                        y: py[l],
                        theta: th[l],
                        cos: co[l],
                        sin: si[l],
                    };
                    // The casts compiled into this copy of the loop.
                    let s =
                        robot.sensors_by(&pose, |o, d, r| robot.maze.raycast_fan_inline(o, d, r));
                    for i in 0..N_IN {
                        x[i][l] = s[i];
                    }
                }
            }
            let y = net_step(net, &x);
            // The move of `Robot::step`, both branches in every lane.
            let mut straight = [false; L];
            let (mut nx, mut ny) = ([0.0; L], [0.0; L]);
            let mut turned = [0.0; L];
            let mut radius = [0.0; L];
            for l in 0..L {
                let (d_l, d_r) = (ws * y[0][l], ws * y[1][l]);
                let alpha = (d_r - d_l) / wd;
                straight[l] = alpha.abs() < 1e-10;
                let d = 0.5 * (d_l + d_r);
                nx[l] = px[l] + d * co[l];
                ny[l] = py[l] + d * si[l];
                radius[l] = (d_l + d_r) / (2.0 * alpha);
                turned[l] = th[l] + alpha;
            }
            let (mut nc, mut ns) = (co, si);
            let mut ntheta = th;
            for l in 0..L {
                if !straight[l] {
                    let t = normalize(turned[l]);
                    // Only a robot that stayed put turns as it tried to before.
                    let (s, c) = if changed[l] {
                        sin_cos(t)
                    } else {
                        turns[l].get(t.to_bits(), || sin_cos(t))
                    };
                    (ntheta[l], nc[l], ns[l]) = (t, c, s);
                }
            }
            let mut in_place = [false; L];
            let mut free = [false; L];
            for l in 0..L {
                if !straight[l] {
                    nx[l] = px[l] + radius[l] * (ns[l] - si[l]);
                    ny[l] = py[l] + radius[l] * (co[l] - nc[l]);
                }
                in_place[l] = nx[l] == px[l] && ny[l] == py[l];
                let (x_, y_) = (nx[l], ny[l]);
                free[l] = x_ >= r_disc
                    && x_ <= size[0] - r_disc
                    && y_ >= r_disc
                    && y_ <= size[1] - r_disc;
            }
            for l in 0..L {
                if free[l] && !in_place[l] {
                    let q = [nx[l], ny[l]];
                    let key = q.map(f64::to_bits);
                    free[l] = !discs[l].get(key, || robot.maze.disc_hits_inline(q, r_disc));
                }
            }
            let mut accept = [false; L];
            let mut moved = [0.0; L];
            for l in 0..L {
                accept[l] = in_place[l] || free[l];
                let (dx, dy) = (nx[l] - px[l], ny[l] - py[l]);
                let d = (dx * dx + dy * dy).sqrt();
                moved[l] = if in_place[l] || !free[l] { 0.0 } else { d };
            }
            for l in 0..L {
                let a = accept[l];
                changed[l] = a
                    && (nx[l] != px[l]
                        || ny[l] != py[l]
                        || ntheta[l] != th[l]
                        || nc[l] != co[l]
                        || ns[l] != si[l]);
                length[l] += moved[l];
                if a {
                    (px[l], py[l], th[l], co[l], si[l]) = (nx[l], ny[l], ntheta[l], nc[l], ns[l]);
                }
            }
            for l in 0..n {
                record(l, [px[l], py[l]]);
            }
        }
        (self.px, self.py) = (px, py);
        (self.th, self.co, self.si) = (th, co, si);
        self.length = length;
        self.x = x;
        self.changed = changed;
        (self.turns, self.discs) = (turns, discs);
        self.done += steps;
    }
}

/// The last two answers of a pure function of one lane. A blocked robot
/// (pose restored) tries the very same move again when its outputs are
/// saturated, or alternates between two moves when its context settles
/// into a cycle of two steps, the commonest end of a stuck robot (28 % of
/// random [−3, 3] genomes and 38 % of evolved ones on the multimodal maze):
/// the same turns and the same discs come back, and so do their `sin_cos`
/// and wall test.
#[derive(Debug, Clone, Copy)]
struct Recent<K, V> {
    keys: [K; 2],
    values: [V; 2],
}

impl<K: Copy + Eq, V: Copy> Recent<K, V> {
    /// Both entries `key` → `value`: a true answer, or a key never asked.
    fn new(key: K, value: V) -> Self {
        Recent {
            keys: [key; 2],
            values: [value; 2],
        }
    }

    /// The value for `key`: from memory when `key` is one of the last two
    /// asked for, else `f()`, remembered.
    #[inline(always)]
    fn get(&mut self, key: K, f: impl FnOnce() -> V) -> V {
        if key == self.keys[0] {
            return self.values[0];
        }
        if key == self.keys[1] {
            return self.values[1];
        }
        let v = f();
        self.keys = [key, self.keys[0]];
        self.values = [v, self.values[0]];
        v
    }
}

/// The lane rollout of `rows` (`n` of them real) by the baseline copy with
/// `L` lanes, in pieces of `piece` steps (tests).
#[cfg(test)]
fn lanes<const L: usize, F: FnMut(usize, [f64; 2])>(
    robot: &Robot<'_>,
    rows: [&[f64]; L],
    n: usize,
    record: &mut F,
    piece: usize,
) -> [Rollout; L] {
    let mut s = LaneState::start(robot, rows, n, record);
    while s.done < robot.params.steps {
        let k = piece.min(robot.params.steps - s.done);
        s.advance(robot, k, record, ElmanLanes::step);
    }
    s.rollouts()
}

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

    /// Trajectories and rollouts of `genomes` (flat) by the reference.
    fn scalar_runs(r: &Robot<'_>, genomes: &[f64]) -> Vec<(Vec<[f64; 2]>, Rollout)> {
        genomes
            .chunks(N_WEIGHTS)
            .map(|g| {
                let mut traj = vec![];
                let out = r.rollout(g, |q| traj.push(q));
                (traj, out)
            })
            .collect()
    }

    /// The same by the lane rollout `run` (groups of up to `width`).
    fn lane_runs(
        genomes: &[f64],
        width: usize,
        run: impl Fn(&[f64], &mut dyn FnMut(usize, [f64; 2])) -> Vec<Rollout>,
    ) -> Vec<(Vec<[f64; 2]>, Rollout)> {
        let mut all = vec![];
        for group in genomes.chunks(width * N_WEIGHTS) {
            let n = group.len() / N_WEIGHTS;
            let mut trajs = vec![vec![]; n];
            let outs = run(group, &mut |l, q| trajs[l].push(q));
            all.extend(trajs.into_iter().zip(outs));
        }
        all
    }

    #[test]
    fn lanes_give_the_reference_bits() {
        let m = multimodal();
        let mut rng = crate::rng::Rng::new(17);
        // Random [-3, 3] genomes (most hit walls), small [-0.3, 0.3] ones,
        // the zero genome and all ones, in batches that are not a multiple
        // of the lane width.
        let mut genomes = rng.vec(13 * N_WEIGHTS, -3.0, 3.0);
        genomes.extend(rng.vec(11 * N_WEIGHTS, -0.3, 0.3));
        genomes.extend([0.0; N_WEIGHTS]);
        genomes.extend([1.0; N_WEIGHTS]);
        let n = genomes.len() / N_WEIGHTS;
        for heading in [30.0f64, 270.0] {
            let mut p = RobotParams::paper(&m);
            p.heading = heading.to_radians();
            p.steps = 400;
            let r = Robot::new(&m, &p);
            let want = scalar_runs(&r, &genomes);
            let blocked = want
                .iter()
                .filter(|(t, _)| t.windows(2).any(|w| w[0] == w[1]))
                .count();
            assert!(blocked > n / 2, "only {blocked} robots ever stood still");
            for width in [1, 3, NARROW, NARROW + 1, LANES] {
                let got = lane_runs(&genomes, width, |g, rec| {
                    let n = g.len() / N_WEIGHTS;
                    r.rollout_lanes(g, rec)[..n].to_vec()
                });
                assert_eq!(got, want, "heading {heading}, groups of {width}");
            }
            // The baseline copy (what a CPU without AVX2 runs) and other
            // lane counts, in pieces of steps (one piece, uneven pieces).
            for piece in [p.steps, 1, 37] {
                let got = lane_runs(&genomes, LANES, |g, rec| {
                    let n = g.len() / N_WEIGHTS;
                    let rows = padded_rows(g, n);
                    lanes::<LANES, _>(&r, rows, n, &mut |l, q| rec(l, q), piece)[..n].to_vec()
                });
                assert_eq!(got, want, "pieces of {piece}");
            }
            let got = lane_runs(&genomes, 4, |g, rec| {
                let n = g.len() / N_WEIGHTS;
                let rows = padded_rows(g, n);
                lanes::<4, _>(&r, rows, n, &mut |l, q| rec(l, q), 64)[..n].to_vec()
            });
            assert_eq!(got, want);
            // The dispatched copy in pieces, and the AVX2 copy where the CPU
            // has it (the dispatch picks AVX-512 when it can).
            let got = lane_runs(&genomes, LANES, |g, rec| {
                let n = g.len() / N_WEIGHTS;
                let mut run = r.start_lanes(g, &mut *rec);
                while run.steps_left() > 0 {
                    run.advance(53, &mut *rec);
                }
                run.finish()[..n].to_vec()
            });
            assert_eq!(got, want);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                let got = lane_runs(&genomes, LANES, |g, rec| {
                    let n = g.len() / N_WEIGHTS;
                    let rows = padded_rows(g, n);
                    let mut s = LaneState::<LANES>::start(&r, rows, n, &mut |l, q| rec(l, q));
                    for piece in [100, 250, 50] {
                        // SAFETY: the CPU has AVX2 and FMA.
                        unsafe {
                            advance_avx2::<LANES, 2, _>(&r, &mut s, piece, &mut |l, q| rec(l, q))
                        };
                    }
                    s.rollouts()[..n].to_vec()
                });
                assert_eq!(got, want);
                let got = lane_runs(&genomes, NARROW, |g, rec| {
                    let n = g.len() / N_WEIGHTS;
                    let rows = padded_rows(g, n);
                    let mut s = LaneState::<NARROW>::start(&r, rows, n, &mut |l, q| rec(l, q));
                    // SAFETY: the CPU has AVX2 and FMA.
                    unsafe { advance_avx2::<NARROW, 1, _>(&r, &mut s, 400, &mut |l, q| rec(l, q)) };
                    s.rollouts()[..n].to_vec()
                });
                assert_eq!(got, want);
            }
        }
    }

    /// Whether the reference run of `g` ends stuck in a two-step cycle: the
    /// pose fixed while the context alternates between two states (and so
    /// do the turn and the move it tries).
    fn ends_in_a_two_step_cycle(r: &Robot<'_>, g: &[f64]) -> bool {
        let p = r.params;
        let mut net = Elman::new(g, p.gain);
        let mut pose = Pose::new(p.start[0], p.start[1], p.heading);
        let mut ctx = vec![net.context];
        let mut poses = vec![pose];
        for _ in 0..p.steps {
            let y = net.step(&r.sensors(&pose));
            r.step(&mut pose, p.wheel_scale * y[0], p.wheel_scale * y[1]);
            ctx.push(net.context);
            poses.push(pose);
        }
        let k = ctx.len() - 1;
        poses[k - 2..].iter().all(|q| *q == pose) && ctx[k] == ctx[k - 2] && ctx[k] != ctx[k - 1]
    }

    #[test]
    fn recent_answers_by_bits_and_forgets_the_third_last() {
        // The lanes' seed: libm's sin_cos(0) is (0, 1) to the bit.
        let (s0, c0) = 0f64.sin_cos();
        assert_eq!(
            (s0.to_bits(), c0.to_bits()),
            (0f64.to_bits(), 1f64.to_bits())
        );
        let mut calls = 0;
        let mut r = Recent::new(0f64.to_bits(), (0.0, 1.0));
        let mut get = |t: f64| {
            r.get(t.to_bits(), || {
                calls += 1;
                t.sin_cos()
            })
        };
        // 0 is the seed; −0 is another key, whose sine is −0.
        assert_eq!(get(0.0).0.to_bits(), 0f64.to_bits());
        assert_eq!(get(-0.0).0.to_bits(), (-0f64).to_bits());
        for t in [1.0, -0.0, 1.0, 2.0, 1.0, -0.0] {
            assert_eq!(get(t), t.sin_cos());
        }
        // −0, 1 (both kept while they alternate), 2, then −0 again after
        // 2 and 1 pushed it out.
        assert_eq!(calls, 4);
    }

    #[test]
    fn lanes_match_robots_stuck_in_two_step_cycles() {
        // The lanes remember each robot's last two turns and wall tests; a
        // stuck robot whose context alternates asks for both in turn.
        let m = multimodal();
        let p = RobotParams::paper(&m);
        let r = Robot::new(&m, &p);
        let mut rng = crate::rng::Rng::new(23);
        let mut stuck = vec![];
        let mut others = vec![];
        while stuck.len() < 2 * LANES * N_WEIGHTS {
            let g = rng.vec(N_WEIGHTS, -3.0, 3.0);
            if ends_in_a_two_step_cycle(&r, &g) {
                stuck.extend(g);
            } else if others.len() < LANES * N_WEIGHTS {
                others.extend(g);
            }
        }
        // All lanes stuck, then stuck ones beside moving ones.
        let mut genomes = stuck.clone();
        for (s, o) in stuck
            .chunks(4 * N_WEIGHTS)
            .zip(others.chunks(4 * N_WEIGHTS))
        {
            genomes.extend(s);
            genomes.extend(o);
        }
        let want = scalar_runs(&r, &genomes);
        let got = lane_runs(&genomes, LANES, |g, rec| {
            let n = g.len() / N_WEIGHTS;
            r.rollout_lanes(g, rec)[..n].to_vec()
        });
        assert_eq!(got, want);
    }

    #[test]
    #[should_panic(expected = "rollout_lanes takes")]
    fn lanes_reject_a_wrong_batch() {
        let m = multimodal();
        let p = RobotParams::paper(&m);
        Robot::new(&m, &p).rollout_lanes(&[0.0; (LANES + 1) * N_WEIGHTS], |_, _| {});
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
