//! bincode 2 (serde) encoding, straight into a caller's buffer (a loaned shared-memory slice).

use super::messages::Envelope;
use bincode::config::{Configuration, standard};
use bincode::enc::write::SizeWriter;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Decoding refuses anything claiming more than this (a malformed length prefix must not
/// make a robot allocate gigabytes).
pub const MAX_MESSAGE_BYTES: usize = 16 << 20;

fn config() -> Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<MAX_MESSAGE_BYTES>,
> {
    standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Bytes `message` encodes to.
pub fn encoded_len<T: Serialize>(message: &Envelope<T>) -> usize {
    let mut size = SizeWriter::default();
    bincode::serde::encode_into_writer(message, &mut size, config())
        .expect("messages always encode");
    size.bytes_written
}

/// Encodes into `buf` (exactly `encoded_len` bytes long); returns the bytes written.
pub fn encode_into<T: Serialize>(message: &Envelope<T>, buf: &mut [u8]) -> usize {
    bincode::serde::encode_into_slice(message, buf, config()).expect("buffer sized by encoded_len")
}

pub fn encode<T: Serialize>(message: &Envelope<T>) -> Vec<u8> {
    let mut buf = vec![0; encoded_len(message)];
    encode_into(message, &mut buf);
    buf
}

/// Decodes a whole message; trailing bytes make it malformed.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Option<Envelope<T>> {
    match bincode::serde::decode_from_slice(bytes, config()) {
        Ok((message, used)) if used == bytes.len() => Some(message),
        _ => None,
    }
}

/// The version field alone (it leads every envelope), to tell an old or future peer from garbage.
pub fn peek_version(bytes: &[u8]) -> Option<u16> {
    bincode::serde::decode_from_slice::<u16, _>(bytes, config())
        .ok()
        .map(|(v, _)| v)
}
