//! Behaviour descriptors of the maze tasks (docs/design.md §8): a path or
//! trajectory resampled by arc length to `k` points, divided by the world
//! size like the measures, so the selection model can work on what a
//! solution *does* instead of its genome.
//!
//! The descriptor is written in the same batched evaluation that produces
//! the objective ([`evaluate`]): the points a rollout records are summarised
//! while they are at hand, never rolled out a second time.

use super::batch::{self, Evaluation, Slot};
use crate::error::{invalid, Result};

/// Points per descriptor by default (64 numbers).
pub const DEFAULT_POINTS: usize = 32;
/// Most points a descriptor may have.
pub const MAX_POINTS: usize = 1 << 16;

/// Check a descriptor's number of points: 2 ..= [`MAX_POINTS`] (the first
/// and the last point of the path are always among them).
pub fn check_points(k: usize) -> Result<usize> {
    if !(2..=MAX_POINTS).contains(&k) {
        return invalid(format!(
            "a descriptor needs between 2 and {MAX_POINTS} points, got {k}"
        ));
    }
    Ok(k)
}

/// Resample the polyline `points` at `out.len() / 2` points of equal arc
/// length (the first and the last point included), each divided by `size`:
/// `out` = x0, y0, x1, y1, … Zero-length segments (a robot stuck on a wall)
/// are skipped; a polyline of length 0 (or a single point) gives its first
/// point k times; an empty one or a non-finite length gives NaN.
pub fn resample(points: &[[f64; 2]], size: [f64; 2], out: &mut [f64]) {
    let k = out.len() / 2;
    let total: f64 = points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    if points.is_empty() || !total.is_finite() {
        out.fill(f64::NAN);
        return;
    }
    let scale = |p: [f64; 2], o: &mut [f64]| {
        o[0] = p[0] / size[0];
        o[1] = p[1] / size[1];
    };
    if total == 0.0 || k < 2 {
        for o in out.chunks_exact_mut(2) {
            scale(points[0], o);
        }
        return;
    }
    // Walk the segments once; `done` is the arc length before segment `seg`.
    let (mut seg, mut done) = (0usize, 0.0f64);
    let last = points.len() - 1;
    for (j, o) in out.chunks_exact_mut(2).enumerate() {
        if j == k - 1 {
            scale(points[last], o); // exactly the end, whatever the rounding
            break;
        }
        let target = total * j as f64 / (k - 1) as f64;
        let mut len =
            (points[seg + 1][0] - points[seg][0]).hypot(points[seg + 1][1] - points[seg][1]);
        while seg + 1 < last && (done + len < target || len == 0.0) {
            done += len;
            seg += 1;
            len = (points[seg + 1][0] - points[seg][0]).hypot(points[seg + 1][1] - points[seg][1]);
        }
        let t = if len > 0.0 {
            ((target - done) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (points[seg], points[seg + 1]);
        scale([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], o);
    }
}

/// Evaluate every row of `genomes` (width `dim`) with `f`, in parallel, as
/// `batch::evaluate` does, and give `f` the row's descriptor slot (2·`k`
/// numbers) as well. Each row writes only its own slots, so the result does
/// not depend on the number of threads. The descriptors are the
/// evaluation's (n × 2k, flat).
pub fn evaluate<F>(
    genomes: &[f64],
    dim: usize,
    n_rings: usize,
    k: usize,
    f: F,
) -> Result<Evaluation>
where
    F: Fn(&[f64], Slot<'_>, &mut [f64]) + Sync,
{
    let k = check_points(k)?;
    batch::evaluate_rows(genomes, dim, n_rings, 2 * k, 1, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(points: &[[f64; 2]], k: usize) -> Vec<[f64; 2]> {
        let mut out = vec![0.0; 2 * k];
        resample(points, [1.0, 1.0], &mut out);
        out.chunks(2).map(|c| [c[0], c[1]]).collect()
    }

    fn close(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(p, q)| (p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12)
    }

    #[test]
    fn straight_line_gives_evenly_spaced_points() {
        let got = run(&[[0.0, 0.0], [10.0, 0.0]], 6);
        let want: Vec<[f64; 2]> = (0..6).map(|j| [2.0 * j as f64, 0.0]).collect();
        assert!(close(&got, &want), "{got:?}");
    }

    #[test]
    fn l_shaped_path_turns_the_corner_at_the_right_arc_length() {
        // 0 → (3, 0) → (3, 1): length 4, 5 points every 1 unit.
        let got = run(&[[0.0, 0.0], [3.0, 0.0], [3.0, 1.0]], 5);
        let want = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [3.0, 1.0]];
        assert!(close(&got, &want), "{got:?}");
        // 3 points: the start, half way (2, 0), the end.
        let got = run(&[[0.0, 0.0], [3.0, 0.0], [3.0, 1.0]], 3);
        assert!(
            close(&got, &[[0.0, 0.0], [2.0, 0.0], [3.0, 1.0]]),
            "{got:?}"
        );
    }

    #[test]
    fn repeated_points_and_zero_length_paths() {
        // A robot that sat still on the way: the pauses do not count.
        let got = run(
            &[[0.0, 0.0], [0.0, 0.0], [4.0, 0.0], [4.0, 0.0], [4.0, 4.0]],
            3,
        );
        assert!(
            close(&got, &[[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]),
            "{got:?}"
        );
        let got = run(&[[5.0, 7.0], [5.0, 7.0], [5.0, 7.0]], 4);
        assert!(close(&got, &[[5.0, 7.0]; 4]));
        let got = run(&[[5.0, 7.0]], 2);
        assert!(close(&got, &[[5.0, 7.0]; 2]));
        let mut out = vec![0.0; 4];
        resample(&[], [1.0, 1.0], &mut out);
        assert!(out.iter().all(|v| v.is_nan()));
    }

    #[test]
    fn points_are_divided_by_the_world_size() {
        let mut out = vec![0.0; 4];
        resample(&[[100.0, 200.0], [300.0, 200.0]], [400.0, 400.0], &mut out);
        assert_eq!(out, vec![0.25, 0.5, 0.75, 0.5]);
    }

    #[test]
    fn bad_point_counts_are_errors() {
        assert!(check_points(1).is_err());
        assert!(check_points(MAX_POINTS + 1).is_err());
        assert_eq!(check_points(32).unwrap(), 32);
    }
}

#[cfg(test)]
mod task_tests {
    use std::sync::Arc;

    use super::*;
    use crate::maze::multimodal::multimodal;
    use crate::tasks::neurocontrol::Neurocontrol;
    use crate::tasks::planner::PathPlanning;
    use crate::tasks::Task;

    #[test]
    fn planning_descriptors_come_with_the_same_evaluation() {
        let t = PathPlanning::new(Arc::new(multimodal()), 7).unwrap();
        let g = crate::rng::Rng::new(3).vec(20 * 14, -60.0, 60.0);
        let mut ev = t.evaluate_with_descriptors(&g, 8).unwrap();
        assert_eq!(ev.descriptor_width, 16);
        let d = std::mem::take(&mut ev.descriptors);
        ev.descriptor_width = 0;
        // Invalid paths report NaN objectives, so compare as printed (NaN == NaN there).
        assert_eq!(format!("{ev:?}"), format!("{:?}", t.evaluate(&g).unwrap()));
        let paths = t.paths(&g).unwrap();
        for (i, p) in paths.chunks(16).enumerate() {
            let pts: Vec<[f64; 2]> = p.chunks(2).map(|c| [c[0], c[1]]).collect();
            let mut want = vec![0.0; 16];
            resample(&pts, [400.0, 400.0], &mut want);
            assert_eq!(&d[16 * i..16 * (i + 1)], &want[..]);
        }
    }

    #[test]
    fn control_descriptors_come_with_the_same_evaluation_for_any_thread_count() {
        let t = Neurocontrol::paper(Arc::new(multimodal()), 90.0, 200).unwrap();
        let g = crate::rng::Rng::new(5).vec(12 * 92, -3.0, 3.0);
        let run = || t.evaluate_with_descriptors(&g, 32).unwrap();
        let mut ev1 = crate::parallel::with_threads(1, run);
        let ev2 = crate::parallel::with_threads(2, run);
        assert_eq!(ev1, ev2);
        let d1 = std::mem::take(&mut ev1.descriptors);
        ev1.descriptor_width = 0;
        assert_eq!(ev1, t.evaluate(&g).unwrap());
        let tr = t.trajectories(&g).unwrap();
        for (i, p) in tr.chunks(402).enumerate() {
            let pts: Vec<[f64; 2]> = p.chunks(2).map(|c| [c[0], c[1]]).collect();
            let mut want = vec![0.0; 64];
            resample(&pts, [400.0, 400.0], &mut want);
            assert_eq!(&d1[64 * i..64 * (i + 1)], &want[..]);
        }
        assert!(t.evaluate_with_descriptors(&g, 1).is_err());
    }
}
