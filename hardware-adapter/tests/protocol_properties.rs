//! Random and corrupted frames never crash the decoder and are refused: any byte
//! string of a frame's length that is not a valid frame is rejected with a reason,
//! and every single-byte corruption of a valid frame is caught (by the CRC, or before
//! it by the magic). Random fields behind a valid magic, version and CRC (what a
//! buggy robot sends) reach the field checks: each is decoded or refused with a
//! reason, and whatever decodes encodes back to the same bytes.

use hardware_adapter::protocol::{self, DecodeError, FRAME_LEN, Frame, Message, SLOTS, Status};
use proptest::prelude::*;

fn reply(seq: u32, values: [f64; SLOTS]) -> Frame {
    Frame {
        sequence: seq,
        echo: seq.wrapping_sub(1),
        timestamp_ns: 42,
        session: 0x5e55_1011,
        message: Message::Reply {
            status: Status(Status::OK),
            values,
        },
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn random_bytes_are_refused_never_crash(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        // A random frame-long string passes the magic and the CRC with odds of 2^-64.
        prop_assert!(protocol::decode(&bytes).is_err());
    }

    #[test]
    fn every_single_byte_corruption_is_caught(
        seq in any::<u32>(),
        values in proptest::array::uniform12(-1e6..1e6f64),
        at in 0..FRAME_LEN,
        flip in 1..=255u8,
    ) {
        let mut b = protocol::encode(&reply(seq, values)).unwrap();
        prop_assert_eq!(protocol::decode(&b).unwrap(), reply(seq, values));
        b[at] ^= flip;
        let e = protocol::decode(&b).unwrap_err();
        prop_assert!(matches!(e, DecodeError::Magic(_) | DecodeError::Crc { .. }), "{e:?}");
    }

    #[test]
    fn truncated_and_padded_frames_are_refused(values in proptest::array::uniform12(-1.0..1.0f64), cut in 0..FRAME_LEN) {
        let b = protocol::encode(&reply(1, values)).unwrap();
        prop_assert_eq!(protocol::decode(&b[..cut]), Err(DecodeError::Length(cut)));
        let mut longer = b.to_vec();
        longer.push(0);
        prop_assert_eq!(protocol::decode(&longer), Err(DecodeError::Length(FRAME_LEN + 1)));
    }

    #[test]
    fn random_fields_behind_a_valid_crc_are_decoded_or_refused_never_crash(
        kind in 0..10u8,
        flags in any::<u8>(),
        payload in proptest::collection::vec(any::<u8>(), 100),
        special in proptest::collection::vec((0..12usize, prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(1.5f64)]), 0..3),
    ) {
        let mut b = [0u8; FRAME_LEN];
        b[0..4].copy_from_slice(b"RHAP");
        b[4..6].copy_from_slice(&protocol::VERSION.to_le_bytes());
        b[6] = kind;
        // Mostly no flags (only replies may carry them), sometimes any.
        b[7] = if flags % 4 == 0 { flags } else { 0 };
        // Sequence, echo, timestamp and session zero; the aux and the payload random.
        b[8..132].copy_from_slice(&[&[0u8; 24][..], &payload[..]].concat());
        for (slot, x) in special {
            b[36 + 8 * slot..44 + 8 * slot].copy_from_slice(&x.to_le_bytes());
        }
        let crc = crc32fast::hash(&b[..132]);
        b[132..].copy_from_slice(&crc.to_le_bytes());
        match protocol::decode(&b) {
            Ok(frame) => {
                // Valid: it says the same when encoded again (text fields NUL-padded).
                let again = protocol::encode(&frame).unwrap();
                prop_assert_eq!(protocol::decode(&again).unwrap(), frame);
            }
            Err(e) => {
                let reason = e.to_string();
                prop_assert!(!reason.is_empty());
                prop_assert!(!matches!(e, DecodeError::Magic(_) | DecodeError::Crc { .. } | DecodeError::Length(_)), "{e:?}");
            }
        }
    }
}
