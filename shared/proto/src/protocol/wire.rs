//! Frames on the wire: a fixed header (magic, protocol version, run id, sender), the message
//! encoded with bincode 2, and a 16-byte tag, BLAKE3 in keyed mode over everything before
//! it. The auctioneer signs announcements with the run's announcement key; each robot signs
//! its reports with its own key, derived from the run's secret and handed only to that
//! robot, so no other process can register, bid or acknowledge in its name.
//!
//! Decoding checks the cheap things first (length, magic, version, run), then the tag, and
//! only then decodes: a frame nobody signed costs a hash, never an allocation.

use bincode::config::{Configuration, standard};
use bincode::enc::write::SizeWriter;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Bumped whenever a message changes shape or meaning.
pub const PROTOCOL_VERSION: u16 = 6;
/// The sender id of the auctioneer.
pub const AUCTIONEER: u32 = u32::MAX;
const MAGIC: [u8; 2] = *b"RT";
/// magic, version, run, sender.
pub const HEADER_LEN: usize = 2 + 2 + 8 + 4;
/// The keyed tag closing every frame (a truncated BLAKE3 keyed hash).
pub const TAG_LEN: usize = 16;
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

/// A 256-bit key for the keyed hash.
#[derive(Clone, PartialEq, Eq)]
pub struct Key(pub [u8; 32]);

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Key(..)")
    }
}

impl Key {
    fn tag(&self, bytes: &[u8]) -> [u8; TAG_LEN] {
        let full = blake3::keyed_hash(&self.0, bytes);
        let mut tag = [0u8; TAG_LEN];
        tag.copy_from_slice(&full.as_bytes()[..TAG_LEN]);
        tag
    }

    /// The key as 64 hex digits.
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// A key from 64 hex digits (surrounding whitespace allowed).
    pub fn from_hex(text: &str) -> Option<Key> {
        let text = text.trim();
        if text.len() != 64 || !text.is_ascii() {
            return None;
        }
        let mut key = [0u8; 32];
        for (i, k) in key.iter_mut().enumerate() {
            *k = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).ok()?;
        }
        Some(Key(key))
    }
}

/// A run's secret: every key of the run derives from it.
#[derive(Clone)]
pub struct RunSecret(Key);

impl RunSecret {
    /// Fresh randomness from the operating system.
    pub fn random() -> Self {
        let mut key = [0u8; 32];
        rand::fill(&mut key);
        RunSecret(Key(key))
    }

    /// A fixed secret, for tests and tools that must reproduce frames.
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        RunSecret(Key(bytes))
    }

    /// The key the auctioneer signs its announcements with.
    pub fn announcements(&self) -> Key {
        Key(blake3::keyed_hash(&self.0.0, b"rata announcements").into())
    }

    /// Robot `id`'s own key, which signs its reports.
    pub fn robot(&self, id: u32) -> Key {
        self.derive(b"rata robot ", id)
    }

    /// The key of the party `id` of kind `context` (a robot, a host's gateway).
    pub fn derive(&self, context: &[u8], id: u32) -> Key {
        let mut context = context.to_vec();
        context.extend_from_slice(&id.to_le_bytes());
        Key(blake3::keyed_hash(&self.0.0, &context).into())
    }

    /// What robot `id` is handed: its own key and the key of the announcements.
    pub fn credentials(&self, id: u32) -> Credentials {
        Credentials {
            robot: self.robot(id),
            announcements: self.announcements(),
        }
    }
}

/// A robot's keys.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Credentials {
    /// Signs this robot's reports.
    pub robot: Key,
    /// Checks the auctioneer's announcements.
    pub announcements: Key,
}

impl Credentials {
    /// Two lines of hex, as a key file or a robot's standard input carries them.
    pub fn to_text(&self) -> String {
        format!("{}\n{}\n", self.robot.to_hex(), self.announcements.to_hex())
    }

    /// The keys from their two lines of hex (`to_text`), or None if that is not what `text` is.
    pub fn from_text(text: &str) -> Option<Credentials> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let robot = Key::from_hex(lines.next()?)?;
        let announcements = Key::from_hex(lines.next()?)?;
        lines.next().is_none().then_some(Credentials {
            robot,
            announcements,
        })
    }
}

/// Who sent a frame, and for which run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// The protocol version.
    pub version: u16,
    /// The run's id.
    pub run: u64,
    /// The sender: a robot id, or `AUCTIONEER`.
    pub sender: u32,
}

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// Too short, or not one of ours.
    Malformed,
    /// Of another protocol version.
    Version(u16),
    /// Of another run.
    ForeignRun,
    /// The tag does not match (forged, corrupted, or signed with another key).
    Unauthenticated,
    /// Authentic, but the message does not decode.
    Undecodable,
}

/// Bytes a frame of `message` takes.
pub fn frame_len<T: Serialize>(message: &T) -> usize {
    let mut size = SizeWriter::default();
    bincode::serde::encode_into_writer(message, &mut size, config())
        .expect("messages always encode");
    HEADER_LEN + size.bytes_written + TAG_LEN
}

/// Writes the frame of `message` into `buf` (exactly `frame_len` bytes).
pub fn encode_into<T: Serialize>(message: &T, header: Header, key: &Key, buf: &mut [u8]) {
    let body_end = buf.len() - TAG_LEN;
    buf[..2].copy_from_slice(&MAGIC);
    buf[2..4].copy_from_slice(&header.version.to_le_bytes());
    buf[4..12].copy_from_slice(&header.run.to_le_bytes());
    buf[12..16].copy_from_slice(&header.sender.to_le_bytes());
    let written =
        bincode::serde::encode_into_slice(message, &mut buf[HEADER_LEN..body_end], config())
            .expect("buffer sized by frame_len");
    debug_assert_eq!(HEADER_LEN + written, body_end);
    let tag = key.tag(&buf[..body_end]);
    buf[body_end..].copy_from_slice(&tag);
}

