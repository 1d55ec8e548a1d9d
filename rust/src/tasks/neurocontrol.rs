//! Task 2, neurocontrol (docs/design.md §4): a genome of 92 Elman weights drives the
//! robot for `steps` steps from the start. Every solution is valid; the
//! objective is the trajectory's length, the measures its final position /
//! world size (clipped to [0, 1]), plus the ring exits of the trajectory.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use rayon::prelude::*;

use super::batch::{self, Slot, MAZE_MEASURES};
use super::elman::{N_IN, N_WEIGHTS};
use super::robot::{LaneRollout, Pose, Robot, RobotParams, Rollout, LANES, NARROW};
use super::Evaluation;
use super::{descriptor, Task};
use crate::error::{invalid, Result};
use crate::maze::Maze;

/// Steps a group of lanes runs before its thread picks the group furthest
/// behind again (see [`Neurocontrol::evaluate_wave`]): a piece is about
/// 0.2 ms, against well under a microsecond to pick.
const PIECE: usize = 50;

thread_local! {
    /// Per-thread trajectory buffers (one per lane) for the exit test,
    /// reused across rollouts.
    static TRAJ: RefCell<Vec<Vec<[f64; 2]>>> = const { RefCell::new(Vec::new()) };
}

/// Robots per group for a batch of `n` on `threads` threads: a wide group
/// of [`LANES`] where every thread gets at least two (one thread, or a
/// large batch), else [`NARROW`]. Wide groups step faster (their Elman
/// step interleaves two groups of 8), but two of them on two threads could
/// not be shared out evenly: a MAP-Elites generation of 32 children took
/// ×1.02–1.17 the wall time in groups of 16 than in groups of 8 (4 runs).
fn group_size(n: usize, threads: usize) -> usize {
    if threads <= 1 || n >= 2 * threads * LANES {
        LANES
    } else {
        NARROW
    }
}

#[derive(Debug, Clone)]
pub struct Neurocontrol {
    pub maze: Arc<Maze>,
    pub params: RobotParams,
    /// What [`Task::evaluate_with_descriptors`] writes (the arc-length
    /// resampling unless set).
    pub descriptor: descriptor::Kind,
}

impl Neurocontrol {
    pub fn new(maze: Arc<Maze>, params: RobotParams) -> Result<Neurocontrol> {
        params.check()?;
        Ok(Neurocontrol {
            maze,
            params,
            descriptor: descriptor::Kind::default(),
        })
    }

    /// The paper's set-up (see [`RobotParams::paper`]) with start heading
    /// `heading_deg` and `steps` steps.
    pub fn paper(maze: Arc<Maze>, heading_deg: f64, steps: usize) -> Result<Neurocontrol> {
        let mut p = RobotParams::paper(&maze);
        p.heading = heading_deg.to_radians();
        p.steps = steps;
        Neurocontrol::new(maze, p)
    }

