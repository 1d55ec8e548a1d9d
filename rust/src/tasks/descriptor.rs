//! Behaviour descriptors of the maze tasks (docs/design.md §8): a path or
//! trajectory summarised by `k` points, so the selection model can work on
//! what a solution *does* instead of its genome. Two kinds ([`Kind`]): the
//! path resampled at equal steps of arc length (`Arc`, the default), or
//! where the path has led after arc lengths in geometric progression
//! (`Multiscale`).
//!
//! The descriptor is written in the same batched evaluation that produces
//! the objective ([`evaluate`]): the points a rollout records are summarised
//! while they are at hand, never rolled out a second time.

use super::batch::{self, Slot};
use super::Evaluation;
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

/// The length of the polyline `points`, or `None` with `out` filled with
/// NaN when it is empty or its length is not finite.
fn length_or_nan(points: &[[f64; 2]], out: &mut [f64]) -> Option<f64> {
    let total: f64 = points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    if points.is_empty() || !total.is_finite() {
        out.fill(f64::NAN);
        return None;
    }
    Some(total)
}

/// Resample the polyline `points` at `out.len() / 2` points of equal arc
/// length (the first and the last point included), each divided by `size`:
/// `out` = x0, y0, x1, y1, … Zero-length segments (a robot stuck on a wall)
/// are skipped; a polyline of length 0 (or a single point) gives its first
/// point k times; an empty one or a non-finite length gives NaN.
pub fn resample(points: &[[f64; 2]], size: [f64; 2], out: &mut [f64]) {
    let k = out.len() / 2;
    let Some(total) = length_or_nan(points, out) else {
        return;
    };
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

/// Shortest arc length a multiscale descriptor samples, in world sizes
/// (2 units in the 400-unit maze: one robot step at full speed).
pub const MULTISCALE_FIRST: f64 = 1.0 / 200.0;
/// Longest arc length a multiscale descriptor samples, in world sizes (2000
/// units in the 400-unit maze: 1000 robot steps at full speed).
pub const MULTISCALE_LAST: f64 = 5.0;

/// What the numbers of a descriptor are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kind {
    /// The path at `k` equal steps of arc length, first and last point
    /// included, divided by the world size ([`resample`]).
    #[default]
    Arc,
    /// (p(s) − p(0)) / s at `k` arc lengths s in geometric progression from
    /// [`MULTISCALE_FIRST`] to [`MULTISCALE_LAST`] world sizes
    /// ([`multiscale`]).
    Multiscale,
}

impl Kind {
    /// The kind named `name` (`"arc"` or `"multiscale"`).
    pub fn parse(name: &str) -> Result<Kind> {
        match name {
            "arc" => Ok(Kind::Arc),
            "multiscale" => Ok(Kind::Multiscale),
            _ => invalid(format!(
                "descriptor must be \"arc\" or \"multiscale\", got {name:?}"
            )),
        }
    }

    /// Its name, as [`Kind::parse`] reads it.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Arc => "arc",
            Kind::Multiscale => "multiscale",
        }
    }

    /// Write the descriptor of the polyline `points` (world `size`) into
    /// `out` (2 numbers per point).
    pub fn write(self, points: &[[f64; 2]], size: [f64; 2], out: &mut [f64]) {
        match self {
            Kind::Arc => resample(points, size, out),
            Kind::Multiscale => multiscale(points, size, out),
        }
    }
}

