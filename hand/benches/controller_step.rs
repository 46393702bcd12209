//! One full controller step (model, Riccati, Lyapunov, exponentials, g, torque) for the thesis'
//! thumb and index, per variant, at the states of a real closed-loop run (so the warm start sees
//! what it sees in service). `preview` runs with its default disturbance observer and without
//! it (`preview-no-observer`), and the observer's update is timed alone (`observer_update`).

use controller::Controller;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use hand::bench::step::workload;
use shared::config::{self, Disturbance};
use shared::sdre::{AnyObserver, Variant};

fn load(name: &str) -> config::Config {
    config::load(format!("{}/../configs/{name}.toml", env!("CARGO_MANIFEST_DIR")).as_ref()).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("controller_step");
    for name in ["thumb-sine-preview", "index-sine-preview"] {
        let base = load(name);
        // 2000 consecutive periods from the middle of the `preview` run, cycled. The warm start
        // restarts cold once per cycle, as after a restart in service.
        let (rows, samples) = workload(&base, Some(3000), 2000).unwrap();
        let cases = [
            (Variant::Thesis, None, "thesis"),
            (Variant::Preview, None, "preview"),
            (
                Variant::Preview,
                Some(Disturbance::None),
                "preview-no-observer",
            ),
            (Variant::Infinite, None, "infinite"),
        ];
        for (variant, disturbance, label) in cases {
            let mut cfg = base.clone();
            cfg.variant = variant;
            cfg.rejection.chosen = disturbance;
            let mut controller = Controller::new(&cfg);
            let mut i = 0usize;
            group.bench_function(
                BenchmarkId::new(name.trim_end_matches("-sine-preview"), label),
                |b| {
                    b.iter(|| {
                        let r = &rows[i];
                        let out = controller.step(&samples[i], &r.q, &r.qd);
                        assert!(out.error.is_none());
                        i = (i + 1) % rows.len();
                        out.tau
                    })
                },
            );
        }
        let mut observer = AnyObserver::new(&base.finger, base.rejection.bandwidth, base.period);
        let mut i = 0usize;
        group.bench_function(
            BenchmarkId::new(name.trim_end_matches("-sine-preview"), "observer_update"),
            |b| {
                b.iter(|| {
                    let r = &rows[i];
                    i = (i + 1) % rows.len();
                    observer.update(r.t, &r.q, &r.qd, &r.tau)
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
