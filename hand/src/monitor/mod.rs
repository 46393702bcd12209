//! `hand monitor`: a terminal front panel (ratatui) that subscribes passively to a running
//! process set. It neither creates services nor imposes settings, attaches when the set appears,
//! lets go when it stops (so a restarted set is free to choose its mode), and exits on `q`,
//! Esc or Ctrl-C with the terminal restored.

pub mod draw;
#[cfg(feature = "zenoh")]
pub mod remote;
pub mod state;

use std::io::Stdout;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use crossterm::event::{self, Event, KeyCode, KeyModifiers};
use crossterm::terminal::{
    disable_raw_mode, enable_raw_mode, EnterAlternateScreen, LeaveAlternateScreen,
};
use ratatui::backend::CrosstermBackend;
use ratatui::Terminal;
use shared::ipc::{self, Bus, Inlet, Stream, Svc};
use shared::msg::{CommandSample, ReferenceSample, ServoSample, StateSample};

use draw::Liveness;
use state::MonitorState;

#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// Service prefix of the set to watch.
    #[arg(long, default_value = "hand")]
    pub prefix: String,
    /// Finger name in the service names.
    #[arg(long, default_value = "thumb")]
    pub finger: String,
    /// Control period of the set, for decimating the charts (s).
    #[arg(long, default_value_t = 0.001)]
    pub period: f64,
    /// Watch a set on another machine through its `hand gateway`: a Zenoh endpoint
    /// (tcp/HOST:7447, tls/HOST:7447) or a Zenoh JSON5 configuration file.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh: Option<String>,
}

/// The passive subscriptions, present while the set runs.
struct Attached {
    refs: Inlet<ReferenceSample>,
    states: Inlet<StateSample>,
    cmds: Inlet<CommandSample>,
    /// The servo bridge's frames, when the bridge is in the set.
    servo: Option<Inlet<ServoSample>>,
    quiet_since: Option<Instant>,
}

fn attach(node: &iceoryx2::prelude::Node<Svc>, bus: &Bus) -> Option<Attached> {
    Some(Attached {
        refs: Inlet::open_existing(node, bus, Stream::Reference, 64).ok()?,
        states: Inlet::open_existing(node, bus, Stream::State, 64).ok()?,
        cmds: Inlet::open_existing(node, bus, Stream::Command, 64).ok()?,
        servo: Inlet::open_existing(node, bus, Stream::Servo, 16).ok(),
        quiet_since: None,
    })
}

struct TerminalGuard(Terminal<CrosstermBackend<Stdout>>);

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        let _ = disable_raw_mode();
        let _ = crossterm::execute!(self.0.backend_mut(), LeaveAlternateScreen);
        let _ = self.0.show_cursor();
    }
}

/// What a key press asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Key {
    Nothing,
    Quit,
    /// Tab or →: the next finger of the hand; Shift-Tab or ←: the previous one.
    Next,
    Previous,
}

/// The key pressed, if any (waits at most a millisecond): `q`, Esc or Ctrl-C quit.
fn key() -> Result<Key> {
    if event::poll(Duration::from_millis(1))? {
        if let Event::Key(k) = event::read()? {
            let ctrl_c =
                k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
            return Ok(match k.code {
                _ if ctrl_c => Key::Quit,
                KeyCode::Char('q') | KeyCode::Esc => Key::Quit,
                KeyCode::Tab | KeyCode::Right => Key::Next,
                KeyCode::BackTab | KeyCode::Left => Key::Previous,
                _ => Key::Nothing,
            });
        }
    }
    Ok(Key::Nothing)
}

use record::fingers::fingers_of;

/// The finger after (or before) `now` among `fingers`.
fn step(fingers: &[String], now: &str, key: Key) -> Option<String> {
    let n = fingers.len();
    if n < 2 {
        return None;
    }
    let at = fingers.iter().position(|f| f == now).unwrap_or(0);
    let next = match key {
        Key::Next => (at + 1) % n,
        Key::Previous => (at + n - 1) % n,
        _ => return None,
    };
    Some(fingers[next].clone())
}

