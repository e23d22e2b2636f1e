//! One window solve (Levenberg-Marquardt, at most 5 iterations) of a running smoother: the window
//! after `K` keyframes were added to a full window (so it holds a marginalization prior and a
//! fresh frame), for K = 5, 11, 20, 40 keyframes at 100 features a frame, and 50, 100, 200
//! features at K = 11. The solve starts from the same state in every iteration (a clone).

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use vicalib_shared::dataset::Dataset;
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_smoother::{Smoother, SmootherConfig};

fn dataset(features: usize, keyframes: usize) -> Dataset {
    let mut config = SimConfig {
        duration: Some(0.3 + 0.2 * keyframes as f64),
        seed: 4,
        ..SimConfig::default()
    };
    config.features.per_frame = features;
    simulate(&config).expect("simulation")
}

/// A smoother whose window is full and has just received a new frame, not yet solved.
fn ready<'a>(data: &'a Dataset, config: &SmootherConfig) -> Smoother<'a> {
    let mut smoother = Smoother::new(data, config).expect("config");
    let frames = &data.frames;
    let (last, rest) = frames.split_last().expect("frames");
    for frame in rest {
        if smoother.add_frame(frame).expect("frame") {
            smoother.solve().expect("solve");
            smoother.marginalize_if_full().expect("marginalize");
        }
    }
    assert!(smoother.add_frame(last).expect("frame"));
    smoother
}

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
        let config = SmootherConfig {
            window: keyframes,
            ..SmootherConfig::default()
        };
        let smoother = ready(&data, &config);
        assert_eq!(smoother.window_len(), keyframes);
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
