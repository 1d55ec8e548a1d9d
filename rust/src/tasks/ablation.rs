//! A diagnostic, compiled only with the `ablation` feature
//! (`benches/robot_ablation.rs`): what a robot step would cost if its ray
//! casts, or its casts and `sin_cos` calls, were free.
//!
//! A recording run keeps every cast's distance and every `sin_cos` result
//! of the lane rollouts, in call order, on this thread; a replaying run of
//! the same genomes hands them back instead of computing them. The
//! replayed values are the computed ones, so the robots take the same
//! trajectories, and the time saved is what those calls cost, stalls
//! and mispredicted branches around them included (which a profile's
//! per-function shares leave out).

use std::cell::RefCell;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Compute,
    Record,
    Replay { sin_cos: bool },
}

struct Tape {
    mode: Mode,
    casts: Vec<f64>,
    sin_cos: Vec<(f64, f64)>,
    next_cast: usize,
    next_sin_cos: usize,
}

thread_local! {
    static TAPE: RefCell<Tape> = const {
        RefCell::new(Tape {
            mode: Mode::Compute,
            casts: Vec::new(),
            sin_cos: Vec::new(),
            next_cast: 0,
            next_sin_cos: 0,
        })
    };
}

fn set(mode: Mode) {
    TAPE.with(|t| {
        let mut t = t.borrow_mut();
        if mode == Mode::Record {
            t.casts.clear();
            t.sin_cos.clear();
        }
        (t.mode, t.next_cast, t.next_sin_cos) = (mode, 0, 0);
    })
}

/// Compute every cast and `sin_cos` (the default).
pub fn compute() {
    set(Mode::Compute)
}

/// Compute them and keep their results on this thread's tape (cleared
/// first).
pub fn record() {
    set(Mode::Record)
}

/// Hand back the tape's casts (and its `sin_cos` results if `sin_cos`)
/// from the start, in the order they were recorded. A replaying run must
/// make the recorded calls in the recorded order: the same genomes, one
/// thread, the same lane code.
pub fn replay(sin_cos: bool) {
    set(Mode::Replay { sin_cos })
}

/// A range finder's distance: `cast()` or the tape's next one.
#[inline(always)]
pub(crate) fn cast(cast: impl FnOnce() -> f64) -> f64 {
    TAPE.with(|t| {
        let mut t = t.borrow_mut();
        match t.mode {
            Mode::Compute => cast(),
            Mode::Record => {
                let d = cast();
                t.casts.push(d);
                d
            }
            Mode::Replay { .. } => {
                let k = t.next_cast;
                t.next_cast += 1;
                *t.casts
                    .get(k)
                    .expect("replayed more casts than were recorded")
            }
        }
    })
}

/// `theta.sin_cos()` or the tape's next one.
#[inline(always)]
pub(crate) fn sin_cos(theta: f64) -> (f64, f64) {
    TAPE.with(|t| {
        let mut t = t.borrow_mut();
        match t.mode {
            Mode::Record => {
                let v = theta.sin_cos();
                t.sin_cos.push(v);
                v
            }
            Mode::Replay { sin_cos: true } => {
                let k = t.next_sin_cos;
                t.next_sin_cos += 1;
                *t.sin_cos
                    .get(k)
                    .expect("replayed more sin_cos calls than were recorded")
            }
            _ => theta.sin_cos(),
        }
    })
}
