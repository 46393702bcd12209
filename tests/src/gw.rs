//! Helpers of the gateway tests: a free loopback port, a gateway configuration on it, the
//! gateway and a set started and stopped, a CSV file's rows by sequence number.

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::{bin, root};

/// A loopback port nobody listens on now.
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// The `--listen` endpoint of a gateway on `port` of loopback.
pub fn listen_on(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A gateway configuration listening on `port` of loopback only (no access control: the
/// configuration of a user who wrote their own).
pub fn zenoh_config(dir: &Path, port: u16) -> PathBuf {
    let p = dir.join("zenoh.json5");
    let text = format!(
        "{{ mode: \"peer\", listen: {{ endpoints: [\"tcp/127.0.0.1:{port}\"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}\n"
    );
    std::fs::write(&p, text).unwrap();
    p
}

/// A started process, killed when dropped (a test that fails leaves nothing running).
pub struct Running(pub Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// What starts a line of the gateway's standard error on the receiver of [`gateway`].
pub const STDERR: &str = "[stderr] ";

/// `hand gateway` started with `args`, once it says it republishes; its lines come on the
/// receiver (those of its standard error tagged [`STDERR`]).
pub fn gateway(args: &[&str]) -> (Running, mpsc::Receiver<String>) {
    gateway_with(args, &[])
}

/// [`gateway`] with environment variables set for it.
pub fn gateway_with(args: &[&str], env: &[(&str, &str)]) -> (Running, mpsc::Receiver<String>) {
    let mut child = Command::new(bin("hand"))
        .arg("gateway")
        .args(args)
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .env_remove("ROS_STATIC_PEERS")
        .env_remove("ROS_DOMAIN_ID")
        .envs(env.iter().copied())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    for (out, tag) in [
        (
            Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
            "",
        ),
        (Box::new(child.stderr.take().unwrap()), STDERR),
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send(format!("{tag}{line}"));
            }
        });
    }
    let start = Instant::now();
    // The start line and those before it are passed on after it (a test counts or reads them
    // all).
    let mut early = Vec::new();
    loop {
        match rx.recv_timeout(Duration::from_secs(1)) {
            Ok(l) if l.contains("republishing") => {
                early.insert(0, l);
                break;
            }
            Ok(l) => early.push(l),
            Err(_) => assert!(
                start.elapsed() < Duration::from_secs(30) && child.try_wait().unwrap().is_none(),
                "the gateway did not start"
            ),
        }
    }
    for l in early {
        let _ = tx.send(l);
    }
    (Running(child), rx)
}

/// Stop a gateway with SIGINT; its exit status and the lines it printed.
pub fn stop(mut child: Running, rx: &mpsc::Receiver<String>) -> (bool, String) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.0.id() as i32, libc::SIGINT) };
    let status = child.0.wait().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    (
        // Stopped by its signal, the gateway exits 130 like any command Ctrl-C ends.
        status.code() == Some(130),
        rx.try_iter().collect::<Vec<_>>().join("\n"),
    )
}

/// A `hand sim` of `cfg` on `prefix` into `out` (mode as given), run to the end.
pub fn sim(cfg: &str, prefix: &str, mode: &str, out: &Path) {
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args([
            "sim", "--mode", mode, "--prefix", prefix, "--config", cfg, "--out",
        ])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A CSV file's rows by their `seq` column, each as column → text.
pub fn rows_by_seq(path: &Path) -> HashMap<String, HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            let row: HashMap<String, String> = header
                .iter()
                .zip(l.split(','))
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect();
            (row["seq"].clone(), row)
        })
        .collect()
}

