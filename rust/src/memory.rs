//! Fallible allocation for the big buffers (maze grids, bitmaps, archive
//! storage): sizes are computed with checked arithmetic and compared with the
//! machine's memory before anything is allocated, and an allocation that
//! fails becomes [`Error::Memory`] naming the size instead of aborting the
//! process (Rust's default on allocation failure).

use std::alloc::{alloc_zeroed, Layout};

use crate::error::{Error, Result};

/// `n` bytes in words (`"14.6 GB"`).
pub fn human(bytes: u128) -> String {
    let b = bytes as f64;
    match bytes {
        0..=999 => format!("{bytes} bytes"),
        1_000..=999_999 => format!("{:.1} kB", b / 1e3),
        1_000_000..=999_999_999 => format!("{:.1} MB", b / 1e6),
        _ => format!("{:.1} GB", b / 1e9),
    }
}

/// Physical memory of this machine in bytes (`None` where unknown).
pub fn physical_memory() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Room left under this process's address-space limit (`ulimit -v`).
fn address_space_left() -> Option<u128> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max address space"))?;
    let soft: u128 = line["Max address space".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()?; // "unlimited" does not parse: no limit
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let vm = status.lines().find(|l| l.starts_with("VmSize:"))?;
    let used_kb: u128 = vm.split_whitespace().nth(1)?.parse().ok()?;
    Some(soft.saturating_sub(used_kb * 1024))
}

/// Room left under this process's cgroup (v2) memory limit.
fn cgroup_left() -> Option<u128> {
    let max: u128 = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        .ok()?
        .trim()
        .parse()
        .ok()?; // "max": no limit
    let cur: u128 = std::fs::read_to_string("/sys/fs/cgroup/memory.current")
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .unwrap_or(0);
    Some(max.saturating_sub(cur))
}

/// The most this process may still allocate, as far as it can tell: the
/// smallest of physical memory, the room under `ulimit -v` and the room
/// under its cgroup's limit (`None` where none is known).
pub fn memory_limit() -> Option<(u128, &'static str)> {
    [
        physical_memory().map(|b| (b, "this machine has")),
        address_space_left().map(|b| (b, "the address-space limit (ulimit -v) leaves")),
        cgroup_left().map(|b| (b, "the cgroup memory limit leaves")),
    ]
    .into_iter()
    .flatten()
    .min_by_key(|(b, _)| *b)
}

/// Allocations below this size are only tried, not checked first.
const SMALL: u128 = 1 << 26;

fn too_big(bytes: u128, what: &str) -> Error {
    match memory_limit() {
        Some((left, why)) => Error::Memory(format!(
            "{what} would need {} of memory; {why} {}",
            human(bytes),
            human(left)
        )),
        None => Error::Memory(format!("cannot allocate {} for {what}", human(bytes))),
    }
}

/// Refuse a planned allocation of `bytes` that exceeds what this process
/// may allocate ([`memory_limit`]).
pub fn check_fits(bytes: u128, what: &str) -> Result<()> {
    if bytes < SMALL {
        return Ok(()); // not worth reading /proc for
    }
    match memory_limit() {
        Some((left, _)) if bytes > left => Err(too_big(bytes, what)),
        _ => Ok(()),
    }
}

/// Bytes of `n` values of `T` (in u128, so it never overflows).
pub fn bytes_of<T>(n: usize) -> u128 {
    n as u128 * std::mem::size_of::<T>() as u128
}

/// Reserve room for `additional` more values, or [`Error::Memory`].
pub fn reserve<T>(v: &mut Vec<T>, additional: usize, what: &str) -> Result<()> {
    let bytes = bytes_of::<T>(v.len().saturating_add(additional));
    check_fits(bytes, what)?;
    v.try_reserve_exact(additional)
        .map_err(|_| too_big(bytes, what))
}

/// An empty vector with room for `n` values, or [`Error::Memory`].
pub fn with_capacity<T>(n: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    reserve(&mut v, n, what)?;
    Ok(v)
}

/// Types whose all-zero bit pattern is their zero value.
///
/// # Safety
/// Only implement for types where all-zero bytes are a valid value.
pub unsafe trait Zeroable: Copy {}
unsafe impl Zeroable for f64 {}
unsafe impl Zeroable for u8 {}
unsafe impl Zeroable for u32 {}
unsafe impl Zeroable for u64 {}
unsafe impl Zeroable for i64 {}
unsafe impl Zeroable for usize {}
unsafe impl Zeroable for bool {}

/// `n` zeros, allocated lazily: the pages come from the OS already zeroed
/// (`calloc`), so a big, mostly empty buffer costs neither time nor
/// resident memory until it is written. [`Error::Memory`] when it cannot be
/// allocated.
pub fn zeroed<T: Zeroable>(n: usize, what: &str) -> Result<Vec<T>> {
    let bytes = bytes_of::<T>(n);
    check_fits(bytes, what)?;
    if n == 0 || std::mem::size_of::<T>() == 0 {
        return Ok(Vec::new());
    }
    let layout = Layout::array::<T>(n).map_err(|_| too_big(bytes, what))?;
    // SAFETY: the layout has a non-zero size; a non-null result is a block
    // of `n` zeroed, properly aligned `T`s from the global allocator, which
    // is what `Vec::from_raw_parts` needs (capacity = length = n).
    unsafe {
        let p = alloc_zeroed(layout) as *mut T;
        if p.is_null() {
            return Err(too_big(bytes, what));
        }
        Ok(Vec::from_raw_parts(p, n, n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_failures() {
        assert_eq!(human(512), "512 bytes");
        assert_eq!(human(14_600_000_000), "14.6 GB");
        let v: Vec<f64> = zeroed(1000, "test").unwrap();
        assert!(v.len() == 1000 && v.iter().all(|&x| x == 0.0));
        let b: Vec<bool> = zeroed(3, "test").unwrap();
        assert_eq!(b, vec![false; 3]);
        // Far more than any machine has: a clear error, no abort.
        let e = zeroed::<f64>(usize::MAX / 16, "the test buffer").unwrap_err();
        assert!(
            matches!(&e, Error::Memory(m) if m.contains("the test buffer")),
            "{e:?}"
        );
        let e = with_capacity::<u64>(usize::MAX / 16, "x").unwrap_err();
        assert!(matches!(e, Error::Memory(_)));
    }
}
