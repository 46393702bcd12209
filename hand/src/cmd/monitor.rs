//! `hand monitor`: the live terminal front panel of a running set (`crate::monitor`), on a
//! terminal only.

use crate::base::failure::{runtime, usage, Failure};
use crate::monitor::MonitorArgs;

pub fn monitor(a: &MonitorArgs) -> Result<(), Failure> {
    // Without a terminal there is nothing to draw on: bad usage, not a failure.
    if !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        return Err(usage(anyhow::anyhow!(
                "hand monitor draws on a terminal; standard output is not one (run it in a terminal or over ssh -t)"
            )));
    }
    crate::monitor::run(a).map_err(runtime)
}