/// The status line's name of what is watched, with the hand's fingers when it has several.
fn header_of(prefix: &str, finger: &str, fingers: &[String]) -> String {
    if fingers.len() < 2 {
        return format!("{prefix}/{finger}");
    }
    let list: Vec<String> = fingers
        .iter()
        .map(|f| {
            if f == finger {
                format!("[{f}]")
            } else {
                f.clone()
            }
        })
        .collect();
    format!(
        "{prefix}/{finger}   fingers: {} (Tab, ←/→: switch)",
        list.join(" ")
    )
}

/// Where the monitor's samples come from: the set's shared memory, or Zenoh.
pub trait Source {
    /// Take what the watched finger's streams published (a fresh `st` when the set was just
    /// attached); which processes are alive.
    fn poll(&mut self, st: &mut MonitorState) -> Result<Liveness>;
    /// The fingers of the set.
    fn fingers(&mut self) -> Vec<String>;
    /// Whether the set is there.
    fn attached(&self) -> bool;
    /// Watch `finger` from now on.
    fn watch(&mut self, finger: &str);
    /// The set's prefix.
    fn prefix(&self) -> &str;
    /// How the set is reached, for the status line ("" in shared memory).
    fn via(&self) -> String {
        String::new()
    }
}

/// The set in this box's shared memory.
struct Local {
    node: iceoryx2::prelude::Node<Svc>,
    bus: Bus,
    period: f64,
    attached: Option<Attached>,
    last_attach_try: Instant,
}

impl Source for Local {
    /// The set has stopped once no stream has had a publisher for a second: then its services
    /// are let go.
    fn poll(&mut self, st: &mut MonitorState) -> Result<Liveness> {
        if self.attached.is_none() && self.last_attach_try.elapsed() >= Duration::from_millis(250) {
            self.last_attach_try = Instant::now();
            self.attached = attach(&self.node, &self.bus);
            if self.attached.is_some() {
                *st = MonitorState::new(self.period);
            }
        }
        let Some(a) = self.attached.as_mut() else {
            return Ok(Liveness::default());
        };
        a.refs.drain(|h, r| st.on_reference(h, r))?;
        a.cmds.drain(|h, c| st.on_command(h, c))?;
        a.states.drain(|h, x| st.on_state(h, x))?;
        if a.servo.is_none() && self.last_attach_try.elapsed() >= Duration::from_millis(250) {
            // The bridge creates its frame service after the state service.
            self.last_attach_try = Instant::now();
            a.servo = Inlet::open_existing(&self.node, &self.bus, Stream::Servo, 16).ok();
        }
        if let Some(sv) = a.servo.as_mut() {
            sv.drain(|h, f| st.on_servo(h, f))?;
        }
        st.lost_by_monitor = a.refs.lost + a.states.lost + a.cmds.lost;
        let live = Liveness {
            reference_gen: a.refs.publishers() > 0,
            controller: a.cmds.publishers() > 0,
            plant: a.states.publishers() > 0,
        };
        if !(live.reference_gen || live.controller || live.plant) {
            let since = *a.quiet_since.get_or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_secs(1) {
                self.attached = None;
            }
        } else {
            a.quiet_since = None;
        }
        Ok(live)
    }

    fn fingers(&mut self) -> Vec<String> {
        fingers_of(&self.bus.prefix)
    }

    fn attached(&self) -> bool {
        self.attached.is_some()
    }

    fn watch(&mut self, finger: &str) {
        self.bus.finger = finger.to_string();
        self.attached = None;
        self.last_attach_try = Instant::now() - Duration::from_secs(1);
    }

    fn prefix(&self) -> &str {
        &self.bus.prefix
    }
}

