//! `hand install [--prefix /usr/local] [--root /]`: the six binaries, taken from `hand`'s own
//! directory (it starts its siblings from there, so they go together), into `PREFIX/bin`, and
//! the deployment kit, built into `hand` from `deploy/`, under `ROOT/etc`: the systemd units
//! (their `ExecStart` pointing at `PREFIX/bin`), the logind drop-in, the limits and the Maestro
//! udev rule. `--root` stages everything under another directory (packaging, a look first).
//! A binary is copied beside its destination and renamed over it, so a running one is replaced
//! whole.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};
use clap::Args;

use crate::base::failure::{runtime, usage, Failure};

#[derive(Debug, Args)]
pub struct InstallArgs {
    /// Installation prefix: the binaries go to PREFIX/bin (absolute).
    #[arg(long, default_value = "/usr/local")]
    pub prefix: PathBuf,
    /// Root directory everything is installed under (PREFIX and /etc inside it).
    #[arg(long, default_value = "/")]
    pub root: PathBuf,
}

/// The binaries of a set, `hand` first.
pub const BINARIES: [&str; 6] = [
    "hand",
    "reference-gen",
    "controller",
    "plant-sim",
    "servo-bridge",
    "hand-gateway",
];

/// The kit: a path under `/etc` and the file's text.
const KIT: [(&str, &str); 9] = [
    (
        "systemd/system/hand-reference-gen@.service",
        include_str!("../../../deploy/systemd/hand-reference-gen@.service"),
    ),
    (
        "systemd/system/hand-controller@.service",
        include_str!("../../../deploy/systemd/hand-controller@.service"),
    ),
    (
        "systemd/system/hand-plant-sim@.service",
        include_str!("../../../deploy/systemd/hand-plant-sim@.service"),
    ),
    (
        "systemd/system/hand-servo-bridge@.service",
        include_str!("../../../deploy/systemd/hand-servo-bridge@.service"),
    ),
    (
        "systemd/system/hand-gateway@.service",
        include_str!("../../../deploy/systemd/hand-gateway@.service"),
    ),
    (
        "systemd/system/hand@.target",
        include_str!("../../../deploy/systemd/hand@.target"),
    ),
    (
        "systemd/logind.conf.d/10-hand-keep-ipc.conf",
        include_str!("../../../deploy/logind/10-hand-keep-ipc.conf"),
    ),
    (
        "security/limits.d/90-hand.conf",
        include_str!("../../../deploy/limits.d/90-hand.conf"),
    ),
    (
        "udev/rules.d/99-hand-maestro.rules",
        include_str!("../../../deploy/udev/99-hand-maestro.rules"),
    ),
];

pub fn install(args: &InstallArgs) -> Result<(), Failure> {
    if !args.prefix.is_absolute() {
        return Err(usage(anyhow!(
            "--prefix must be an absolute path (the units name it), got {}",
            args.prefix.display()
        )));
    }
    // Every binary is found before anything is written.
    let sources: Vec<PathBuf> = BINARIES
        .iter()
        .map(|b| crate::supervise::binary(b))
        .collect::<Result<_>>()
        .map_err(usage)?;
    let bindir = under(&args.root, &args.prefix.join("bin"));
    let etc = under(&args.root, Path::new("/etc"));
    for (src, name) in sources.iter().zip(BINARIES) {
        replace(src, &bindir.join(name)).map_err(runtime)?;
    }
    let bin_text = format!("{}/", args.prefix.join("bin").display());
    for (rel, text) in KIT {
        let text = text.replace("/usr/local/bin/", &bin_text);
        write(&etc.join(rel), &text).map_err(runtime)?;
    }
    println!(
        "installed {} into {} and the units, logind drop-in, limits and udev rule under {}",
        BINARIES.join(", "),
        bindir.display(),
        etc.display()
    );
    println!(
        "next: useradd --system --groups dialout hand; a configuration in /etc/hand/PREFIX.toml;"
    );
    println!("      systemctl daemon-reload; udevadm control --reload; systemctl enable --now hand@PREFIX.target");
    if args.root != Path::new("/") {
        // A staged root has no systemd of its own (no sysinit.target): its units are checked
        // without following their dependencies, the binaries inside it.
        println!(
            "verify what was staged with:\n      {}",
            verify_command(&args.root)
        );
    }
    Ok(())
}

/// The `systemd-analyze verify` command that checks the units staged under `root` (their keys,
/// and that every ExecStart binary exists inside it), for an instance `x`.
pub fn verify_command(root: &Path) -> String {
    let units: Vec<String> = BINARIES
        .iter()
        .filter(|b| **b != "hand")
        .map(|b| match b.strip_prefix("hand-") {
            Some(_) => format!("{b}@x.service"),
            None => format!("hand-{b}@x.service"),
        })
        .chain(["hand@x.target".to_string()])
        .collect();
    format!(
        "SYSTEMD_LOG_LEVEL=warning systemd-analyze verify --man=no --recursive-errors=no --root={} {}",
        root.display(),
        units.join(" ")
    )
}

/// `path` (absolute) inside `root`.
fn under(root: &Path, path: &Path) -> PathBuf {
    root.join(path.strip_prefix("/").unwrap_or(path))
}

/// Copy `src` next to `dest`, then rename it over `dest` (mode 0755).
fn replace(src: &Path, dest: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let dir = dest
        .parent()
        .ok_or_else(|| anyhow!("{} has no directory", dest.display()))?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let tmp = dest.with_extension("hand-install");
    std::fs::copy(src, &tmp)
        .with_context(|| format!("copying {} to {}", src.display(), tmp.display()))?;
    std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o755))
        .with_context(|| format!("setting the mode of {}", tmp.display()))?;
    std::fs::rename(&tmp, dest).with_context(|| format!("installing {}", dest.display()))
}

/// Write `text` to `path` (mode 0644), creating its directory.
fn write(path: &Path, text: &str) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o644))
        .with_context(|| format!("setting the mode of {}", path.display()))
}
