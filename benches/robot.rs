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

const DIM: usize = 92;
const N: usize = 64;
const STEPS: usize = 1000;

use udqd::rng::Rng;

/// Whether the GF(2) polynomial `p` (bit i = coefficient of x^i) of degree
/// `d` is primitive: x has order 2^d - 1 modulo p.
fn primitive(p: u64, d: u32) -> bool {
    let mulmod = |a: u64, b: u64| -> u64 {
        let (mut a, mut b, mut r) = (a, b, 0u64);
        while b != 0 {
            if b & 1 == 1 {
                r ^= a;
            }
            b >>= 1;
            a <<= 1;
            if a >> d & 1 == 1 {
                a ^= p;
            }
        }
        r
    };
    let powmod = |mut e: u64| -> u64 {
        let (mut base, mut r) = (2u64, 1u64);
        while e != 0 {
            if e & 1 == 1 {
                r = mulmod(r, base);
            }
            base = mulmod(base, base);
            e >>= 1;
        }
        r
    };
    let order = (1u64 << d) - 1;
    if powmod(order) != 1 {
        return false;
    }
    let mut n = order;
    let mut q = 2;
    while q * q <= n {
        if n.is_multiple_of(q) {
            if powmod(order / q) == 1 {
                return false;
            }
            while n.is_multiple_of(q) {
                n /= q;
            }
        }
        q += 1;
    }
    n == 1 || n == order || powmod(order / n) != 1
}

/// `n` points of a `dim`-dimensional Sobol sequence (primitive polynomials in
/// order of degree, initial direction numbers 1), scrambled with a random
/// linear matrix scramble and digital shift (as scipy's `Sobol(scramble=True)`
/// does), in [-scale, scale]^dim.
fn sobol(n: usize, dim: usize, scale: f64, rng: &mut Rng) -> Vec<f64> {
    const BITS: usize = 52;
    let mut dirs: Vec<[u64; BITS]> = Vec::with_capacity(dim);
    // Dimension 0: the van der Corput sequence.
    let mut v0 = [0u64; BITS];
    for (k, v) in v0.iter_mut().enumerate() {
        *v = 1u64 << (BITS - 1 - k);
    }
    dirs.push(v0);
    let mut d = 1u32;
    'outer: while dirs.len() < dim {
        for p in (1u64 << d)..(1u64 << (d + 1)) {
            if p & 1 == 0 || !primitive(p, d) {
                continue;
            }
            let s = d as usize;
            let mut v = [0u64; BITS];
            for (k, vk) in v.iter_mut().enumerate().take(s) {
                *vk = 1u64 << (BITS - 1 - k); // m_k = 1
            }
            for k in s..BITS {
                let mut x = v[k - s] ^ (v[k - s] >> s);
                for j in 1..s {
                    if p >> (s - j) & 1 == 1 {
                        x ^= v[k - j];
                    }
                }
                v[k] = x;
            }
            dirs.push(v);
            if dirs.len() == dim {
                break 'outer;
            }
        }
        d += 1;
    }
    // Linear matrix scrambling (Matoušek): each dimension's generator
    // matrix times a random lower-triangular unit matrix, then the shift.
    // Without it, initial direction numbers of 1 leave the dimensions
    // visibly correlated (and the robots less typical).
    let mask = (1u64 << BITS) - 1;
    for v in dirs.iter_mut() {
        let rows: Vec<u64> = (0..BITS)
            .map(|p| (rng.bits() & (mask << (p + 1)) & mask) | (1u64 << p))
            .collect();
        for vk in v.iter_mut() {
            let y = *vk;
            *vk = (0..BITS).fold(0u64, |acc, p| {
                acc | ((((rows[p] & y).count_ones() & 1) as u64) << p)
            });
        }
    }
    let shift: Vec<u64> = (0..dim)
        .map(|_| rng.bits() & ((1u64 << BITS) - 1))
        .collect();
    let mut x = vec![0u64; dim];
    let mut out = Vec::with_capacity(n * dim);
    for i in 0..n {
        if i > 0 {
            let c = (i as u64).trailing_zeros() as usize;
            for (xj, v) in x.iter_mut().zip(&dirs) {
                *xj ^= v[c];
            }
        }
        for (xj, s) in x.iter().zip(&shift) {
            let u = ((xj ^ s) as f64 + 0.5) / (1u64 << BITS) as f64;
            out.push(scale * (2.0 * u - 1.0));
        }
    }
    out
}

fn genomes() -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::new(0x9e3779b97f4a7c15);
    let random: Vec<f64> = (0..N * DIM)
        .map(|_| 3.0 * (2.0 * rng.next() - 1.0))
        .collect();
    let sobol = sobol(N, DIM, 0.3, &mut rng);
    // A Sobol property as a check of the generator: in every dimension the
    // N = 2^6 points fall one into each of N equal bins.
    for d in 0..DIM {
        let mut seen = [false; N];
        for i in 0..N {
            let b = ((sobol[i * DIM + d] + 0.3) / 0.6 * N as f64) as usize;
            assert!(b < N && !seen[b], "Sobol check failed in dimension {d}");
            seen[b] = true;
        }
    }
    (random, sobol)
}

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

/// Timed rounds of the summary: `UDQD_BENCH_ROUNDS`, else `default`.
fn rounds(default: usize) -> usize {
    std::env::var("UDQD_BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(default)
}

/// CPU time of this process (all threads, finished ones included),
/// seconds. On a shared machine the wall time of a one-thread run includes
/// time the thread waited for a core; its CPU time does not.
fn cpu_time() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid clock id and a valid pointer to a timespec.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64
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
