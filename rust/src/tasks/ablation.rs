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
use std::sync::atomic::{AtomicU8, Ordering::Relaxed};

const COMPUTE: u8 = 0;
const RECORD: u8 = 1;
const REPLAY_CASTS: u8 = 2;
const REPLAY_ALL: u8 = 3;

/// What the hooks do, for the whole process: one relaxed load per call
/// while computing, so the computed run is timed with next to no
/// overhead (a thread-local check per call cost more than that). The
/// tapes are per thread: record and replay on one thread.
static MODE: AtomicU8 = AtomicU8::new(COMPUTE);

/// Recorded results of one kind of call, and the next one to hand back.
struct Reel<T> {
    values: Vec<T>,
    next: usize,
}

impl<T: Copy> Reel<T> {
    const fn new() -> Reel<T> {
        Reel {
            values: Vec::new(),
            next: 0,
        }
    }

    fn replay(&mut self, what: &str) -> T {
        let v = *self
            .values
            .get(self.next)
            .unwrap_or_else(|| panic!("replayed more {what} than were recorded"));
        self.next += 1;
        v
    }
}

struct Tape {
    casts: Reel<[f64; 3]>,
    sin_cos: Reel<(f64, f64)>,
}

thread_local! {
    static TAPE: RefCell<Tape> = const {
        RefCell::new(Tape {
            casts: Reel::new(),
            sin_cos: Reel::new(),
        })
    };
}

fn set(mode: u8) {
    TAPE.with(|t| {
        let mut t = t.borrow_mut();
        if mode == RECORD {
            t.casts.values.clear();
            t.sin_cos.values.clear();
        }
        (t.casts.next, t.sin_cos.next) = (0, 0);
    });
    MODE.store(mode, Relaxed);
}

/// Compute every cast and `sin_cos` (the default).
pub fn compute() {
    set(COMPUTE)
}

/// Compute them and keep their results on this thread's tape (cleared
/// first).
pub fn record() {
    set(RECORD)
}

/// Hand back this thread's tape of casts (and of `sin_cos` results if
/// `sin_cos`) from the start, in the order they were recorded. A
/// replaying run must make the recorded calls in the recorded order: the
/// same genomes, one thread, the same lane code.
pub fn replay(sin_cos: bool) {
    set(if sin_cos { REPLAY_ALL } else { REPLAY_CASTS })
}

/// The range finders' distances: `cast()` or the tape's next ones.
#[inline(always)]
pub(crate) fn casts(cast: impl FnOnce() -> [f64; 3]) -> [f64; 3] {
    match MODE.load(Relaxed) {
        COMPUTE => cast(),
        RECORD => {
            let d = cast();
            TAPE.with(|t| t.borrow_mut().casts.values.push(d));
            d
        }
        _ => TAPE.with(|t| t.borrow_mut().casts.replay("casts")),
    }
}

/// `theta.sin_cos()` or the tape's next one.
#[inline(always)]
pub(crate) fn sin_cos(theta: f64) -> (f64, f64) {
    match MODE.load(Relaxed) {
        RECORD => {
            let v = theta.sin_cos();
            TAPE.with(|t| t.borrow_mut().sin_cos.values.push(v));
            v
        }
        REPLAY_ALL => TAPE.with(|t| t.borrow_mut().sin_cos.replay("sin_cos calls")),
        _ => theta.sin_cos(),
    }
}
