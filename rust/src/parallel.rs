//! The thread pool batched work runs on. Results never depend on the number
//! of threads: every solution is evaluated independently and written to its
//! own slot.

use std::sync::{Arc, RwLock};

use rayon::{ThreadPool, ThreadPoolBuilder};

static POOL: RwLock<Option<Arc<ThreadPool>>> = RwLock::new(None);

/// Use `n` worker threads for batched work (0 = one per core, rayon's default).
pub fn set_num_threads(n: usize) -> crate::Result<()> {
    let mut guard = POOL.write().unwrap_or_else(|e| e.into_inner());
    if n == 0 {
        *guard = None;
        return Ok(());
    }
    let pool = ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| crate::Error::Runtime(format!("cannot start {n} threads: {e}")))?;
    *guard = Some(Arc::new(pool));
    Ok(())
}

/// Number of threads batched work uses now.
pub fn num_threads() -> usize {
    let guard = POOL.read().unwrap_or_else(|e| e.into_inner());
    match guard.as_ref() {
        Some(p) => p.current_num_threads(),
        None => rayon::current_num_threads(),
    }
}

/// Run `f` on the configured pool (the global rayon pool by default).
pub fn install<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let pool = POOL.read().unwrap_or_else(|e| e.into_inner()).clone();
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// Run `f` on a fresh pool of `n` threads of its own. Tests use this instead
/// of [`set_num_threads`]: the global setting is shared by every test of the
/// binary, and tests run in parallel, so one test's setting would leak into
/// another's "one thread" run. Inside the local pool [`install`] (with no
/// global setting) runs on that pool.
#[cfg(test)]
pub(crate) fn with_threads<R: Send>(n: usize, f: impl FnOnce() -> R + Send) -> R {
    ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .expect("test thread pool")
        .install(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_pools_set_the_thread_count() {
        for n in [1, 2, 3] {
            assert_eq!(with_threads(n, || install(rayon::current_num_threads)), n);
        }
    }
}