    fn robot(&self) -> Robot<'_> {
        Robot::new(&self.maze, &self.params)
    }

    /// Run up to [`LANES`] genomes side by side and fill their slots; with
    /// `width` > 0, also write each one's descriptor (`width / 2` points)
    /// into its row of `descriptors`.
    fn evaluate_group(
        &self,
        genomes: &[f64],
        slots: Vec<Slot<'_>>,
        descriptors: &mut [f64],
        width: usize,
    ) {
        let robot = self.robot();
        TRAJ.with(|buf| {
            let mut trajs = buf.borrow_mut();
            self.clear_trajectories(&mut trajs);
            let outs = robot.rollout_lanes(genomes, |l, p| trajs[l].push(p));
            self.write_group(slots, outs, &trajs, descriptors, width);
        })
    }

    /// One empty trajectory buffer per lane, each with room for a rollout.
    fn clear_trajectories(&self, trajs: &mut Vec<Vec<[f64; 2]>>) {
        trajs.resize_with(LANES, Vec::new);
        for t in trajs.iter_mut() {
            t.clear();
            t.reserve(self.params.steps + 1);
        }
    }

    /// Fill a finished group's slots from its rollouts and trajectories;
    /// with `width` > 0 also each lane's descriptor row.
    fn write_group(
        &self,
        slots: Vec<Slot<'_>>,
        outs: [Rollout; LANES],
        trajs: &[Vec<[f64; 2]>],
        descriptors: &mut [f64],
        width: usize,
    ) {
        for (l, ((slot, out), traj)) in slots.into_iter().zip(outs).zip(trajs).enumerate() {
            slot.write_outcome(&self.maze, true, out.length, traj);
            if width > 0 {
                let d = &mut descriptors[l * width..(l + 1) * width];
                self.descriptor.write(traj, self.maze.size(), d);
            }
        }
    }

    /// Evaluate `groups` (each up to [`LANES`] genomes, their slots and
    /// descriptor rows) on `threads` threads, in pieces of [`PIECE`] steps:
    /// a thread always takes the free group with the most steps left, so
    /// the groups advance together and the last pieces of all of them are
    /// shared out, rather than whole rollouts (with a few groups per thread,
    /// whole rollouts left one thread idle while another ran the last one:
    /// 1.7x on 2 threads instead of 2x). `bufs`: one set of trajectory
    /// buffers per group, reused across waves. The bits do not depend on
    /// the pieces or the threads.
    fn evaluate_wave<'s>(
        &self,
        groups: Vec<(&[f64], Vec<Slot<'s>>, &'s mut [f64])>,
        bufs: &mut [Vec<Vec<[f64; 2]>>],
        width: usize,
        threads: usize,
    ) {
        let robot = self.robot();
        struct Group<'r, 's, 'b> {
            run: LaneRollout<'r>,
            trajs: &'b mut Vec<Vec<[f64; 2]>>,
            slots: Vec<Slot<'s>>,
            desc: &'s mut [f64],
        }
        struct Release<'a> {
            left: &'a AtomicUsize,
            busy: &'a AtomicBool,
            now: usize,
        }
        impl Drop for Release<'_> {
            fn drop(&mut self) {
                let now = if std::thread::panicking() {
                    0
                } else {
                    self.now
                };
                self.left.store(now, Ordering::Release);
                self.busy.store(false, Ordering::Release);
            }
        }
        let states: Vec<(Mutex<Group<'_, 's, '_>>, AtomicUsize, AtomicBool)> = groups
            .into_iter()
            .zip(bufs.iter_mut())
            .map(|((g, slots, desc), trajs)| {
                self.clear_trajectories(trajs);
                let run = robot.start_lanes(g, |l, p| trajs[l].push(p));
                let left = AtomicUsize::new(run.steps_left());
                let group = Group {
                    run,
                    trajs,
                    slots,
                    desc,
                };
                (Mutex::new(group), left, AtomicBool::new(false))
            })
            .collect();
        let work = || loop {
            // The free, unfinished group with the most steps left. When
            // every unfinished group is another thread's, this thread is not
            // needed: each of them goes back to a free group after its
            // piece, its own among them.
            let mut pick = None;
            let mut most = 0;
            for (i, (_, left, busy)) in states.iter().enumerate() {
                let left = left.load(Ordering::Acquire);
                if left > most && !busy.load(Ordering::Acquire) {
                    (pick, most) = (Some(i), left);
                }
            }
            let Some(i) = pick else { return };
            let (group, left, busy) = &states[i];
            if busy
                .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
                .is_err()
            {
                continue;
            }
            // Publishes the steps left and frees the group when the piece is
            // done, or, should it panic, marks the group finished so that no
            // thread waits for it (the panic then reaches the caller).
            let mut release = Release { left, busy, now: 0 };
            let mut g = group.lock().unwrap_or_else(|e| e.into_inner());
            let Group {
                run,
                trajs,
                slots,
                desc,
                ..
            } = &mut *g;
            // (A stale count may have picked a group finished meanwhile:
            // then there is nothing to do.)
            let was_left = run.steps_left();
            run.advance(PIECE, |l, p| trajs[l].push(p));
            release.now = run.steps_left();
            if release.now == 0 && was_left > 0 {
                self.write_group(std::mem::take(slots), run.finish(), trajs, desc, width);
            }
        };
        let workers = threads.min(states.len());
        (0..workers).into_par_iter().for_each(|_| work());
    }

    /// The trajectories of a batch: n × (steps + 1) × 2, flat, in parallel.
    pub fn trajectories(&self, genomes: &[f64]) -> Result<Vec<f64>> {
        let n = batch::check_genomes(genomes, N_WEIGHTS)?;
        let k = 2 * (self.params.steps + 1);
        // At most 2^28 numbers (2 GiB) in one answer.
        let total = n.checked_mul(k).filter(|t| *t <= 1 << 28).ok_or_else(|| {
            crate::Error::Invalid(format!(
                "{n} trajectories of {} points are too many to return at once \
                 (over 2 GiB); ask for them in smaller batches",
                self.params.steps + 1
            ))
        })?;
        let mut out: Vec<f64> = crate::memory::zeroed(total, "the trajectories")?;
        let robot = self.robot();
        crate::parallel::install(|| {
            genomes
                .par_chunks(LANES * N_WEIGHTS)
                .zip(out.par_chunks_mut((LANES * k).max(1)))
                .for_each(|(g, o)| {
                    let mut at = [0; LANES];
                    robot.rollout_lanes(g, |l, p| {
                        let i = l * k + at[l];
                        o[i] = p[0];
                        o[i + 1] = p[1];
                        at[l] += 2;
                    });
                })
        });
        Ok(out)
    }

    /// The batch in groups of robots run side by side (see [`group_size`]),
    /// in parallel over the groups; with `width` > 0 also each trajectory's
    /// descriptor (`width / 2` points).
    fn evaluate_lanes(&self, genomes: &[f64], width: usize) -> Result<Evaluation> {
        let n = batch::check_genomes(genomes, N_WEIGHTS)?;
        let nr = self.maze.rings().len();
        let mut ev = Evaluation::new(n, MAZE_MEASURES, &[]);
        let mut all_exits: Vec<i64> = vec![0; n * nr];
        let mut all_escaped = vec![false; n];
        let total = n.checked_mul(width).ok_or_else(|| {
            crate::Error::Memory(format!("{n} descriptors of {width} numbers are too many"))
        })?;
        let mut desc: Vec<f64> = crate::memory::zeroed(total, "the descriptors")?;
        // Dummy one-byte rows keep the zip aligned when there are no rings.
        let mut no_exits = vec![0i64; if nr == 0 { n } else { 0 }];
        let (exits, w): (&mut [i64], usize) = if nr == 0 {
            (&mut no_exits, 1)
        } else {
            (&mut all_exits, nr)
        };
        // Likewise for the descriptors when none are asked for.
        let mut no_desc = vec![0.0f64; if width == 0 { n } else { 0 }];
        let (descs, dw): (&mut [f64], usize) = if width == 0 {
            (&mut no_desc, 1)
        } else {
            (&mut desc, width)
        };
        // Each group's output rows and descriptor rows.
        let threads = crate::parallel::num_threads();
        let per = group_size(n, threads);
        let mut groups: Vec<(&[f64], Vec<Slot<'_>>, &mut [f64])> = genomes
            .chunks(per * N_WEIGHTS)
            .zip(ev.valid.chunks_mut(per))
            .zip(ev.objective.chunks_mut(per))
            .zip(ev.measures.chunks_mut(MAZE_MEASURES * per))
            .zip(exits.chunks_mut(per * w))
            .zip(all_escaped.chunks_mut(per))
            .zip(descs.chunks_mut(per * dw))
            .map(
                |((((((g, valid), objective), measures), exits), escaped), d)| {
                    let slots = valid
                        .iter_mut()
                        .zip(objective.iter_mut())
                        .zip(measures.chunks_mut(MAZE_MEASURES))
                        .zip(exits.chunks_mut(w))
                        .zip(escaped.iter_mut())
                        .map(|((((valid, objective), measures), exits), escaped)| Slot {
                            valid,
                            objective,
                            measures,
                            exits: &mut exits[..nr],
                            escaped,
                        })
                        .collect();
                    (g, slots, d)
                },
            )
            .collect();
        crate::parallel::install(|| {
            if threads == 1 || groups.len() == 1 {
                for (g, slots, d) in groups.drain(..) {
                    self.evaluate_group(g, slots, d, width);
                }
            } else {
                // Waves of a few groups per thread: each wave is shared out
                // piece by piece, so its groups end together.
                let wave = 8 * threads;
                let mut bufs: Vec<Vec<Vec<[f64; 2]>>> = vec![];
                while !groups.is_empty() {
                    let now: Vec<_> = groups.drain(..wave.min(groups.len())).collect();
                    bufs.resize_with(now.len(), Vec::new);
                    self.evaluate_wave(now, &mut bufs, width, threads);
                }
            }
        });
        let ev = batch::maze_evaluation(ev, nr, all_exits, all_escaped);
        Ok(ev.with_descriptors(width, desc))
    }

    /// Sensor values at the given poses: `positions` flat (x, y) pairs,
    /// `headings` in radians; n × 7 values, flat.
    pub fn sensors(&self, positions: &[f64], headings: &[f64]) -> Result<Vec<f64>> {
        if positions.len() != 2 * headings.len() {
            return invalid(format!(
                "expected one heading per position, got {} positions and {} headings",
                positions.len() / 2,
                headings.len()
            ));
        }
        if positions.iter().chain(headings).any(|v| !v.is_finite()) {
            return invalid("positions and headings must be finite");
        }
        let robot = self.robot();
        let mut out = Vec::with_capacity(N_IN * headings.len());
        for (p, &h) in positions.chunks_exact(2).zip(headings) {
            out.extend_from_slice(&robot.sensors(&Pose::new(p[0], p[1], h)));
        }
        Ok(out)
    }
}

