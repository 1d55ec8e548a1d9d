//! The paper's multimodal maze (Fig. 5a): three circular ring walls, 4 units
//! thick, centred on (200, 200), each with three ~42-unit exits. Radii and
//! exit angles were measured from the original 400x400 bitmap (docs/design.md §2).

use super::{Maze, Ring};

pub const CENTER: [f64; 2] = [200.0, 200.0];
pub const SIZE: [f64; 2] = [400.0, 400.0];
pub const WALL_THICKNESS: f64 = 4.0;
/// Largest distance between the polyline and the true circle.
pub const MAX_CHORD_ERROR: f64 = 0.2;

/// (centre radius, exits in degrees) per ring, inner to outer.
pub const RINGS: [(f64, [[f64; 2]; 3]); 3] = [
    (51.8, [[247.0, 293.1], [8.6, 57.7], [122.3, 170.8]]),
    (96.1, [[314.6, 340.4], [77.3, 103.3], [199.8, 225.4]]),
    (138.6, [[261.5, 279.3], [23.4, 41.2], [138.8, 156.9]]),
];

/// Exit centres used by the original code's exit test, ring by ring.
pub const GOALS: [[[f64; 2]; 3]; 3] = [
    [[200.0, 150.0], [243.0, 228.0], [161.0, 225.0]],
    [[282.0, 150.0], [202.0, 296.0], [120.0, 150.0]],
    [[200.0, 60.0], [320.0, 275.0], [85.0, 275.0]],
];

fn arc(center: [f64; 2], r: f64, from_deg: f64, to_deg: f64, step: f64) -> Vec<[f64; 2]> {
    let span = to_deg - from_deg;
    let n = (span.to_radians() / step).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| {
            let a = (from_deg + span * k as f64 / n as f64).to_radians();
            [center[0] + r * a.cos(), center[1] + r * a.sin()]
        })
        .collect()
}

/// Closed outline of a ring wall piece between two angles (degrees, from < to).
fn wall_piece(center: [f64; 2], radius: f64, from_deg: f64, to_deg: f64) -> Vec<[f64; 2]> {
    let (ri, ro) = (radius - WALL_THICKNESS / 2.0, radius + WALL_THICKNESS / 2.0);
    // Chord sagitta r (1 - cos(step / 2)) <= MAX_CHORD_ERROR on the outer face.
    let step = 2.0 * (1.0 - MAX_CHORD_ERROR / ro).acos();
    let mut pts = arc(center, ro, from_deg, to_deg, step);
    let mut inner = arc(center, ri, from_deg, to_deg, step);
    inner.reverse();
    pts.extend(inner);
    pts.push(pts[0]);
    pts
}

/// The rings as exit-test data.
pub fn rings() -> Vec<Ring> {
    RINGS
        .iter()
        .map(|(r, ex)| Ring {
            center: CENTER,
            radius: *r,
            exits: ex.to_vec(),
        })
        .collect()
}

/// The built-in multimodal maze.
pub fn multimodal() -> Maze {
    let mut walls = Vec::new();
    for (radius, exits) in RINGS.iter() {
        let mut ex = exits.to_vec();
        ex.sort_by(|a, b| a[0].total_cmp(&b[0]));
        for k in 0..ex.len() {
            let from = ex[k][1];
            let mut to = ex[(k + 1) % ex.len()][0];
            if to < from {
                to += 360.0;
            }
            walls.push(wall_piece(CENTER, *radius, from, to));
        }
    }
    Maze::new(SIZE, CENTER, walls, rings()).expect("the built-in maze is valid")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_from_centre_hit_ring_one_inner_face() {
        let m = multimodal();
        for deg in [0.0f64, 90.0, 180.0, 200.0] {
            let d = m.raycast(CENTER, deg.to_radians(), 100.0);
            assert!((d - 49.8).abs() < 0.25, "{deg}: {d}");
        }
        // Through the middle of ring-1 exit 1 (270 deg) the ray reaches ring 2.
        let d = m.raycast(CENTER, 270.0f64.to_radians(), 200.0);
        assert!((d - 94.1).abs() < 0.25, "{d}");
    }

    #[test]
    fn polyline_stays_close_to_the_circle() {
        let m = multimodal();
        for w in m.walls() {
            for s in w.windows(2) {
                let mid = [(s[0][0] + s[1][0]) / 2.0, (s[0][1] + s[1][1]) / 2.0];
                let r = (mid[0] - 200.0).hypot(mid[1] - 200.0);
                let on_face = RINGS.iter().any(|(rr, _)| {
                    (r - (rr - 2.0)).abs() <= 0.25 || (r - (rr + 2.0)).abs() <= 0.25
                });
                let radial = (s[0][0] - s[1][0]).hypot(s[0][1] - s[1][1]) <= 4.0 + 1e-9;
                assert!(on_face || radial, "segment {s:?} far from any face");
            }
        }
    }

    #[test]
    fn straight_paths_through_each_exit() {
        let m = multimodal();
        for (k, (_, exits)) in RINGS.iter().enumerate() {
            for (e, [a, b]) in exits.iter().enumerate() {
                let mid = ((a + b) / 2.0).to_radians();
                let r_in = if k == 0 { 0.0 } else { RINGS[k - 1].0 + 10.0 };
                let r_out = RINGS[k].0 + 10.0;
                let p = |r: f64| [200.0 + r * mid.cos(), 200.0 + r * mid.sin()];
                assert!(
                    !m.segment_hits(p(r_in.max(0.0)), p(r_out)),
                    "ring {k} exit {e}"
                );
                let (ex, _) = m.exits(&[CENTER, p(r_out)]);
                assert_eq!(ex[k] as usize, e + 1);
            }
        }
    }
}
