//! State bytes: where the life-cycle state and the time sit (the documented frame of
//! src/fmi2/bytes.rs: magic, u16 version, GUID as u32 length + bytes, u32 payload length, payload,
//! u64 FNV-1a checksum; the instance's payload begins with the u32 state code and the f64 time),
//! and a mutation that keeps the checksum right.

use crate::rng::Rng;
use crate::values::weird_real;
use fmi2_slave::state::State;

fn payload_start(bytes: &[u8]) -> Option<usize> {
    let n = u32::from_le_bytes(bytes.get(10..14)?.try_into().ok()?) as usize;
    Some(14 + n + 4)
}

pub fn saved_state(bytes: &[u8]) -> (Option<State>, Option<f64>) {
    let Some(p) = payload_start(bytes) else {
        return (None, None);
    };
    let code = bytes
        .get(p..p + 4)
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")));
    let time = bytes
        .get(p + 4..p + 12)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")));
    (code.and_then(State::from_code), time)
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Changes a few payload bytes and writes a matching checksum, so the bytes pass the frame and
/// reach the model's own decoding.
pub fn rechecksum_mutation(rng: &mut Rng, bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let (Some(p), true) = (payload_start(&b), b.len() > 8) else {
        return b;
    };
    let end = b.len() - 8;
    if p >= end {
        return b;
    }
    for _ in 0..1 + rng.below(3) {
        let at = p + rng.below(end - p);
        if rng.chance(0.5) && at + 8 <= end {
            let x = weird_real(rng);
            b[at..at + 8].copy_from_slice(&x.to_le_bytes());
        } else {
            b[at] = rng.next() as u8;
        }
    }
    let sum = fnv1a(&b[..end]);
    b[end..].copy_from_slice(&sum.to_le_bytes());
    b
}
