//! A seeded mutator over valid inputs: bit flips, byte overwrites,
//! truncations, extensions, splices from another valid input, lies in a
//! length field, duplicated, reordered and deleted sections, and numbers
//! replaced by the floating-point values that break arithmetic.
//!
//! Input `i` of a run is mutated by a generator seeded from `(seed, i)`
//! alone, so that a run's counts do not depend on the thread count and any
//! input can be made again from its index.

use guidance_core::fixtures::SplitMix64;

/// The generator of input `index` of a run of `seed` for `target`.
pub fn rng(seed: u64, target: &str, index: u64) -> SplitMix64 {
    let tag = target.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
    let mut r = SplitMix64(seed ^ tag);
    r.0 ^= r.next_u64().wrapping_add(index.wrapping_mul(0xD1B5_4A32_D192_ED03));
    r
}

/// A number below `n` (0 when `n` is 0).
pub fn below(r: &mut SplitMix64, n: usize) -> usize {
    if n == 0 {
        0
    } else {
        (r.next_u64() % n as u64) as usize
    }
}

/// The kinds of mutation, each named in the counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// 1 to 8 bits flipped.
    BitFlips,
    /// 1 to 4 bytes overwritten.
    Bytes,
    /// Cut at a random length.
    Truncate,
    /// 1 to 64 random bytes appended.
    Extend,
    /// A section replaced by a section of another valid input.
    Splice,
    /// The length field given another value.
    LengthLie,
    /// A section copied to another place.
    Duplicate,
    /// Two sections of one length swapped.
    Reorder,
    /// A section removed.
    Delete,
    /// An 8-byte word replaced by NaN, ±∞, ±0, a huge, a tiny or a
    /// subnormal number.
    Special,
}

/// Every kind.
pub const OPS: [Op; 10] =
    [Op::BitFlips, Op::Bytes, Op::Truncate, Op::Extend, Op::Splice, Op::LengthLie, Op::Duplicate, Op::Reorder, Op::Delete, Op::Special];

/// Where an input's length field lies, if it has one.
#[derive(Debug, Clone, Copy)]
pub struct Shape {
    /// Byte range of a little-endian u32 length.
    pub length_at: Option<usize>,
    /// Inputs keep their size (a shared-memory image).
    pub fixed_size: bool,
}

const SPECIAL: [f64; 9] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e300, -1e300, 1e-300, 5e-324];

/// Apply one mutation of kind `op` to `v`; `other` is another valid input.
pub fn apply(r: &mut SplitMix64, op: Op, v: &mut Vec<u8>, other: &[u8], shape: Shape) {
    let len = v.len();
    let span = |r: &mut SplitMix64, max: usize| 1 + below(r, max.clamp(1, 256));
    match op {
        Op::BitFlips => {
            for _ in 0..1 + below(r, 8) {
                let at = below(r, len * 8);
                if let Some(b) = v.get_mut(at / 8) {
                    *b ^= 1 << (at % 8);
                }
            }
        }
        Op::Bytes => {
            for _ in 0..1 + below(r, 4) {
                let at = below(r, len);
                if let Some(b) = v.get_mut(at) {
                    *b = r.next_u64() as u8;
                }
            }
        }
        Op::Truncate => v.truncate(below(r, len)),
        Op::Extend => {
            for _ in 0..1 + below(r, 64) {
                v.push(r.next_u64() as u8);
            }
        }
        Op::Splice => {
            let n = span(r, len.min(other.len()));
            let (a, b) = (below(r, len.saturating_sub(n) + 1), below(r, other.len().saturating_sub(n) + 1));
            if let (Some(dst), Some(src)) = (v.get_mut(a..a + n), other.get(b..b + n)) {
                dst.copy_from_slice(src);
            }
        }
        Op::LengthLie => {
            if let Some(at) = shape.length_at {
                let true_len = u32::from_le_bytes(v.get(at..at + 4).and_then(|s| s.try_into().ok()).unwrap_or_default());
                let lie = match below(r, 4) {
                    0 => true_len.wrapping_add(1 + below(r, 16) as u32),
                    1 => true_len.wrapping_sub(1 + below(r, 16) as u32),
                    2 => [0, u32::MAX, u32::MAX - 13, 1 << 31][below(r, 4)],
                    _ => r.next_u64() as u32,
                };
                if let Some(dst) = v.get_mut(at..at + 4) {
                    dst.copy_from_slice(&lie.to_le_bytes());
                }
            }
        }
        Op::Duplicate => {
            let n = span(r, len);
            let a = below(r, len.saturating_sub(n) + 1);
            let section: Vec<u8> = v.get(a..a + n).unwrap_or_default().to_vec();
            let at = below(r, v.len() + 1);
            v.splice(at..at, section);
        }
        Op::Reorder => {
            let n = span(r, len / 2);
            if 2 * n <= len {
                let a = below(r, len - 2 * n + 1);
                let b = a + n + below(r, len - a - 2 * n + 1);
                let first: Vec<u8> = v[a..a + n].to_vec();
                v.copy_within(b..b + n, a);
                v[b..b + n].copy_from_slice(&first);
            }
        }
        Op::Delete => {
            let n = span(r, len);
            let a = below(r, len.saturating_sub(n) + 1);
            v.drain(a..(a + n).min(len));
        }
        Op::Special => {
            let at = below(r, len.saturating_sub(7));
            let x = SPECIAL[below(r, SPECIAL.len())];
            if let Some(dst) = v.get_mut(at..at + 8) {
                dst.copy_from_slice(&x.to_le_bytes());
            }
        }
    }
    if shape.fixed_size {
        v.resize(len, 0);
    }
}