/// The local addresses of the UDP (IPv4) sockets process `pid` holds, as the kernel lists them
/// (`/proc/net/udp`, matched to the process's descriptors by inode): what `ss -u -a -n -p` shows.
pub fn udp_bound(pid: u32) -> Vec<std::net::SocketAddrV4> {
    let inodes: std::collections::HashSet<String> = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .filter_map(|l| {
            let l = l.to_string_lossy().to_string();
            Some(l.strip_prefix("socket:[")?.strip_suffix(']')?.to_string())
        })
        .collect();
    let table = std::fs::read_to_string(format!("/proc/{pid}/net/udp")).unwrap();
    table
        .lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split_whitespace().collect();
            let inode = f.get(9)?;
            let (ip, port) = f.get(1)?.split_once(':')?;
            // The address is the kernel's u32 in host order (little endian here), in hex.
            let ip = u32::from_str_radix(ip, 16).ok()?.swap_bytes();
            let port = u16::from_str_radix(port, 16).ok()?;
            inodes
                .contains(*inode)
                .then(|| std::net::SocketAddrV4::new(ip.into(), port))
        })
        .collect()
}

/// The local addresses of the UDP sockets of process `pid` as `ss -u -a -n -p` prints them,
/// with the device a socket is bound to (`0.0.0.0%lo:7410`). Panics where iproute2's `ss` is
/// not installed.
pub fn udp_with_devices(pid: u32) -> Vec<String> {
    let out = Command::new("ss")
        .args(["-u", "-a", "-n", "-p", "-H"])
        .output()
        .expect("`ss` (iproute2) lists the gateway's sockets: install iproute2");
    assert!(out.status.success(), "ss: {out:?}");
    let needle = format!("pid={pid},");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.contains(&needle))
        .filter_map(|l| l.split_whitespace().nth(3).map(str::to_string))
        .collect()
}

/// Whether this host has an interface besides loopback that is up and multicast-capable (where
/// DDS on the network binds a socket of its own).
pub fn has_multicast_interface() -> bool {
    let Ok(dir) = std::fs::read_dir("/sys/class/net") else {
        return false;
    };
    dir.filter_map(Result::ok)
        .filter(|e| e.file_name() != "lo")
        .any(|e| {
            let flags = std::fs::read_to_string(e.path().join("flags")).unwrap_or_default();
            let flags = u32::from_str_radix(flags.trim().trim_start_matches("0x"), 16).unwrap_or(0);
            // IFF_UP and IFF_MULTICAST.
            flags & 0x1 != 0 && flags & 0x1000 != 0
        })
}

/// A second host for a test: a network namespace joined to this one by a virtual Ethernet
/// pair, `10.213.<n>.1` on this side and `10.213.<n>.2` on the other, a link without
/// multicast (as where static peers are needed: Wi-Fi, VPNs; and so no participant of this host
/// uses it for discovery); removed when dropped. Needs root (or
/// CAP_NET_ADMIN) and iproute2's `ip`.
pub struct NetNs {
    pub name: String,
    link: String,
    /// The other side's address (the "remote host").
    pub peer: std::net::Ipv4Addr,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip")
        .args(args)
        .output()
        .expect("iproute2's `ip` makes the test's second host: install iproute2");
    assert!(
        out.status.success(),
        "ip {}: {} (the test needs root or CAP_NET_ADMIN)",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

impl NetNs {
    pub fn new() -> NetNs {
        let pid = std::process::id();
        let n = (pid % 250) as u8;
        let (name, link, other) = (
            format!("hand-test-{pid}"),
            format!("hv{pid}a"),
            format!("hv{pid}b"),
        );
        let ns = NetNs {
            name: name.clone(),
            link: link.clone(),
            peer: std::net::Ipv4Addr::new(10, 213, n, 2),
        };
        ip(&["netns", "add", &name]);
        ip(&["link", "add", &link, "type", "veth", "peer", "name", &other]);
        ip(&["link", "set", &other, "netns", &name]);
        ip(&["addr", "add", &format!("10.213.{n}.1/24"), "dev", &link]);
        ip(&["link", "set", &link, "multicast", "off", "up"]);
        let inside = |a: &[&str]| ip(&[&["-n", name.as_str()], a].concat());
        inside(&["addr", "add", &format!("10.213.{n}.2/24"), "dev", &other]);
        inside(&["link", "set", &other, "multicast", "off", "up"]);
        inside(&["link", "set", "lo", "up"]);
        ns
    }
}

impl Default for NetNs {
    fn default() -> Self {
        NetNs::new()
    }
}

impl Drop for NetNs {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["link", "del", &self.link])
            .output();
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .output();
    }
}
