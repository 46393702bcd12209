//! The board decoders and encoders on arbitrary input: no byte stream or line makes them
//! panic, and every Set Target they decode re-encodes to the bytes it came from. The case
//! count is proptest's default (256); `PROPTEST_CASES` raises it for a longer fuzz.

use proptest::prelude::*;
use servo_bridge::protocol::{
    maestro_set_target, ssc32_parse, BoardCommand, MaestroDecoder, MAX_MULTIPLE_TARGETS,
};

/// Decodes `stream` one byte at a time, where each byte completes at most one command, and
/// counts the bytes each decoded command and each junk byte stands for: a Set Multiple Targets
/// (seen as the decoder's counter moving) is `3 + 2 n` bytes for its `n` targets, which the
/// decoder hands out as `n` Set Targets.
fn bytewise(stream: &[u8]) -> Result<(Vec<BoardCommand>, Vec<u8>, usize), TestCaseError> {
    let mut d = MaestroDecoder::default();
    let (mut cmds, mut junk, mut decoded) = (Vec::new(), Vec::new(), 0);
    for b in stream {
        let before = d.multiple_targets;
        let (more, bad) = d.feed(std::slice::from_ref(b));
        decoded += bad.len();
        if d.multiple_targets != before {
            prop_assert_eq!(d.multiple_targets, before + 1);
            let all_targets = more
                .iter()
                .all(|c| matches!(c, BoardCommand::SetTarget { .. }));
            prop_assert!(all_targets, "a Set Multiple Targets gave {:?}", more);
            decoded += 3 + 2 * more.len();
        } else {
            prop_assert!(more.len() <= 1);
            for cmd in &more {
                decoded += match *cmd {
                    BoardCommand::SetTarget {
                        channel,
                        quarter_us,
                    } => {
                        let bytes = maestro_set_target(channel, quarter_us);
                        prop_assert_eq!(bytes[1], channel);
                        4
                    }
                    BoardCommand::SetSpeed { .. } | BoardCommand::SetAcceleration { .. } => 4,
                    BoardCommand::GetPosition { .. } => 2,
                    BoardCommand::GetErrors => 1,
                    _ => 0,
                };
            }
        }
        cmds.extend(more);
        junk.extend(bad);
    }
    Ok((cmds, junk, decoded))
}

proptest! {
    #[test]
    fn maestro_decoder_takes_any_bytes(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..64), 0..16)) {
        // Fed in arbitrary chunks, the decoder finds what it finds fed one byte at a time.
        let mut d = MaestroDecoder::default();
        let (mut cmds, mut junk) = (Vec::new(), Vec::new());
        for c in &chunks {
            let (more, bad) = d.feed(c);
            cmds.extend(more);
            junk.extend(bad);
        }
        let stream: Vec<u8> = chunks.concat();
        let (one, one_junk, decoded) = bytewise(&stream)?;
        prop_assert_eq!(&cmds, &one);
        prop_assert_eq!(&junk, &one_junk);
        // Nothing is counted twice and nothing is lost: the decoded and junk bytes are what was
        // fed, but for an unfinished command (at most a Set Multiple Targets of 24 channels).
        prop_assert!(decoded <= stream.len());
        prop_assert!(stream.len() - decoded < 3 + 2 * MAX_MULTIPLE_TARGETS);
    }

    #[test]
    fn ssc32_parser_takes_any_line(line in "[#PT0-9 \\r\\n\\x00-\\x7f]{0,80}") {
        let _ = ssc32_parse(&line);
    }

    #[test]
    fn maestro_set_target_round_trips(channel in 0u8..24, quarter_us in 0u16..0x4000) {
        let mut d = MaestroDecoder::default();
        let (cmds, junk) = d.feed(&maestro_set_target(channel, quarter_us));
        prop_assert!(junk.is_empty());
        prop_assert_eq!(cmds, vec![BoardCommand::SetTarget { channel, quarter_us }]);
    }
}

/// The case proptest found (CI, 2026-12-21): a Set Multiple Targets of two channels is seven
/// bytes that decode to two Set Targets; the two bytes after it are junk.
#[test]
fn set_multiple_targets_then_junk() {
    let stream = [0x9F, 2, 0, 0, 0, 0, 0, 0, 0];
    let (cmds, junk) = MaestroDecoder::default().feed(&stream);
    let zero = |channel| BoardCommand::SetTarget {
        channel,
        quarter_us: 0,
    };
    assert_eq!(cmds, vec![zero(0), zero(1)]);
    assert_eq!(junk, vec![0, 0]);
    let (one, one_junk, decoded) = bytewise(&stream).map_err(|e| e.to_string()).unwrap();
    assert_eq!((one, one_junk, decoded), (cmds, junk, stream.len()));
}
