//! `hand bench ipc|loop|step|scale`: the latency benchmarks, each printed and, with `--json`,
//! written.

use crate::base::failure::{runtime, usage, Failure};
use crate::bench::{BenchArgs, BenchWhat};

pub fn bench(b: BenchArgs) -> Result<(), Failure> {
    match b.what {
        BenchWhat::Ipc(a) => {
            crate::bench::ipc::check(&a).map_err(usage)?;
            let report = crate::bench::ipc::run(&a).map_err(runtime)?;
            print!("{}", report.table());
            crate::bench::write_json(&a.json, &report)
        }
        BenchWhat::Loop(a) => {
            let report = crate::bench::chain::run(&a)?;
            crate::bench::write_json(&a.json, &report)
        }
        BenchWhat::Step(a) => {
            let report = crate::bench::step::run(&a)?;
            crate::bench::write_json(&a.json, &report)
        }
        BenchWhat::Scale(a) => {
            let report = crate::bench::scale::run(&a)?;
            crate::bench::write_json(&a.json, &report)
        }
    }
}
