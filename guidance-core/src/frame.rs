//! The binary frame every uplinked message travels in: 4 magic bytes, the
//! format version (u16 LE), the payload length (u32 LE), the postcard
//! payload, and the CRC-32 (u32 LE) of every byte before it. The plan
//! (`"GCPL"`), the ground's reference updates (`"GCRU"`) and guidance
//! updates (`"GCGU"`) share it; a link may carry several frames back to
//! back ([`frame_len`] finds where each ends).

use crate::crc::crc32;
use core::fmt;
use serde::{Deserialize, Serialize};

/// Bytes before the payload.
pub const HEADER: usize = 4 + 2 + 4;
/// Bytes after the payload.
pub const TRAILER: usize = 4;

/// A frame whose envelope does not check; nothing was read from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FrameError {
    /// Fewer bytes than the frame needs.
    Truncated,
    /// More bytes than the frame holds.
    TrailingBytes,
    /// Not a frame of this kind.
    BadMagic,
    /// Format version not supported.
    UnsupportedVersion {
        /// Version found.
        found: u16,
        /// Version this software reads.
        supported: u16,
    },
    /// The CRC does not match: the frame was corrupted.
    CrcMismatch {
        /// CRC stored in the frame.
        stored: u32,
        /// CRC of the bytes received.
        computed: u32,
    },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::Truncated => write!(f, "frame truncated"),
            FrameError::TrailingBytes => write!(f, "bytes after the end of the frame"),
            FrameError::BadMagic => write!(f, "bad magic"),
            FrameError::UnsupportedVersion { found, supported } => {
                write!(f, "format version {found}, this software reads {supported}")
            }
            FrameError::CrcMismatch { stored, computed } => {
                write!(f, "frame corrupted: CRC {computed:#010x}, frame says {stored:#010x}")
            }
        }
    }
}

/// An update frame that cannot be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MessageError {
    /// The envelope (magic, version, length, CRC).
    Frame(FrameError),
    /// The payload is not a valid encoding or exceeds a capacity.
    Payload,
    /// The payload decodes, but not from the one encoding of what it
    /// holds (an over-long varint): it was not written by an encoder.
    NonCanonical,
}

impl fmt::Display for MessageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MessageError::Frame(e) => write!(f, "{e}"),
            MessageError::Payload => write!(f, "payload is not a valid encoding or exceeds a capacity"),
            MessageError::NonCanonical => write!(f, "payload is not the canonical encoding of what it holds"),
        }
    }
}

impl core::error::Error for MessageError {}

/// The frame did not fit the buffer given to an `encode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BufferTooSmall;

/// Write `value` as a frame into `buf`; returns the bytes written.
pub fn encode<'a, T: Serialize>(magic: [u8; 4], version: u16, value: &T, buf: &'a mut [u8]) -> Result<&'a [u8], BufferTooSmall> {
    let (head, rest) = buf.split_at_mut_checked(HEADER).ok_or(BufferTooSmall)?;
    let room = rest.len().checked_sub(TRAILER).ok_or(BufferTooSmall)?;
    let payload_len = postcard::to_slice(value, rest.get_mut(..room).ok_or(BufferTooSmall)?).map_err(|_| BufferTooSmall)?.len();
    let len32 = u32::try_from(payload_len).map_err(|_| BufferTooSmall)?;
    let v = version.to_le_bytes();
    let l = len32.to_le_bytes();
    for (d, s) in head.iter_mut().zip(magic.iter().chain(&v).chain(&l)) {
        *d = *s;
    }
    let end = HEADER + payload_len;
    let crc = crc32(buf.get(..end).ok_or(BufferTooSmall)?);
    buf.get_mut(end..end + TRAILER).ok_or(BufferTooSmall)?.copy_from_slice(&crc.to_le_bytes());
    buf.get(..end + TRAILER).ok_or(BufferTooSmall)
}