impl Task for Neurocontrol {
    fn solution_dim(&self) -> usize {
        N_WEIGHTS
    }

    /// `exits` and `escaped` ([`batch::maze_fields`]).
    fn extra_fields(&self) -> Vec<crate::tasks::Field> {
        batch::maze_fields(self.maze.rings().len())
    }

    fn has_descriptors(&self) -> bool {
        true
    }

    /// Evaluate a flat batch of genomes (rows of 92), in parallel over
    /// groups of [`LANES`] robots run side by side.
    fn evaluate(&self, genomes: &[f64]) -> Result<Evaluation> {
        self.evaluate_lanes(genomes, 0)
    }

    /// The trajectories the lane rollouts record, resampled by arc length
    /// and divided by the world size: the same rollouts as
    /// [`Task::evaluate`]'s.
    fn evaluate_with_descriptors(&self, genomes: &[f64], k: usize) -> Result<Evaluation> {
        self.evaluate_lanes(genomes, 2 * descriptor::check_points(k)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maze::multimodal::multimodal;

    fn task(steps: usize) -> Neurocontrol {
        Neurocontrol::paper(Arc::new(multimodal()), 30.0, steps).unwrap()
    }

    fn genomes(n: usize, scale: f64, seed: u64) -> Vec<f64> {
        crate::rng::Rng::new(seed).vec(n * N_WEIGHTS, -scale, scale)
    }

    #[test]
    fn zero_genome_and_bad_batches() {
        let t = task(1000);
        let ev = t.evaluate(&[0.0; 92]).unwrap();
        assert_eq!(ev.objective, vec![0.0]);
        assert_eq!(ev.measures, vec![0.5, 0.5]);
        assert_eq!(batch::exits_of(&ev), &[0, 0, 0]);
        assert_eq!(ev.valid, vec![true]);
        assert!(t.evaluate(&[0.0; 91]).is_err());
        let mut g = vec![0.0; 92];
        g[5] = f64::INFINITY;
        assert!(t.evaluate(&g).is_err());
        assert!(t.trajectories(&g).is_err());
        assert_eq!(t.evaluate(&[]).unwrap().n, 0);
        let mut p = RobotParams::paper(&multimodal());
        p.radius = -1.0;
        assert!(Neurocontrol::new(Arc::new(multimodal()), p).is_err());
    }

    #[test]
    fn lane_evaluation_equals_the_scalar_reference() {
        // Batches of 1, 9 (not a multiple of the lanes) and 20 genomes, wide
        // and narrow, against one `Robot::rollout` per genome.
        let t = task(500);
        let robot = t.robot();
        for (n, scale) in [(1, 3.0), (9, 3.0), (20, 0.3)] {
            let g = genomes(n, scale, 40 + n as u64);
            let want = batch::evaluate(&g, N_WEIGHTS, 3, |g, slot| {
                let mut traj = vec![];
                let out = robot.rollout(g, |p| traj.push(p));
                slot.write_outcome(&t.maze, true, out.length, &traj);
            })
            .unwrap();
            assert_eq!(t.evaluate(&g).unwrap(), want);
            let mut tr = vec![];
            for g in g.chunks(N_WEIGHTS) {
                robot.rollout(g, |p| tr.extend(p));
            }
            assert_eq!(t.trajectories(&g).unwrap(), tr);
        }
    }

    #[test]
    fn groups_are_wide_unless_threads_would_go_short() {
        // One thread: always wide (a part-full wide group is still one
        // group). Two threads: wide once each gets two wide groups.
        assert_eq!(group_size(5, 1), LANES);
        assert_eq!(group_size(32, 1), LANES);
        assert_eq!(group_size(32, 2), NARROW);
        assert_eq!(group_size(63, 2), NARROW);
        assert_eq!(group_size(64, 2), LANES);
        assert_eq!(group_size(95, 3), NARROW);
        assert_eq!(group_size(96, 3), LANES);
    }

    #[test]
    fn trajectories_match_evaluation_and_threads_do_not_matter() {
        let t = task(300);
        let g = genomes(27, 3.0, 7);
        let run = || (t.evaluate(&g).unwrap(), t.trajectories(&g).unwrap());
        let (ev1, tr1) = crate::parallel::with_threads(1, run);
        for threads in [2, 3] {
            let (ev, tr) = crate::parallel::with_threads(threads, run);
            assert_eq!(ev1, ev);
            assert_eq!(tr1, tr);
        }
        assert_eq!(tr1.len(), 27 * 301 * 2);
        for (i, tr) in tr1.chunks(602).enumerate() {
            let pts: Vec<[f64; 2]> = tr.chunks(2).map(|c| [c[0], c[1]]).collect();
            let len: f64 = pts
                .windows(2)
                .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                .sum();
            assert!((len - ev1.objective[i]).abs() < 1e-9);
            assert_eq!(ev1.measures[2 * i], pts[300][0] / 400.0);
            let (ex, esc) = t.maze.exits(&pts);
            let ex: Vec<i64> = ex.iter().map(|&e| i64::from(e)).collect();
            assert_eq!(&ex[..], &batch::exits_of(&ev1)[3 * i..3 * i + 3]);
            assert_eq!(esc, batch::escaped_of(&ev1)[i]);
        }
        // More groups than a wave of 2 threads holds (8 per thread), the
        // last group part-full, with descriptors: the waves and the pieces
        // give the one-thread bits.
        let short = task(120);
        let n = 2 * 8 * LANES + 2 * LANES + 3;
        let many = genomes(n, 3.0, 9);
        let run = || short.evaluate_with_descriptors(&many, 8).unwrap();
        let one = crate::parallel::with_threads(1, run);
        assert_eq!(one.n, n);
        for threads in [2, 3] {
            assert_eq!(crate::parallel::with_threads(threads, run), one);
        }
    }
}
