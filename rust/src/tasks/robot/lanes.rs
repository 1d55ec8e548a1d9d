//! The lane engine: up to [`LANES`] robots stepped side by side in SIMD
//! lanes, each giving the bits of the scalar reference [`Robot::rollout`]
//! (`super`), against which the tests here check it.

use super::{normalize, Pose, Robot, Rollout};
use crate::tasks::elman::{ElmanLanes, N_IN, N_OUT, N_WEIGHTS};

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
    /// by [`crate::cpu`]; the Elman step, most of the vector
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
        use crate::cpu::{has, Level};
        if has(Level::Avx512) {
            // SAFETY: the CPU has the instruction sets the function is
            // compiled for.
            return unsafe { advance_avx512::<L, G, F>(robot, state, steps, record) };
        }
        if has(Level::Avx2Fma) {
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
    ($name:ident, $level:ident, $kernel:ident) => {
        crate::cpu::simd_copy! { $level:
        unsafe fn $name<const L: usize, const G: usize, F: FnMut(usize, [f64; 2])>(
            robot: &Robot<'_>,
            state: &mut LaneState<L>,
            steps: usize,
            record: &mut F,
        ) {
            state.advance(robot, steps, record, |net, x| {
                // SAFETY: this function runs only where the CPU has the
                // instruction sets it is compiled for.
                unsafe { crate::tasks::elman::simd::$kernel::step::<L, G>(net, x) }
            })
        }
        }
    };
}
advance_for!(advance_avx512, avx512, avx512);
advance_for!(advance_avx2, avx2_fma, avx2);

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
            return crate::tasks::ablation::sin_cos(t);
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
    use crate::tasks::elman::Elman;
    use crate::tasks::robot::RobotParams;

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
            if crate::cpu::has(crate::cpu::Level::Avx2Fma) {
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
}