/// Where the polyline `points` has led after arc length s, relative to its
/// start and per unit of arc length: (p(s) − p(0)) / s, at `out.len() / 2`
/// arc lengths s_j = s_first · (s_last / s_first)^(j / (k − 1)), s_first =
/// [`MULTISCALE_FIRST`] and s_last = [`MULTISCALE_LAST`] times the larger
/// side of `size`. Beyond the path's end p(s) is its end point, so a path
/// that stops early shrinks towards 0. Every number lies in [−1, 1] and
/// every scale counts alike. Why: with [`resample`]'s equal steps, the
/// first units of a long path (for a robot, which way it left the start)
/// get a point or two of 32 and weigh little in a distance dominated by
/// where the path went later. Zero-length segments are skipped; an empty
/// polyline or a non-finite length gives NaN.
pub fn multiscale(points: &[[f64; 2]], size: [f64; 2], out: &mut [f64]) {
    let k = out.len() / 2;
    if length_or_nan(points, out).is_none() {
        return;
    }
    let world = size[0].max(size[1]);
    let (first, last) = (MULTISCALE_FIRST * world, MULTISCALE_LAST * world);
    let p0 = points[0];
    let end = points.len() - 1;
    // Walk the segments once (the targets grow); `done` is the arc length
    // before segment `seg`.
    let (mut seg, mut done) = (0usize, 0.0f64);
    for (j, o) in out.chunks_exact_mut(2).enumerate() {
        let s = if k < 2 {
            first
        } else {
            first * (last / first).powf(j as f64 / (k - 1) as f64)
        };
        let mut p = points[end];
        while seg < end {
            let (a, b) = (points[seg], points[seg + 1]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            if len > 0.0 && done + len >= s {
                let t = ((s - done) / len).clamp(0.0, 1.0);
                p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                break;
            }
            done += len;
            seg += 1;
        }
        o[0] = (p[0] - p0[0]) / s;
        o[1] = (p[1] - p0[1]) / s;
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

    fn multi(points: &[[f64; 2]], k: usize, size: f64) -> Vec<[f64; 2]> {
        let mut out = vec![0.0; 2 * k];
        multiscale(points, [size, size], &mut out);
        out.chunks(2).map(|c| [c[0], c[1]]).collect()
    }

    #[test]
    fn multiscale_samples_geometric_arc_lengths() {
        // World 200: s = 1, 10, 100, 1000 for 4 points.
        let s = [1.0f64, 10.0, 100.0, 1000.0];
        // A straight path of length 1000 along x: p(s) − p0 = (s, 0), every point (1, 0).
        let got = multi(&[[5.0, 5.0], [1005.0, 5.0]], 4, 200.0);
        assert!(close(&got, &[[1.0, 0.0]; 4]), "{got:?}");
        // An L: 50 units along +x, then 1000 along +y.
        let got = multi(&[[0.0, 0.0], [50.0, 0.0], [50.0, 1000.0]], 4, 200.0);
        let want = [[1.0, 0.0], [1.0, 0.0], [0.5, 0.5], [0.05, 0.95]];
        assert!(close(&got, &want), "{got:?}");
        // A path that pauses, then stops at length 20: beyond it, the end over s.
        let got = multi(
            &[[0.0, 0.0], [0.0, 0.0], [0.0, -20.0], [0.0, -20.0]],
            4,
            200.0,
        );
        let want: Vec<[f64; 2]> = s.iter().map(|&si| [0.0, -si.min(20.0) / si]).collect();
        assert!(close(&got, &want), "{got:?}");
    }

    #[test]
    fn multiscale_of_degenerate_paths() {
        // Length 0: the end is the start, every point is 0.
        assert!(close(
            &multi(&[[3.0, 4.0], [3.0, 4.0]], 3, 400.0),
            &[[0.0, 0.0]; 3]
        ));
        assert!(close(&multi(&[[3.0, 4.0]], 2, 400.0), &[[0.0, 0.0]; 2]));
        let mut out = vec![0.0; 4];
        multiscale(&[], [1.0, 1.0], &mut out);
        assert!(out.iter().all(|v| v.is_nan()));
        multiscale(&[[0.0, 0.0], [f64::NAN, 1.0]], [1.0, 1.0], &mut out);
        assert!(out.iter().all(|v| v.is_nan()));
    }

    #[test]
    fn kinds_parse_by_name() {
        for k in [Kind::Arc, Kind::Multiscale] {
            assert_eq!(Kind::parse(k.name()).unwrap(), k);
        }
        assert!(Kind::parse("time").is_err());
        assert_eq!(Kind::default(), Kind::Arc);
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

    /// Each row of `descriptors` (width `2 k`) is `kind` of the matching
    /// polyline of `polylines` (`points` points each, flat x, y).
    fn assert_rows(kind: Kind, polylines: &[f64], points: usize, descriptors: &[f64], k: usize) {
        for (i, p) in polylines.chunks(2 * points).enumerate() {
            let pts: Vec<[f64; 2]> = p.chunks(2).map(|c| [c[0], c[1]]).collect();
            let mut want = vec![0.0; 2 * k];
            kind.write(&pts, [400.0, 400.0], &mut want);
            assert_eq!(&descriptors[2 * k * i..2 * k * (i + 1)], &want[..]);
        }
    }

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
        assert_rows(Kind::Arc, &t.paths(&g).unwrap(), 8, &d, 8);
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
        assert_rows(Kind::Arc, &t.trajectories(&g).unwrap(), 201, &d1, 32);
        assert!(t.evaluate_with_descriptors(&g, 1).is_err());
    }

    #[test]
    fn each_task_writes_the_kind_it_was_given() {
        let maze = Arc::new(multimodal());
        let mut robot = Neurocontrol::paper(maze.clone(), 90.0, 200).unwrap();
        robot.descriptor = Kind::Multiscale;
        let g = crate::rng::Rng::new(6).vec(9 * 92, -3.0, 3.0);
        let d = robot.evaluate_with_descriptors(&g, 16).unwrap().descriptors;
        assert_rows(
            Kind::Multiscale,
            &robot.trajectories(&g).unwrap(),
            201,
            &d,
            16,
        );
        let mut plan = PathPlanning::new(maze, 7).unwrap();
        plan.descriptor = Kind::Multiscale;
        let g = crate::rng::Rng::new(7).vec(10 * 14, -60.0, 60.0);
        let d = plan.evaluate_with_descriptors(&g, 8).unwrap().descriptors;
        assert_rows(Kind::Multiscale, &plan.paths(&g).unwrap(), 8, &d, 8);
    }
}
