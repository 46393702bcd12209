//! Fuzzing every decoder that reads bytes from outside the process: the Zenoh wire
//! (`record::wire::decode`), the recorded-reference CSV (`Table::parse`, `Recorded::from_table`),
//! the configuration (`config::parse_hand`), the Maestro's answers (Get Errors, Get Position:
//! two bytes, every one of the 65,536 tried) and the emulated board's decoders of what a bridge
//! writes (Maestro compact protocol, SSC-32 lines). A deterministic mutation fuzzer: valid seeds
//! mutated (bit flips, byte changes, insertions, deletions, truncations, splices, repeats) and
//! random bytes; every input must give a value or a typed error, never a panic or a hang.
//! `FUZZ_ITERATIONS` (default 20,000 per target) sets the effort; a failure prints the input.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use record::wire;
use servo_bridge::protocol::{maestro_errors, ssc32_parse, MaestroDecoder, MaestroErrors};
use shared::config;
use shared::reference::recorded::{HandJoints, Recorded, Table, Unit};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Interesting bytes for text formats and binary layouts alike.
const SPECIAL: &[u8] = b"\x00\xff\x7f\x80\n\r,.#=[]{}\"'-+eE9 \t\\";

fn mutate(rng: &mut Rng, seeds: &[Vec<u8>]) -> Vec<u8> {
    let mut v = seeds[rng.below(seeds.len())].clone();
    for _ in 0..1 + rng.below(8) {
        let len = v.len();
        match rng.below(8) {
            0 if len > 0 => {
                let i = rng.below(len);
                v[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                v[i] = SPECIAL[rng.below(SPECIAL.len())];
            }
            2 => {
                let i = rng.below(len + 1);
                v.insert(i, rng.next() as u8);
            }
            3 if len > 0 => {
                v.remove(rng.below(len));
            }
            4 => v.truncate(rng.below(len + 1)),
            5 => {
                let other = &seeds[rng.below(seeds.len())];
                let at = rng.below(other.len() + 1);
                let i = rng.below(len + 1);
                v.splice(i..i, other[at..].iter().copied().take(64));
            }
            6 if len > 0 => {
                let (a, b) = (rng.below(len), rng.below(len));
                let (a, b) = (a.min(b), a.max(b));
                let chunk: Vec<u8> = v[a..b].to_vec();
                v.splice(b..b, chunk);
            }
            _ => {
                let n = rng.below(32);
                v.extend((0..n).map(|_| rng.next() as u8));
            }
        }
    }
    v
}

fn iterations() -> usize {
    std::env::var("FUZZ_ITERATIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000)
}

/// Run `target` on mutated seeds and random inputs; a panic is reported with the input.
fn fuzz(name: &str, seeds: Vec<Vec<u8>>, target: impl Fn(&[u8])) {
    let mut rng = Rng(name.len() as u64 * 7919);
    let start = std::time::Instant::now();
    let n = iterations();
    for i in 0..n {
        let input = if i % 10 == 9 {
            (0..rng.below(256)).map(|_| rng.next() as u8).collect()
        } else {
            mutate(&mut rng, &seeds)
        };
        if catch_unwind(AssertUnwindSafe(|| target(&input))).is_err() {
            panic!("{name}: panicked on {:?}", String::from_utf8_lossy(&input));
        }
    }
    eprintln!(
        "{name}: {n} inputs in {:.2} s, no crash",
        start.elapsed().as_secs_f64()
    );
}

#[test]
fn the_wire_decoder_takes_any_bytes() {
    let mut seeds = Vec::new();
    for stream in 0..4u8 {
        for count in [0u8, 1, 2, 3, 4, 24, 255] {
            let mut m = wire::MAGIC.to_vec();
            m.extend_from_slice(&wire::VERSION.to_le_bytes());
            m.extend_from_slice(&[stream, count]);
            m.extend_from_slice(&100u32.to_le_bytes());
            m.extend_from_slice(&0u32.to_le_bytes());
            m.extend_from_slice(&7u64.to_le_bytes());
            for w in 0..40u64 {
                m.extend_from_slice(&(w * 0x0101_0101).to_le_bytes());
            }
            seeds.push(m);
        }
    }
    fuzz("wire", seeds, |b| {
        let _ = wire::decode(b);
    });
}

fn configs() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut out: Vec<Vec<u8>> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
        .map(|e| std::fs::read(e.path()).unwrap())
        .collect();
    out.sort();
    out
}

#[test]
fn the_configuration_parser_takes_any_text() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/fuzz.toml");
    fuzz("configuration", configs(), |b| {
        let _ = config::parse_hand(&String::from_utf8_lossy(b), &path, "fuzz");
    });
}

#[test]
fn the_recorded_reference_reader_takes_any_text() {
    let csv =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/hand-grasp.csv"))
            .unwrap();
    let small = b"t,thumb.1,thumb.2\n0,0.1,0.2\n0.5,0.3,0.1\n1.0,0.2,0.2\n".to_vec();
    let wide = (-1.0, 2.0);
    let hand = HandJoints {
        fingers: vec![
            ("thumb", vec![wide; 2]),
            ("index", vec![wide; 3]),
            ("middle", vec![wide; 3]),
            ("ring", vec![wide; 3]),
            ("little", vec![wide; 3]),
        ],
    };
    fuzz("recorded", vec![csv, small], |b| {
        if let Ok(t) = Table::parse(&String::from_utf8_lossy(b)) {
            for unit in [Unit::Rad, Unit::Deg] {
                if let Ok(r) = Recorded::from_table(&t, "thumb", unit, &hand) {
                    for k in 0..r.joints() {
                        let _ = r.joint(k, 0.25);
                    }
                }
            }
        }
    });
}

#[test]
fn every_two_byte_maestro_answer_decodes() {
    for v in 0..=u16::MAX {
        let b = v.to_le_bytes();
        let names = maestro_errors(b);
        assert_eq!(names.len(), (v & 0x1ff).count_ones() as usize, "{v:#06x}");
        let _ = MaestroErrors(v).to_string();
    }
}

#[test]
fn the_emulated_boards_decoders_take_any_bytes() {
    let maestro = vec![
        vec![0x84, 0x00, 0x70, 0x2e],
        vec![0x9f, 0x03, 0x00, 0x70, 0x2e, 0x70, 0x2e, 0x70, 0x2e],
        vec![0xa1, 0x90, 0x06, 0x87, 0x01, 0x10, 0x00],
    ];
    fuzz("maestro-decoder", maestro, |b| {
        let mut d = MaestroDecoder::default();
        let (mid, _) = b.split_at(b.len() / 2);
        let _ = d.feed(mid);
        let _ = d.feed(&b[mid.len()..]);
    });
    let ssc = vec![
        b"#0P1500#1P1200T20".to_vec(),
        b"#0P1500S100".to_vec(),
        b"#12P2500#13P500T1000".to_vec(),
        b"Q".to_vec(),
    ];
    fuzz("ssc32-parser", ssc, |b| {
        let _ = ssc32_parse(&String::from_utf8_lossy(b));
    });
}
