//! The robot benches' genomes (benches/robot.rs, benches/robot_ablation.rs).

/// Genes of a controller.
pub const DIM: usize = 92;
/// Genomes of each kind.
pub const N: usize = 64;

use udqd::rng::Rng;

/// Whether the GF(2) polynomial `p` (bit i = coefficient of x^i) of degree
/// `d` is primitive: x has order 2^d - 1 modulo p.
fn primitive(p: u64, d: u32) -> bool {
    let mulmod = |a: u64, b: u64| -> u64 {
        let (mut a, mut b, mut r) = (a, b, 0u64);
        while b != 0 {
            if b & 1 == 1 {
                r ^= a;
            }
            b >>= 1;
            a <<= 1;
            if a >> d & 1 == 1 {
                a ^= p;
            }
        }
        r
    };
    let powmod = |mut e: u64| -> u64 {
        let (mut base, mut r) = (2u64, 1u64);
        while e != 0 {
            if e & 1 == 1 {
                r = mulmod(r, base);
            }
            base = mulmod(base, base);
            e >>= 1;
        }
        r
    };
    let order = (1u64 << d) - 1;
    if powmod(order) != 1 {
        return false;
    }
    let mut n = order;
    let mut q = 2;
    while q * q <= n {
        if n.is_multiple_of(q) {
            if powmod(order / q) == 1 {
                return false;
            }
            while n.is_multiple_of(q) {
                n /= q;
            }
        }
        q += 1;
    }
    n == 1 || n == order || powmod(order / n) != 1
}

/// `n` points of a `dim`-dimensional Sobol sequence (primitive polynomials in
/// order of degree, initial direction numbers 1), scrambled with a random
/// linear matrix scramble and digital shift (as scipy's `Sobol(scramble=True)`
/// does), in [-scale, scale]^dim.
fn sobol(n: usize, dim: usize, scale: f64, rng: &mut Rng) -> Vec<f64> {
    const BITS: usize = 52;
    let mut dirs: Vec<[u64; BITS]> = Vec::with_capacity(dim);
    // Dimension 0: the van der Corput sequence.
    let mut v0 = [0u64; BITS];
    for (k, v) in v0.iter_mut().enumerate() {
        *v = 1u64 << (BITS - 1 - k);
    }
    dirs.push(v0);
    let mut d = 1u32;
    'outer: while dirs.len() < dim {
        for p in (1u64 << d)..(1u64 << (d + 1)) {
            if p & 1 == 0 || !primitive(p, d) {
                continue;
            }
            let s = d as usize;
            let mut v = [0u64; BITS];
            for (k, vk) in v.iter_mut().enumerate().take(s) {
                *vk = 1u64 << (BITS - 1 - k); // m_k = 1
            }
            for k in s..BITS {
                let mut x = v[k - s] ^ (v[k - s] >> s);
                for j in 1..s {
                    if p >> (s - j) & 1 == 1 {
                        x ^= v[k - j];
                    }
                }
                v[k] = x;
            }
            dirs.push(v);
            if dirs.len() == dim {
                break 'outer;
            }
        }
        d += 1;
    }
    // Linear matrix scrambling (Matoušek): each dimension's generator
    // matrix times a random lower-triangular unit matrix, then the shift.
    // Without it, initial direction numbers of 1 leave the dimensions
    // visibly correlated (and the robots less typical).
    let mask = (1u64 << BITS) - 1;
    for v in dirs.iter_mut() {
        let rows: Vec<u64> = (0..BITS)
            .map(|p| (rng.bits() & (mask << (p + 1)) & mask) | (1u64 << p))
            .collect();
        for vk in v.iter_mut() {
            let y = *vk;
            *vk = (0..BITS).fold(0u64, |acc, p| {
                acc | ((((rows[p] & y).count_ones() & 1) as u64) << p)
            });
        }
    }
    let shift: Vec<u64> = (0..dim)
        .map(|_| rng.bits() & ((1u64 << BITS) - 1))
        .collect();
    let mut x = vec![0u64; dim];
    let mut out = Vec::with_capacity(n * dim);
    for i in 0..n {
        if i > 0 {
            let c = (i as u64).trailing_zeros() as usize;
            for (xj, v) in x.iter_mut().zip(&dirs) {
                *xj ^= v[c];
            }
        }
        for (xj, s) in x.iter().zip(&shift) {
            let u = ((xj ^ s) as f64 + 0.5) / (1u64 << BITS) as f64;
            out.push(scale * (2.0 * u - 1.0));
        }
    }
    out
}

/// The benches' genomes: `N` random ones in [-3, 3] and `N` scrambled
/// Sobol ones in [-0.3, 0.3] (the same every run).
pub fn genomes() -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::new(0x9e3779b97f4a7c15);
    let random: Vec<f64> = (0..N * DIM)
        .map(|_| 3.0 * (2.0 * rng.next() - 1.0))
        .collect();
    let sobol = sobol(N, DIM, 0.3, &mut rng);
    // A Sobol property as a check of the generator: in every dimension the
    // N = 2^6 points fall one into each of N equal bins.
    for d in 0..DIM {
        let mut seen = [false; N];
        for i in 0..N {
            let b = ((sobol[i * DIM + d] + 0.3) / 0.6 * N as f64) as usize;
            assert!(b < N && !seen[b], "Sobol check failed in dimension {d}");
            seen[b] = true;
        }
    }
    (random, sobol)
}
