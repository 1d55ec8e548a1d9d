//! What a robot step would cost without its ray casts, or without its
//! casts and `sin_cos` calls: the lane rollouts of the robot bench's
//! genomes, timed as they are and with those calls replayed from a
//! recording (`udqd::tasks::ablation`: the same values, so the same
//! trajectories; every robot's path length and end pose are checked bit
//! for bit). The difference is what the calls cost, the
//! stalls and mispredicted branches around them included.
//!
//! Run: `cargo bench --bench robot_ablation --features ablation`
//! (`UDQD_BENCH_ROUNDS`, default 15, rounds of the three runs in rotated
//! order). One thread; M steps/s from the thread's CPU time, best of the
//! rounds, and the median of the per-round ratios to the computed run.

use std::sync::Arc;

use udqd::maze::multimodal::multimodal;
use udqd::tasks::ablation;
use udqd::tasks::neurocontrol::Neurocontrol;
use udqd::tasks::robot::{Robot, LANES};

#[path = "common/genomes.rs"]
mod genomes;
#[path = "common/timing.rs"]
mod timing;
use genomes::{genomes, DIM, N};
use timing::{rounds, thread_cpu};

const STEPS: usize = 1000;

/// The lane rollouts of `gs` on this thread; every lane's path length and
/// end pose, to check that a replayed run took the recorded paths.
fn rollouts(robot: &Robot<'_>, gs: &[f64]) -> Vec<[f64; 4]> {
    let mut out = vec![];
    for g in gs.chunks(LANES * DIM) {
        let n = g.len() / DIM;
        let r = robot.rollout_lanes(g, |_, p| {
            std::hint::black_box(p);
        });
        out.extend(
            r[..n]
                .iter()
                .map(|r| [r.length, r.end.x, r.end.y, r.end.theta]),
        );
    }
    out
}

fn main() {
    let rounds = rounds(15);
    let task = Neurocontrol::paper(Arc::new(multimodal()), 30.0, STEPS).unwrap();
    let robot = Robot::new(&task.maze, &task.params);
    let (random, sobol) = genomes();
    let steps = (N * STEPS) as f64 / 1e6;
    println!(
        "robot step ablation ({N} genomes x {STEPS} steps, lanes, 1 thread, best of {rounds}; \
         M steps/s per core from CPU time)"
    );
    for (name, gs) in [("random [-3,3]", &random), ("sobol [-0.3,0.3]", &sobol)] {
        ablation::record();
        let want = rollouts(&robot, gs);
        let modes: [(&str, fn()); 3] = [
            ("as computed", ablation::compute),
            ("casts replayed", || ablation::replay(false)),
            ("casts and sin_cos replayed", || ablation::replay(true)),
        ];
        let mut best = [f64::INFINITY; 3];
        let mut ratios: [Vec<f64>; 3] = Default::default();
        for round in 0..rounds {
            let mut t = [0.0; 3];
            for k in 0..3 {
                let m = (k + round) % 3;
                modes[m].1();
                let c = thread_cpu();
                let got = rollouts(&robot, gs);
                t[m] = thread_cpu() - c;
                assert_eq!(
                    got, want,
                    "{}: the robots left the recorded paths",
                    modes[m].0
                );
            }
            for m in 0..3 {
                best[m] = best[m].min(t[m]);
                ratios[m].push(t[0] / t[m]);
            }
        }
        ablation::compute();
        println!("  {name}");
        for m in 0..3 {
            ratios[m].sort_by(f64::total_cmp);
            println!(
                "    {:28} {:5.2} M steps/s, x{:.2} (median per round)",
                modes[m].0,
                steps / best[m],
                ratios[m][rounds / 2]
            );
        }
    }
}
