//! The benches' timing helpers (benches/maze.rs, benches/robot.rs,
//! benches/robot_ablation.rs).

/// Timed rounds of a summary: `UDQD_BENCH_ROUNDS`, else `default`.
pub fn rounds(default: usize) -> usize {
    std::env::var("UDQD_BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(default)
}

/// CPU time of this process (all threads, finished ones included),
/// seconds; NaN if the clock cannot be read. On a shared machine the wall
/// time of a one-thread run includes time the thread waited for a core;
/// its CPU time does not.
#[allow(dead_code)] // not every bench uses both clocks
pub fn process_cpu() -> f64 {
    cpu_seconds(libc::CLOCK_PROCESS_CPUTIME_ID)
}

/// CPU time of the calling thread, seconds; NaN if the clock cannot be
/// read.
#[allow(dead_code)]
pub fn thread_cpu() -> f64 {
    cpu_seconds(libc::CLOCK_THREAD_CPUTIME_ID)
}

fn cpu_seconds(clock: libc::clockid_t) -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid clock id and a valid pointer to a timespec.
    let rc = unsafe { libc::clock_gettime(clock, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64
}
