//! Mazes as JSON: `{"size": [w, h], "start": [x, y], "walls": [[[x, y], ...], ...],
//! "rings": [{"center": [x, y], "radius": r, "exits": [[from, to], ...]}]}`.
//! `rings` is optional (no exit test without it).

use serde::{Deserialize, Serialize};

use super::{Maze, Ring};
use crate::error::{Error, Result};

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MazeJson {
    size: [f64; 2],
    start: [f64; 2],
    walls: Vec<Vec<[f64; 2]>>,
    #[serde(default)]
    rings: Vec<Ring>,
}

pub fn from_json(text: &str) -> Result<Maze> {
    let m: MazeJson = serde_json::from_str(text).map_err(|e| {
        Error::Parse(format!(
            "not a udqd maze JSON ({e}); expected {{\"size\": [w, h], \"start\": [x, y], \
             \"walls\": [[[x, y], ...], ...], \"rings\": [...] (optional)}}"
        ))
    })?;
    Maze::new(m.size, m.start, m.walls, m.rings)
}

pub fn to_json(maze: &Maze) -> String {
    let m = MazeJson {
        size: maze.size(),
        start: maze.start(),
        walls: maze.walls().iter().map(<[_]>::to_vec).collect(),
        rings: maze.rings().to_vec(),
    };
    serde_json::to_string(&m).expect("maze data serialises")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let m = crate::maze::multimodal::multimodal();
        let back = from_json(&to_json(&m)).unwrap();
        assert_eq!(back.walls(), m.walls());
        assert_eq!(back.rings(), m.rings());
        assert!(from_json("{").is_err());
        assert!(from_json(r#"{"size": [1, 1], "start": [0, 0]}"#).is_err());
        assert!(from_json(r#"{"size": [1, 1], "start": [0, 0], "walls": [[[0, 0]]]}"#).is_err());
    }
}
