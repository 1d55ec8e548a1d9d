//! The drift model's hot path: the GP-mean prediction of a batch of 32
//! genomes of 92 against 900 training genomes, beside its two parts' peers
//! (libm's `exp` for the kernel's 57 600 exponentials, matrixmultiply's
//! dgemm for the distances), single-threaded. Run: `cargo bench --bench drift`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use udqd::drift::{DriftModel, ProjectionGp};
use udqd::rng::Rng;

fn bench(c: &mut Criterion) {
    udqd::parallel::set_num_threads(1).unwrap();
    let mut rng = Rng::new(1);
    let (m, n) = (900, 92);
    let x = rng.vec(m * n, -1.0, 1.0);
    let alpha = [rng.vec(m, -2.0, 2.0), rng.vec(m, -2.0, 2.0)];
    let gp = ProjectionGp::new(&x, n, alpha, [0.5, -1.0], [30.0, 20.0], [1.7, 2.3]).unwrap();
    let q = rng.vec(32 * n, -1.0, 1.0);
    let mut g = c.benchmark_group("drift");
    g.bench_function("predict_32x92_vs_900", |b| {
        b.iter(|| gp.predict(black_box(&q)).unwrap())
    });
    let coords: Vec<[f64; 2]> = (0..m).map(|_| [rng.normal(), rng.normal()]).collect();
    let selected: Vec<bool> = (0..m).map(|i| i % 3 == 0).collect();
    let dm = DriftModel::new(gp, &coords, &selected).unwrap();
    g.bench_function("drift_32x92_vs_900", |b| {
        b.iter(|| dm.drift(black_box(&q)).unwrap())
    });
    let u: Vec<f64> = rng.vec(2 * 32 * m, 0.0, 10.0);
    let mut out = vec![0.0; u.len()];
    g.bench_function("libm_exp_57600", |b| {
        b.iter(|| {
            for (o, &v) in out.iter_mut().zip(black_box(&u)) {
                *o = (1.0 + v) * (-v).exp();
            }
            out[7]
        })
    });
    let bq = rng.vec(32 * n, -1.0, 1.0);
    let mut prod = vec![0.0; 32 * m];
    g.bench_function("dgemm_32x92x900", |b| {
        b.iter(|| {
            // SAFETY: the pointers and strides describe the three buffers
            // above (32 × 92, 92 × 900 read transposed from 900 × 92, 32 × 900).
            unsafe {
                matrixmultiply::dgemm(
                    32,
                    n,
                    m,
                    1.0,
                    bq.as_ptr(),
                    n as isize,
                    1,
                    x.as_ptr(),
                    1,
                    n as isize,
                    0.0,
                    prod.as_mut_ptr(),
                    m as isize,
                    1,
                )
            };
            prod[5]
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
