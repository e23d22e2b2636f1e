//! One window solve (Levenberg-Marquardt, at most 5 iterations) of a running smoother: the window
//! after `K` keyframes were added to a full window (so it holds a marginalization prior and a
//! fresh frame), for K = 5, 11, 20, 40 keyframes at 100 features a frame, and 50, 100, 200
//! features at K = 11. The solve starts from the same state in every iteration (a clone).

mod support;

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use support::{config, dataset, ready};

fn bench_window(c: &mut Criterion) {
    faer::set_global_parallelism(faer::Par::Seq);
    let mut group = c.benchmark_group("window_solve");
    let cases = [
        (5, 100),
        (11, 100),
        (20, 100),
        (40, 100),
        (11, 50),
        (11, 200),
    ];
    for (keyframes, features) in cases {
        let data = dataset(features, keyframes);
        let smoother = ready(&data, &config(keyframes));
        let id = BenchmarkId::new(format!("K{keyframes}"), format!("F{features}"));
        group.bench_function(id, |b| {
            b.iter_batched(
                || smoother.clone(),
                |mut s| s.solve().expect("solve"),
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench_window);
criterion_main!(benches);
