//! Robot steps per second in the multimodal maze, on random genomes in
//! [-3, 3] and on scrambled Sobol genomes in [-0.3, 0.3] (the paper's initial
//! samples), on 1 and on 2 threads. Run: `cargo bench --bench robot`.
//!
//! A step (`Robot::rollout`, one of a rollout's 1000): read the 7 sensors
//! (3 ray casts and the beacon slice) if the pose changed since they were
//! last read, run the Elman network, move the disc along its arc, and test
//! the new disc against the walls and the world box (a blocked move restores
//! the pose). A robot that stands still (blocked, or both wheels at 0) skips
//! the ray casts, so steps/s depends on how often the robots move: the
//! summary prints the share of steps whose position changed beside steps/s
//! (turning in place also re-reads the sensors but does not count as moved;
//! random genomes practically never do it exactly).
//!
//! Two paths are timed side by side: the scalar reference (`Robot::rollout`,
//! one robot at a time) and the lane path (`Robot::rollout_lanes`, 8 robots
//! side by side in SIMD lanes, what `Neurocontrol::evaluate` runs), each as
//! bare rollouts; then the whole `evaluate` (rollouts, trajectory buffers,
//! exits) on 1 and 2 threads.
//!
//! Criterion's "thrpt" line is steps per second; the summary printed last
//! gives steps/s of each path, the lane/scalar ratio, the moved share and
//! the 1 -> 2 thread scaling, with the load average (the figures are per
//! core only on an otherwise idle machine).

use std::sync::Arc;
use std::time::Instant;

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use rayon::prelude::*;
use udqd::maze::multimodal::multimodal;
use udqd::tasks::neurocontrol::Neurocontrol;
use udqd::tasks::robot::{Robot, LANES};
use udqd::tasks::Task;

const STEPS: usize = 1000;

#[path = "common/genomes.rs"]
mod genomes;
#[path = "common/timing.rs"]
mod timing;
use genomes::{genomes, DIM, N};
use timing::{process_cpu as cpu_time, rounds};

/// Bare rollouts of every genome on the configured threads, by the scalar
/// reference or by the lanes; returns the summed lengths (kept alive).
fn rollouts(task: &Neurocontrol, gs: &[f64], lanes: bool) -> f64 {
    let robot = Robot::new(&task.maze, &task.params);
    udqd::parallel::install(|| {
        if lanes {
            gs.par_chunks(LANES * DIM)
                .map(|g| {
                    let n = g.len() / DIM;
                    let out = robot.rollout_lanes(g, |_, p| {
                        black_box(p);
                    });
                    out[..n].iter().map(|r| r.length).sum::<f64>()
                })
                .sum()
        } else {
            gs.par_chunks(DIM)
                .map(|g| {
                    robot
                        .rollout(g, |p| {
                            black_box(p);
                        })
                        .length
                })
                .sum()
        }
    })
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

fn bench(c: &mut Criterion) {
    let task = Neurocontrol::paper(Arc::new(multimodal()), 30.0, STEPS).unwrap();
    let (random, sobol) = genomes();
    let mut g = c.benchmark_group("robot_steps");
    g.throughput(Throughput::Elements((N * STEPS) as u64));
    g.sample_size(20);
    udqd::parallel::set_num_threads(1).unwrap();
    for (name, gs) in [("random_pm3", &random), ("sobol_pm0.3", &sobol)] {
        for (path, lanes) in [("scalar", false), ("lanes", true)] {
            g.bench_function(format!("{name}_{path}_1thread"), |b| {
                b.iter(|| rollouts(&task, black_box(gs), lanes))
            });
        }
    }
    for threads in [1, 2] {
        udqd::parallel::set_num_threads(threads).unwrap();
        for (name, gs) in [("random_pm3", &random), ("sobol_pm0.3", &sobol)] {
            g.bench_function(format!("{name}_evaluate_{threads}thread"), |b| {
                b.iter(|| task.evaluate(black_box(gs)).unwrap())
            });
        }
    }
    g.finish();

    // Summary: best of a few timed batches (UDQD_BENCH_ROUNDS, default 7:
    // more on a noisy machine), the paths interleaved; wall time and CPU
    // time (per core: CPU time is what counts on a busy machine).
    let rounds = rounds(7);
    let best = |f: &dyn Fn()| -> (f64, f64) {
        let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..rounds {
            let (t, c) = (Instant::now(), cpu_time());
            f();
            wall = wall.min(t.elapsed().as_secs_f64());
            cpu = cpu.min(cpu_time() - c);
        }
        (wall, cpu)
    };
    // Share of steps in which the robot's position changed.
    let moved = |gs: &[f64]| -> f64 {
        let tr = task.trajectories(gs).unwrap();
        let mut n = 0usize;
        for traj in tr.chunks_exact(2 * (STEPS + 1)) {
            for w in traj.chunks_exact(2).collect::<Vec<_>>().windows(2) {
                n += (w[0] != w[1]) as usize;
            }
        }
        n as f64 / (N * STEPS) as f64
    };
    println!(
        "\nsummary ({N} genomes x {STEPS} steps, multimodal maze, best of {rounds}; M steps/s per core \
         from CPU time, wall-clock figure in brackets; load average {}):",
        load()
    );
    let steps = (N * STEPS) as f64 / 1e6;
    for (name, gs) in [("random [-3,3]", &random), ("sobol [-0.3,0.3]", &sobol)] {
        udqd::parallel::set_num_threads(1).unwrap();
        // Let the threads of the pool just replaced exit: a thread that
        // exits during a measurement can set the process clock back.
        std::thread::sleep(std::time::Duration::from_millis(200));
        let scalar = best(&|| {
            black_box(rollouts(&task, gs, false));
        });
        let lanes = best(&|| {
            black_box(rollouts(&task, gs, true));
        });
        let e1 = best(&|| {
            black_box(task.evaluate(gs).unwrap());
        });
        udqd::parallel::set_num_threads(2).unwrap();
        let e2 = best(&|| {
            black_box(task.evaluate(gs).unwrap());
        });
        println!(
            "  {name:18} moved in {:5.1} % of steps\n    1 thread: scalar {:5.2} ({:5.2}), lanes {:5.2} ({:5.2}), \
             lanes / scalar x{:.2} (x{:.2})\n    evaluate: 1 thread {:5.2} ({:5.2}), 2 threads wall {:5.2}, \
             scaling 1 -> 2 threads x{:.2} (wall)",
            100.0 * moved(gs),
            steps / scalar.1,
            steps / scalar.0,
            steps / lanes.1,
            steps / lanes.0,
            scalar.1 / lanes.1,
            scalar.0 / lanes.0,
            steps / e1.1,
            steps / e1.0,
            steps / e2.0,
            e1.0 / e2.0
        );
    }
    println!("  load average after: {}", load());
    udqd::parallel::set_num_threads(0).unwrap();
}

criterion_group!(benches, bench);
criterion_main!(benches);
