//! fastsim-format maps: binary PBM (P4), 1 = wall. The bitmap becomes wall
//! geometry: every boundary between a wall pixel and free space (or the image
//! edge) is an edge, and collinear neighbouring edges merge into one segment.

use super::{Maze, Ring, Walls};
use crate::error::{Error, Result};
use crate::memory;

/// Decoded bitmap: `true` = wall, row-major, `height` rows of `width`.
pub struct Bitmap {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<bool>,
}

fn perr<T>(msg: impl Into<String>) -> Result<T> {
    Err(Error::Parse(format!("malformed PBM: {}", msg.into())))
}

/// Parse a P4 PBM file's bytes.
pub fn parse(bytes: &[u8]) -> Result<Bitmap> {
    if bytes.len() < 2 || &bytes[..2] != b"P4" {
        return perr("expected the magic number 'P4' (binary PBM) at the start");
    }
    let mut pos = 2;
    let mut fields = [0usize; 2];
    for f in fields.iter_mut() {
        // Whitespace and '#' comments before each header field.
        loop {
            match bytes.get(pos) {
                Some(b'#') => {
                    while bytes.get(pos).is_some_and(|&c| c != b'\n') {
                        pos += 1;
                    }
                }
                Some(c) if c.is_ascii_whitespace() => pos += 1,
                _ => break,
            }
        }
        let start = pos;
        while bytes.get(pos).is_some_and(|c| c.is_ascii_digit()) {
            pos += 1;
        }
        let text = std::str::from_utf8(&bytes[start..pos]).unwrap_or("");
        *f = match text.parse::<usize>() {
            Ok(v) if v > 0 && v <= 1 << 16 => v,
            _ => return perr("expected a positive width and height (at most 65536) in the header"),
        };
    }
    if !bytes.get(pos).is_some_and(|c| c.is_ascii_whitespace()) {
        return perr("expected one whitespace character after the height");
    }
    pos += 1;
    let [width, height] = fields;
    let row_bytes = width.div_ceil(8);
    let data = &bytes[pos..];
    if data.len() < row_bytes * height {
        return perr(format!(
            "{width}x{height} needs {} bytes of pixel data, found {}",
            row_bytes * height,
            data.len()
        ));
    }
    let mut pixels: Vec<bool> =
        memory::zeroed(width * height, &format!("a {width}x{height} bitmap"))?;
    for i in 0..height {
        for j in 0..width {
            let byte = data[i * row_bytes + j / 8];
            pixels[i * width + j] = (byte >> (7 - (j % 8))) & 1 == 1;
        }
    }
    Ok(Bitmap {
        width,
        height,
        pixels,
    })
}

impl Bitmap {
    fn wall(&self, i: isize, j: isize) -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < self.height
            && (j as usize) < self.width
            && self.pixels[i as usize * self.width + j as usize]
    }

    /// Call `f` with every boundary segment in pixel units, merged along
    /// rows and columns.
    pub fn for_each_boundary_segment(&self, mut f: impl FnMut([f64; 2], [f64; 2])) {
        let (h, w) = (self.height as isize, self.width as isize);
        // Horizontal edges on the line y = i, between rows i-1 and i.
        for i in 0..=h {
            let mut run: Option<isize> = None;
            for j in 0..=w {
                let edge = j < w && self.wall(i - 1, j) != self.wall(i, j);
                match (edge, run) {
                    (true, None) => run = Some(j),
                    (false, Some(j0)) => {
                        f([j0 as f64, i as f64], [j as f64, i as f64]);
                        run = None;
                    }
                    _ => {}
                }
            }
        }
        // Vertical edges on the line x = j, between columns j-1 and j.
        for j in 0..=w {
            let mut run: Option<isize> = None;
            for i in 0..=h {
                let edge = i < h && self.wall(i, j - 1) != self.wall(i, j);
                match (edge, run) {
                    (true, None) => run = Some(i),
                    (false, Some(i0)) => {
                        f([j as f64, i0 as f64], [j as f64, i as f64]);
                        run = None;
                    }
                    _ => {}
                }
            }
        }
    }
}

/// Bytes a maze of `n` two-point walls needs while it is built: its points
/// and wall ends, the segment list, the grid's segments and about 1.5
/// per-cell copies of each (`grid.rs`).
fn maze_bytes(n: usize) -> u128 {
    let seg = memory::bytes_of::<[[f64; 2]; 2]>(n);
    2 * seg + memory::bytes_of::<usize>(n) + seg + seg + seg * 3 / 2
}

/// A maze from PBM bytes. `size` is the world size the bitmap spans (default:
/// one unit per pixel); `start` defaults to the world centre. The walls are
/// counted before they are stored, so a bitmap whose maze would not fit in
/// memory is an [`Error::Memory`] naming the size, before anything big is
/// allocated.
pub fn from_pbm(
    bytes: &[u8],
    size: Option<[f64; 2]>,
    start: Option<[f64; 2]>,
    rings: Vec<Ring>,
) -> Result<Maze> {
    let bmp = parse(bytes)?;
    let size = size.unwrap_or([bmp.width as f64, bmp.height as f64]);
    let (sx, sy) = (size[0] / bmp.width as f64, size[1] / bmp.height as f64);
    let mut n = 0usize;
    bmp.for_each_boundary_segment(|_, _| n += 1);
    memory::check_fits(
        maze_bytes(n),
        &format!(
            "the maze of this {}x{} PBM ({n} wall segments)",
            bmp.width, bmp.height
        ),
    )?;
    let mut walls = Walls::with_capacity(n, 2 * n)?;
    bmp.for_each_boundary_segment(|a, b| {
        walls.push(&[[a[0] * sx, a[1] * sy], [b[0] * sx, b[1] * sy]]);
    });
    drop(bmp);
    let start = start.unwrap_or([size[0] / 2.0, size[1] / 2.0]);
    Maze::new(size, start, walls, rings)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pbm(w: usize, h: usize, rows: &[&[u8]]) -> Vec<u8> {
        let mut b = format!("P4\n# test\n{w} {h}\n").into_bytes();
        for r in rows {
            b.extend_from_slice(r);
        }
        b
    }

    #[test]
    fn block_becomes_its_outline() {
        // 8x3 image, a 2x1 wall block at columns 3..5 of row 1.
        let bytes = pbm(8, 3, &[&[0b0000_0000], &[0b0001_1000], &[0]]);
        let m = from_pbm(&bytes, None, None, vec![]).unwrap();
        assert_eq!(m.num_segments(), 4);
        assert!((m.raycast([0.0, 1.5], 0.0, 10.0) - 3.0).abs() < 1e-12);
        assert!((m.raycast([8.0, 1.5], std::f64::consts::PI, 10.0) - 3.0).abs() < 1e-12);
        assert!(m.raycast([0.0, 0.5], 0.0, 10.0).is_infinite());
    }

    #[test]
    fn malformed_files_are_errors() {
        assert!(parse(b"P1\n1 1\n1").is_err());
        assert!(parse(b"P4\n0 1\n\x00").is_err());
        assert!(parse(b"P4\n16 2\n\x00\x00").is_err());
        assert!(parse(b"P4\n8").is_err());
    }
}
