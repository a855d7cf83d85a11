//! Random and corrupted frames never crash the decoder and are refused: any byte
//! string of a frame's length that is not a valid frame is rejected with a reason,
//! and every single-byte corruption of a valid frame is caught (by the CRC, or before
//! it by the magic).

use hardware_adapter::protocol::{self, DecodeError, FRAME_LEN, Frame, Message, SLOTS, Status};
use proptest::prelude::*;

fn reply(seq: u32, values: [f64; SLOTS]) -> Frame {
    Frame {
        sequence: seq,
        echo: seq.wrapping_sub(1),
        timestamp_ns: 42,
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
        // A random 128-byte string passes the magic and the CRC with odds of 2^-64.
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
}
