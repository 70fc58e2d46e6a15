//! The frame of `compliant_fmu::fmi2::bytes` around an FMU-state payload, written here a second
//! time on purpose: the tests (`tests/schema.rs`) and the state fuzzer (`fuzz/`) forge state
//! bytes with it, so it must not share the library's code. Included by `#[path]` from both.

/// Magic, format version 1, the GUID and the payload, each length-prefixed (u32, little
/// endian), then the FNV-1a 64 checksum of everything before it.
pub fn frame(guid: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + guid.len() + 32);
    out.extend_from_slice(b"CFMUSTv\0");
    out.extend_from_slice(&1u16.to_le_bytes());
    out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    let sum = out.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    });
    out.extend_from_slice(&sum.to_le_bytes());
    out
}
