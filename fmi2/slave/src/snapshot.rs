//! FMU states as bytes (`fmi2SerializeFMUstate`): a model's serde-derived snapshot in the compact
//! postcard encoding, framed by a header that names the format version, the model and its GUID,
//! and closed by a CRC-32, so truncated, corrupted or foreign bytes are refused before anything
//! is decoded. A checksum catches accidents, not lies: what decodes is then checked as a whole
//! by the model and the life cycle (see `Instance::restore_state`).

use super::ModelError;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Marks the start of a serialized state.
const MAGIC: &[u8; 8] = b"CFMUSTv\0";
/// Bumped whenever the layout of any model's snapshot changes.
pub const FORMAT_VERSION: u16 = 6;

#[derive(serde::Serialize, serde::Deserialize)]
struct Header<'a> {
    version: u16,
    model: &'a str,
    guid: &'a str,
}

/// The bytes of `body`, framed for the model `model` with GUID `guid`.
pub fn frame<S: Serialize>(model: &str, guid: &str, body: &S) -> Vec<u8> {
    // Serializing plain numbers, strings and options into a Vec cannot fail.
    frame_payload(model, guid, &postcard::to_stdvec(body).unwrap_or_default())
}

/// Frames an encoded payload (what [`frame`] does after encoding; the fuzzers and tests forge
/// payloads with it).
pub fn frame_payload(model: &str, guid: &str, payload: &[u8]) -> Vec<u8> {
    let header = Header {
        version: FORMAT_VERSION,
        model,
        guid,
    };
    let mut bytes = MAGIC.to_vec();
    bytes.extend(postcard::to_stdvec(&header).unwrap_or_default());
    bytes.extend_from_slice(payload);
    let sum = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&sum.to_le_bytes());
    bytes
}

/// The body framed in `bytes`, if they are an intact state of the model `model` / `guid`.
/// Only the one encoding [`frame`] writes is taken (an over-long number is refused), so bytes
/// that decode save back to the same bytes.
pub fn unframe<S: Serialize + DeserializeOwned>(
    model: &str,
    guid: &str,
    bytes: &[u8],
) -> Result<S, ModelError> {
    let payload = payload(model, guid, bytes)?;
    let (value, rest) = postcard::take_from_bytes::<S>(payload)
        .map_err(|e| ModelError(format!("FMU state is malformed: {e}")))?;
    if !rest.is_empty() {
        return Err(ModelError(format!(
            "FMU state has {} bytes too many",
            rest.len()
        )));
    }
    if postcard::to_stdvec(&value).ok().as_deref() != Some(payload) {
        return Err(ModelError(
            "FMU state is not in the encoding this FMU writes".into(),
        ));
    }
    Ok(value)
}

/// The encoded payload framed in `bytes`, once the frame is checked.
pub fn payload<'a>(model: &str, guid: &str, bytes: &'a [u8]) -> Result<&'a [u8], ModelError> {
    if bytes.len() < MAGIC.len() + 4 {
        return Err(ModelError(format!(
            "FMU state of {} bytes is too short to be one",
            bytes.len()
        )));
    }
    let (body, sum) = bytes.split_at(bytes.len() - 4);
    let Some(framed) = body.strip_prefix(MAGIC.as_slice()) else {
        return Err(ModelError(
            "these bytes are not an FMU state of this product".into(),
        ));
    };
    let expected = u32::from_le_bytes(sum.try_into().unwrap_or_default());
    if crc32fast::hash(body) != expected {
        return Err(ModelError(
            "FMU state is corrupted (checksum mismatch)".into(),
        ));
    }
    let (header, payload) = postcard::take_from_bytes::<Header>(framed)
        .map_err(|e| ModelError(format!("FMU state header is malformed: {e}")))?;
    if header.version != FORMAT_VERSION {
        return Err(ModelError(format!(
            "FMU state format version {}; this FMU reads version {FORMAT_VERSION}",
            header.version
        )));
    }
    if header.model != model || header.guid != guid {
        return Err(ModelError(format!(
            "FMU state belongs to {} with GUID {}, not {model} with GUID {guid}",
            header.model, header.guid
        )));
    }
    Ok(payload)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Sample {
        x: f64,
        text: String,
        absent: Option<f64>,
        flag: bool,
    }

    fn sample() -> Sample {
        Sample {
            x: -0.0,
            text: "rise 10us to 60deg".into(),
            absent: None,
            flag: true,
        }
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let bytes = frame("M", "{guid}", &sample());
        let back: Sample = unframe("M", "{guid}", &bytes).unwrap();
        assert_eq!(back, sample());
        assert!(back.x.is_sign_negative());
        assert_eq!(frame("M", "{guid}", &back), bytes);
    }

    #[test]
    fn truncated_corrupted_and_foreign_bytes_are_refused() {
        let bytes = frame("M", "{guid}", &sample());
        for n in 0..bytes.len() {
            assert!(
                unframe::<Sample>("M", "{guid}", &bytes[..n]).is_err(),
                "truncated to {n}"
            );
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x40;
            assert!(
                unframe::<Sample>("M", "{guid}", &b).is_err(),
                "byte {i} flipped"
            );
        }
        let e = unframe::<Sample>("M", "{other}", &bytes).unwrap_err();
        assert!(e.0.contains("{other}"), "{e}");
        assert!(unframe::<Sample>("N", "{guid}", &bytes).is_err());
    }

    #[test]
    fn a_bad_flag_is_refused_even_with_a_good_checksum() {
        let mut bytes = frame("M", "{guid}", &sample());
        let n = bytes.len();
        bytes[n - 5] = 2; // the bool, last field of the body
        let sum = crc32fast::hash(&bytes[..n - 4]);
        bytes[n - 4..].copy_from_slice(&sum.to_le_bytes());
        assert!(unframe::<Sample>("M", "{guid}", &bytes).is_err());
    }
}