pub fn run(args: &MonitorArgs) -> Result<()> {
    // SIGTERM or Ctrl-C end the panel through its terminal guard, never leaving it raw.
    crate::base::signal::polled().map_err(|f| anyhow::anyhow!("{f}"))?;
    if let Some(endpoint) = &args.zenoh {
        #[cfg(feature = "zenoh")]
        {
            let mut source = remote::Zenoh::open(endpoint, &args.prefix, &args.finger)?;
            return panel(&mut source, &args.finger, remote::PERIOD_HINT);
        }
        #[cfg(not(feature = "zenoh"))]
        return Err(anyhow::anyhow!(
            "--zenoh {endpoint}: {}",
            crate::base::failure::WITHOUT_ZENOH
        ));
    }
    let bus = Bus::passive(&args.prefix, &args.finger);
    let (node, _) = ipc::named_node(&format!("{}/hand-monitor", bus.prefix))?;
    let mut source = Local {
        node,
        bus,
        period: args.period,
        attached: None,
        last_attach_try: Instant::now() - Duration::from_secs(1),
    };
    panel(&mut source, &args.finger, args.period)
}

/// The front panel over `source` until `q`, Esc or Ctrl-C: drain often (a lockstep set must
/// never wait for the monitor), draw at 20 Hz.
fn panel(source: &mut impl Source, finger: &str, period: f64) -> Result<()> {
    enable_raw_mode().context("the monitor needs a terminal")?;
    let mut stdout = std::io::stdout();
    crossterm::execute!(stdout, EnterAlternateScreen)?;
    let mut term = TerminalGuard(Terminal::new(CrosstermBackend::new(stdout))?);
    let mut finger = finger.to_string();
    let mut fingers: Vec<String> = Vec::new();
    let mut last_listed = Instant::now() - Duration::from_secs(2);
    let mut st = MonitorState::new(period);
    let mut last_draw = Instant::now() - Duration::from_secs(1);
    loop {
        let live = source.poll(&mut st)?;
        if last_listed.elapsed() >= Duration::from_secs(1) {
            last_listed = Instant::now();
            fingers = source.fingers();
        }
        if last_draw.elapsed() >= Duration::from_millis(50) {
            last_draw = Instant::now();
            st.compact();
            let header = header_of(source.prefix(), &finger, &fingers) + &source.via();
            let status = if source.attached() {
                header.clone()
            } else {
                format!("{header} (waiting for the process set)")
            };
            term.0.draw(|f| draw::draw(f, &st, &live, &status))?;
        }
        match key()? {
            Key::Quit => break,
            Key::Nothing => {}
            k => {
                if let Some(next) = step(&fingers, &finger, k) {
                    // Watch another finger: its own services, a fresh picture.
                    source.watch(&next);
                    finger = next;
                    st = MonitorState::new(period);
                    last_draw = Instant::now() - Duration::from_secs(1);
                }
            }
        }
        if crate::base::signal::interrupted() {
            break;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tab_steps_through_the_fingers_and_the_header_shows_which() {
        let f: Vec<String> = ["thumb", "index", "middle"].map(String::from).into();
        assert_eq!(step(&f, "thumb", Key::Next).as_deref(), Some("index"));
        assert_eq!(step(&f, "middle", Key::Next).as_deref(), Some("thumb"));
        assert_eq!(step(&f, "thumb", Key::Previous).as_deref(), Some("middle"));
        assert_eq!(
            step(&f[..1], "thumb", Key::Next),
            None,
            "one finger: nothing to switch"
        );
        assert_eq!(header_of("p", "thumb", &f[..1]), "p/thumb");
        assert!(header_of("p", "index", &f).contains("thumb [index] middle"));
    }
    use ratatui::backend::TestBackend;
    use shared::msg::Stamp;

    fn feed(st: &mut MonitorState, periods: u64) {
        for k in 0..periods {
            let t = k as f64 * 0.001;
            let mut r: ReferenceSample = zeroed_sample();
            r.k = k;
            r.t = t;
            r.joints = 2;
            r.preview[0].q = [t.sin(), t.sin(), 0.0, 0.0];
            r.scheduled_ns = 1_000 + k * 1_000_000;
            let rs = Stamp {
                seq: k,
                published_ns: r.scheduled_ns + 20_000,
            };
            st.on_reference(&rs, &r);
            let mut c: CommandSample = zeroed_sample();
            c.k = k;
            c.t = t;
            c.solve_ns = 9_000;
            st.on_command(
                &Stamp {
                    seq: k,
                    published_ns: 0,
                },
                &c,
            );
            let mut s: StateSample = zeroed_sample();
            s.k = k;
            s.t = t;
            s.joints = 2;
            s.q = [0.9 * t.sin(), t.sin(), 0.0, 0.0];
            s.origin_ns = rs.published_ns;
            st.on_state(
                &Stamp {
                    seq: k,
                    published_ns: rs.published_ns + 80_000,
                },
                &s,
            );
        }
    }

    /// Zeroed samples built through their in-place defaults.
    fn zeroed_sample<T: iceoryx2::prelude::PlacementDefault>() -> T {
        let mut v = std::mem::MaybeUninit::<T>::uninit();
        // SAFETY: placement_default initialises every field (plain data).
        unsafe {
            T::placement_default(v.as_mut_ptr());
            v.assume_init()
        }
    }

    /// The panel drawn on a test backend `width` wide, as text (reference-gen and controller
    /// alive, the plant as given).
    fn render(st: &MonitorState, plant: bool, width: u16) -> String {
        let mut term = Terminal::new(TestBackend::new(width, 40)).unwrap();
        let live = Liveness {
            reference_gen: true,
            controller: true,
            plant,
        };
        term.draw(|f| draw::draw(f, st, &live, "hand/thumb"))
            .unwrap();
        term.backend()
            .buffer()
            .content()
            .iter()
            .map(|c| c.symbol())
            .collect()
    }

    #[test]
    fn draws_the_servo_bridge_frames() {
        let mut st = MonitorState::new(0.001);
        feed(&mut st, 100);
        let mut s: StateSample = zeroed_sample();
        s.joints = 2;
        s.source = shared::msg::Source::ESTIMATED;
        s.k = 100;
        st.on_state(&Stamp::default(), &s);
        let mut f: shared::msg::ServoSample = zeroed_sample();
        f.frame = 41;
        f.channels = 2;
        f.output = shared::msg::OutputState::HOLD;
        f.channel[..2].copy_from_slice(&[0, 3]);
        f.pulse_us[..2].copy_from_slice(&[1520.0, 2100.0]);
        f.excess_us[..2].copy_from_slice(&[0.0, 170.4]);
        f.write_started_ns = 1_000_000;
        f.write_done_ns = 1_021_500;
        st.on_servo(&Stamp::default(), &f);
        st.compact();
        let text = render(&st, true, 160);
        for needle in [
            "● servo-bridge",
            "servo hold",
            "ch0 1520.0 µs",
            "ch3 2100.0 µs ▲clipped +170 µs",
            "frames 42 (clipped 1)",
            "serial write 21.5 µs",
            "serial failures 0",
        ] {
            assert!(text.contains(needle), "{needle} not drawn in {text}");
        }
    }

    #[test]
    fn draws_recorded_samples() {
        let mut st = MonitorState::new(0.001);
        feed(&mut st, 3000);
        st.compact();
        assert_eq!(st.joints, 2);
        assert!(!st.error[0].is_empty() && !st.e2e_us.is_empty() && !st.jitter_us.is_empty());
        let (t, last_err) = *st.error[0].back().unwrap();
        assert!(t > 2.99);
        assert!((last_err - (0.1 * t.sin()).to_degrees()).abs() < 1e-9);
        assert!((st.e2e_us.back().unwrap().1 - 80.0).abs() < 1e-9);
        let text = render(&st, false, 140);
        for needle in [
            "hand monitor",
            "joint 1 angle",
            "joint 2 error",
            "controller step 9.0 µs",
            "end to end 80.0 µs",
            "reference-gen jitter 20.0 µs",
            "● controller",
            "○ plant",
        ] {
            assert!(text.contains(needle), "{needle} not drawn");
        }
        // The charts are drawn (Braille dots present).
        assert!(text.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)));
        // On 100 columns the status is whole: its counts are a line of their own.
        let narrow = render(&st, false, 100);
        assert!(narrow.contains("(q quits)"), "{narrow}");
    }
}
