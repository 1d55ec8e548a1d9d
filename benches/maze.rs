//! Hot paths of the maze and the path-planning task, single-threaded so the
//! figures are per core. Run: `cargo bench --bench maze`.

use std::sync::Arc;

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use udqd::maze::multimodal::multimodal;
use udqd::tasks::planner::PathPlanning;
use udqd::tasks::Task;

use udqd::rng::Rng;

#[path = "common/timing.rs"]
mod timing;
use timing::{process_cpu as cpu_time, rounds};

fn bench(c: &mut Criterion) {
    udqd::parallel::set_num_threads(1).unwrap();
    let maze = Arc::new(multimodal());
    let task = PathPlanning::new(maze.clone(), 7).unwrap();

    // Random valid genomes: N(0, sigma^2) draws filtered to the valid ones.
    // sigma = 20 is the paper's initialisation (paths near the centre);
    // sigma = 60 gives long paths that reach the outer rings, like elites.
    let mut rng = Rng::new(0x9e3779b97f4a7c15);
    let mut g = c.benchmark_group("planner");
    for sigma in [20.0, 60.0] {
        let mut valid = Vec::new();
        let mut found = 0;
        while found < 4096 {
            let x: Vec<f64> = (0..14)
                .map(|_| (rng.normal() * sigma).clamp(-200.0, 200.0))
                .collect();
            if task.evaluate(&x).unwrap().valid[0] {
                valid.extend_from_slice(&x);
                found += 1;
            }
        }
        g.throughput(Throughput::Elements(found as u64));
        g.bench_function(format!("valid_paths_sigma{sigma}_1thread"), |b| {
            b.iter(|| task.evaluate(black_box(&valid)).unwrap())
        });
    }
    g.finish();

    let rays: Vec<([f64; 2], f64)> = (0..4096)
        .map(|_| {
            let r = 140.0 * rng.next().sqrt();
            let a = std::f64::consts::TAU * rng.next();
            (
                [200.0 + r * a.cos(), 200.0 + r * a.sin()],
                std::f64::consts::TAU * rng.next(),
            )
        })
        .collect();
    // The same maze with the range finders' candidate lists for range 100
    // (built by the first robot on a maze; `Maze::prepare_fans`): every
    // cast below then tests one list instead of walking the grid.
    let listed = multimodal();
    listed.prepare_fans(100.0);
    let cast_all = |maze: &udqd::maze::Maze| {
        let mut s = 0.0;
        for (o, a) in &rays {
            let d = maze.raycast(*o, *a, 100.0);
            s += if d.is_finite() { d } else { 0.0 };
        }
        black_box(s)
    };
    // The same rays given as unit vectors, as the robot's range finders
    // cast them (`Maze::raycast` takes an angle and pays a `sin_cos`,
    // `fastmath::sin_cos`).
    let dirs: Vec<([f64; 2], [f64; 2])> =
        rays.iter().map(|(o, a)| (*o, [a.cos(), a.sin()])).collect();
    let cast_dirs = |maze: &udqd::maze::Maze| {
        let mut s = 0.0;
        for (o, d) in &dirs {
            let d = maze.raycast_dir(*o, *d, 100.0);
            s += if d.is_finite() { d } else { 0.0 };
        }
        black_box(s)
    };
    // Each ray with two more at -45 and +45 degrees from its origin, cast
    // in one call as a robot's three range finders are (`Maze::raycast_fan`).
    let fans: Vec<([f64; 2], [[f64; 2]; 3])> = rays
        .iter()
        .map(|(o, a)| {
            let q = std::f64::consts::FRAC_PI_4;
            (*o, [*a, a - q, a + q].map(|t| [t.cos(), t.sin()]))
        })
        .collect();
    let cast_fans = |maze: &udqd::maze::Maze| {
        let mut s = 0.0;
        for (o, d) in &fans {
            for d in maze.raycast_fan(*o, *d, 100.0) {
                s += if d.is_finite() { d } else { 0.0 };
            }
        }
        black_box(s)
    };
    let mut g = c.benchmark_group("raycast");
    g.throughput(Throughput::Elements(rays.len() as u64));
    g.bench_function("range100", |b| b.iter(|| cast_all(&maze)));
    g.bench_function("range100_dir", |b| b.iter(|| cast_dirs(&maze)));
    g.bench_function("range100_lists", |b| b.iter(|| cast_all(&listed)));
    g.bench_function("range100_dir_lists", |b| b.iter(|| cast_dirs(&listed)));
    g.throughput(Throughput::Elements(3 * fans.len() as u64));
    g.bench_function("range100_fan3", |b| b.iter(|| cast_fans(&maze)));
    g.bench_function("range100_fan3_lists", |b| b.iter(|| cast_fans(&listed)));
    g.finish();

    // Summary: rays per second of CPU time (per core even on a busy
    // machine), best of 21 rounds (UDQD_BENCH_ROUNDS) of 20 passes.
    let rounds = rounds(21);
    let per_core = |f: &dyn Fn() -> f64, n: usize| {
        let mut best = f64::INFINITY;
        for _ in 0..rounds {
            let c0 = cpu_time();
            for _ in 0..20 {
                f();
            }
            best = best.min(cpu_time() - c0);
        }
        20.0 * n as f64 / best / 1e6
    };
    for (name, m) in [
        ("walking the grid", &*maze),
        ("with candidate lists", &listed),
    ] {
        println!(
            "\nsummary: range-100 ray casts per core (CPU time), {name}: by angle {:.2} M/s, \
             by direction {:.2} M/s, in fans of three {:.2} M/s (load average {})",
            per_core(&|| cast_all(m), rays.len()),
            per_core(&|| cast_dirs(m), rays.len()),
            per_core(&|| cast_fans(m), 3 * fans.len()),
            std::fs::read_to_string("/proc/loadavg")
                .unwrap_or_default()
                .trim()
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