/// `message` framed: header, bincode body, tag.
pub fn encode<T: Serialize>(message: &T, header: Header, key: &Key) -> Vec<u8> {
    let mut buf = vec![0; frame_len(message)];
    encode_into(message, header, key, &mut buf);
    buf
}

/// A message with what it is signed as: framed straight into a transport's buffer (for
/// iceoryx2, a loaned shared-memory slice: no copy).
#[derive(Debug, Clone)]
pub struct Signed<T> {
    /// The message.
    pub message: T,
    /// Its header.
    pub header: Header,
    /// The key it is signed with.
    pub key: Key,
}

impl<T: Serialize> Signed<T> {
    /// The frame's length in bytes.
    pub fn len(&self) -> usize {
        frame_len(&self.message)
    }
    /// Never: a frame has a header and a tag.
    pub fn is_empty(&self) -> bool {
        false
    }
    /// Writes the frame into `buf`, exactly `len()` bytes.
    pub fn write(&self, buf: &mut [u8]) {
        encode_into(&self.message, self.header, &self.key, buf);
    }
    /// The frame as bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        encode(&self.message, self.header, &self.key)
    }
}

/// The header, if the frame is long enough and ours (magic), without authenticating it.
pub fn peek(bytes: &[u8]) -> Result<Header, FrameError> {
    if bytes.len() < HEADER_LEN + TAG_LEN || bytes[..2] != MAGIC {
        return Err(FrameError::Malformed);
    }
    let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
    let mut run = [0u8; 8];
    run.copy_from_slice(&bytes[4..12]);
    let mut sender = [0u8; 4];
    sender.copy_from_slice(&bytes[12..16]);
    Ok(Header {
        version: u16_at(2),
        run: u64::from_le_bytes(run),
        sender: u32::from_le_bytes(sender),
    })
}

/// The header of a frame of this protocol version and run (not yet authenticated).
pub fn header_for(bytes: &[u8], run: u64) -> Result<Header, FrameError> {
    let header = peek(bytes)?;
    if header.version != PROTOCOL_VERSION {
        return Err(FrameError::Version(header.version));
    }
    if header.run != run {
        return Err(FrameError::ForeignRun);
    }
    Ok(header)
}

/// The message's leading fields, decoded without authenticating the frame: enough to tell
/// whether it concerns the reader at all. Never act on it; `open` a frame before acting.
pub fn peek_body<T: DeserializeOwned>(bytes: &[u8]) -> Option<T> {
    let body = bytes.get(HEADER_LEN..bytes.len().checked_sub(TAG_LEN)?)?;
    bincode::serde::decode_from_slice(body, config())
        .ok()
        .map(|(v, _)| v)
}

/// Checks the frame's tag with `key`, decoding nothing; the end of its body.
pub fn authenticate(bytes: &[u8], key: &Key) -> Result<usize, FrameError> {
    if bytes.len() < HEADER_LEN + TAG_LEN {
        return Err(FrameError::Malformed);
    }
    let body_end = bytes.len() - TAG_LEN;
    // Constant-time comparison: a forger learns nothing from how long a refusal takes.
    let expected = blake3::keyed_hash(&key.0, &bytes[..body_end]);
    let mut got = [0u8; 32];
    got[..TAG_LEN].copy_from_slice(&bytes[body_end..]);
    got[TAG_LEN..].copy_from_slice(&expected.as_bytes()[TAG_LEN..]);
    if expected != blake3::Hash::from(got) {
        return Err(FrameError::Unauthenticated);
    }
    Ok(body_end)
}

/// Authenticates the frame with `key` and decodes the whole message; trailing bytes make
/// it undecodable.
pub fn open<T: DeserializeOwned>(bytes: &[u8], key: &Key) -> Result<T, FrameError> {
    let body_end = authenticate(bytes, key)?;
    match bincode::serde::decode_from_slice(&bytes[HEADER_LEN..body_end], config()) {
        Ok((message, used)) if HEADER_LEN + used == body_end => Ok(message),
        _ => Err(FrameError::Undecodable),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_opens_only_with_its_key_and_intact() {
        let secret = RunSecret::from_bytes([7; 32]);
        let header = Header {
            version: PROTOCOL_VERSION,
            run: 42,
            sender: 3,
        };
        let message = (5u32, String::from("bid"));
        let bytes = encode(&message, header, &secret.robot(3));
        assert_eq!(header_for(&bytes, 42), Ok(header));
        assert_eq!(open::<(u32, String)>(&bytes, &secret.robot(3)), Ok(message));
        assert_eq!(
            open::<(u32, String)>(&bytes, &secret.robot(4)),
            Err(FrameError::Unauthenticated)
        );
        let mut flipped = bytes.clone();
        flipped[HEADER_LEN] ^= 1;
        assert_eq!(
            open::<(u32, String)>(&flipped, &secret.robot(3)),
            Err(FrameError::Unauthenticated)
        );
        assert_eq!(header_for(&bytes, 41), Err(FrameError::ForeignRun));
        assert_eq!(header_for(&bytes[..20], 42), Err(FrameError::Malformed));
        assert_eq!(peek_body::<u32>(&bytes), Some(5));
    }

    #[test]
    fn credentials_round_trip_as_text_and_differ_per_robot() {
        let secret = RunSecret::random();
        let c = secret.credentials(9);
        assert_eq!(Credentials::from_text(&c.to_text()), Some(c.clone()));
        assert_ne!(secret.robot(9), secret.robot(10));
        assert_eq!(Credentials::from_text("zz\n"), None);
    }
}
