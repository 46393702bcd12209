//! One full controller step (model, Riccati, Lyapunov, exponentials, g, torque) for the thesis'
//! thumb and index, per variant, at the states of a real closed-loop run (so the warm start sees
//! what it sees in service).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use shared::config;
use shared::sdre::{AnyTracker, Variant};
use shared::sim::{run_in_process, time_of, ReferenceWindow, Row};

fn load(name: &str) -> config::Config {
    config::load(format!("{}/../configs/{name}.toml", env!("CARGO_MANIFEST_DIR")).as_ref()).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("controller_step");
    for name in ["thumb-sine-preview", "index-sine-preview"] {
        let base = load(name);
        let rows: Vec<Row> = run_in_process(&base, |_, _| {}).unwrap();
        for variant in [Variant::Thesis, Variant::Preview, Variant::Infinite] {
            let mut cfg = base.clone();
            cfg.variant = variant;
            let mut tracker = AnyTracker::new(&cfg.finger, &cfg.weights, cfg.variant, cfg.duration);
            // 2000 consecutive periods from the middle of the run, cycled; their windows are
            // sampled beforehand (sampling the reference is not the controller's work). The warm
            // start restarts cold once per cycle, as after a restart in service.
            let picks: Vec<usize> = (3000..5000).collect();
            let windows: Vec<ReferenceWindow> = picks
                .iter()
                .map(|&k| {
                    let mut w = ReferenceWindow::new(&cfg);
                    w.fill(&cfg, time_of(k, cfg.period));
                    w
                })
                .collect();
            let n = cfg.joints();
            let mut i = 0usize;
            group.bench_function(
                BenchmarkId::new(name.trim_end_matches("-sine-preview"), variant.name()),
                |b| {
                    b.iter(|| {
                        let k = picks[i];
                        let r = &rows[k];
                        let out = tracker
                            .step(&windows[i].input(r.t, &r.q[..n], &r.qd[..n]))
                            .unwrap();
                        i = (i + 1) % picks.len();
                        out.tau
                    })
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