/// The payload of a frame whose magic, version, length and CRC check.
pub fn payload(magic: [u8; 4], version: u16, bytes: &[u8]) -> Result<&[u8], FrameError> {
    let head = bytes.get(..HEADER).ok_or(FrameError::Truncated)?;
    if head.get(..4) != Some(&magic[..]) {
        return Err(FrameError::BadMagic);
    }
    let field = |r: core::ops::Range<usize>| head.get(r).ok_or(FrameError::Truncated);
    let found = u16::from_le_bytes(field(4..6)?.try_into().map_err(|_| FrameError::Truncated)?);
    if found != version {
        return Err(FrameError::UnsupportedVersion { found, supported: version });
    }
    let len32 = u32::from_le_bytes(field(6..10)?.try_into().map_err(|_| FrameError::Truncated)?);
    let len = usize::try_from(len32).map_err(|_| FrameError::Truncated)?;
    let end = HEADER.checked_add(len).ok_or(FrameError::Truncated)?;
    let frame_len = end.checked_add(TRAILER).ok_or(FrameError::Truncated)?;
    if bytes.len() < frame_len {
        return Err(FrameError::Truncated);
    }
    if bytes.len() > frame_len {
        return Err(FrameError::TrailingBytes);
    }
    let body = bytes.get(..end).ok_or(FrameError::Truncated)?;
    let tail = bytes.get(end..frame_len).ok_or(FrameError::Truncated)?;
    let stored = u32::from_le_bytes(tail.try_into().map_err(|_| FrameError::Truncated)?);
    let computed = crc32(body);
    if stored != computed {
        return Err(FrameError::CrcMismatch { stored, computed });
    }
    body.get(HEADER..).ok_or(FrameError::Truncated)
}

/// The length of the frame `bytes` starts with, from its header alone
/// (magic and CRC unchecked): where the next frame of a bundle begins.
pub fn frame_len(bytes: &[u8]) -> Result<usize, FrameError> {
    let l = bytes.get(6..HEADER).ok_or(FrameError::Truncated)?;
    let len = usize::try_from(u32::from_le_bytes(l.try_into().map_err(|_| FrameError::Truncated)?)).map_err(|_| FrameError::Truncated)?;
    HEADER.checked_add(len).and_then(|n| n.checked_add(TRAILER)).ok_or(FrameError::Truncated)
}

/// Read the payload of a checked frame into `value` with `read`, which
/// must take every byte of it; the payload must then be exactly the
/// encoding of `value` ([`encodes_to`]).
pub(crate) fn decode_with<T: Serialize>(
    magic: [u8; 4],
    version: u16,
    bytes: &[u8],
    value: &mut T,
    read: impl FnOnce(&mut T, &mut Reader<'_>) -> Result<(), ()>,
) -> Result<(), MessageError> {
    let payload = payload(magic, version, bytes).map_err(MessageError::Frame)?;
    let mut r = Reader(payload);
    read(value, &mut r).map_err(|()| MessageError::Payload)?;
    if !r.is_done() {
        return Err(MessageError::Payload);
    }
    if !encodes_to(value, payload) {
        return Err(MessageError::NonCanonical);
    }
    Ok(())
}

/// `true` when the postcard encoding of `value` is exactly `bytes`,
/// compared byte by byte as it is serialised (no buffer). postcard reads
/// an over-long varint (`0x80 0x00` for 0) as the short one; this is what
/// refuses such a payload, so that every accepted frame re-encodes to
/// itself and one message has one frame.
pub(crate) fn encodes_to<T: Serialize>(value: &T, bytes: &[u8]) -> bool {
    postcard::serialize_with_flavor(value, SameBytes(bytes)).unwrap_or(false)
}

/// A postcard flavor that consumes `expected` as bytes are written and
/// stops at the first that differs.
struct SameBytes<'a>(&'a [u8]);

impl postcard::ser_flavors::Flavor for SameBytes<'_> {
    type Output = bool;
    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        match self.0.split_first() {
            Some((&b, rest)) if b == data => {
                self.0 = rest;
                Ok(())
            }
            _ => Err(postcard::Error::SerializeBufferFull),
        }
    }
    fn finalize(self) -> postcard::Result<bool> {
        Ok(self.0.is_empty())
    }
}

/// A cursor over postcard bytes, for decoding a large message element by
/// element into storage it already has (the stack holds one element at a
/// time).
pub(crate) struct Reader<'a>(pub &'a [u8]);

impl Reader<'_> {
    /// The next value.
    pub(crate) fn take<T: serde::de::DeserializeOwned>(&mut self) -> Result<T, ()> {
        let (v, rest) = postcard::take_from_bytes(self.0).map_err(|_| ())?;
        self.0 = rest;
        Ok(v)
    }

    /// A list as postcard writes a `heapless::Vec`: varint length, then the
    /// elements; a length over the capacity is an error.
    pub(crate) fn list<T: serde::de::DeserializeOwned, const N: usize>(&mut self, out: &mut heapless::Vec<T, N>) -> Result<(), ()> {
        let n: usize = self.take()?;
        if n > N {
            return Err(());
        }
        out.clear();
        for _ in 0..n {
            out.push(self.take()?).map_err(|_| ())?;
        }
        Ok(())
    }

    /// `true` when every byte was read.
    pub(crate) fn is_done(&self) -> bool {
        self.0.is_empty()
    }
}
