//! CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), the integrity
//! check of the uplinked frames and the identity of a plan.

/// A running CRC-32 (init 0xFFFFFFFF, final XOR 0xFFFFFFFF), fed a byte
/// at a time, so that a value can be checked as it is serialised without
/// a buffer for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crc32(u32);

impl Default for Crc32 {
    fn default() -> Self {
        Crc32::new()
    }
}

impl Crc32 {
    /// Nothing fed yet.
    pub const fn new() -> Crc32 {
        Crc32(0xFFFF_FFFF)
    }

    /// Feed `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u32::from(b);
            for _ in 0..8 {
                let mask = (self.0 & 1).wrapping_neg();
                self.0 = (self.0 >> 1) ^ (0xEDB8_8320 & mask);
            }
        }
    }

    /// The CRC of everything fed.
    pub const fn value(&self) -> u32 {
        !self.0
    }
}

/// CRC-32 of `bytes`: the check value of `"123456789"` is `0xCBF43926`.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(bytes);
    c.value()
}

impl postcard::ser_flavors::Flavor for Crc32 {
    type Output = u32;
    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        self.update(&[data]);
        Ok(())
    }
    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.update(data);
        Ok(())
    }
    fn finalize(self) -> postcard::Result<u32> {
        Ok(self.value())
    }
}

/// CRC-32 of the postcard encoding of `value`, computed as it is
/// serialised (no buffer); `None` if it does not serialise.
pub fn crc32_of<T: serde::Serialize>(value: &T) -> Option<u32> {
    postcard::serialize_with_flavor(value, Crc32::new()).ok()
}

#[cfg(test)]
mod tests {
    #[test]
    fn check_value() {
        // The catalogue check value of CRC-32/ISO-HDLC.
        assert_eq!(super::crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(super::crc32(b""), 0);
        let mut c = super::Crc32::new();
        c.update(b"1234");
        c.update(b"56789");
        assert_eq!(c.value(), 0xCBF4_3926);
    }

    #[test]
    fn streamed_equals_buffered() {
        let v: ([f64; 3], u16, bool) = ([1.5, -2.0, 1e-300], 513, true);
        let mut buf = [0u8; 64];
        let bytes = postcard::to_slice(&v, &mut buf).ok();
        assert_eq!(super::crc32_of(&v), bytes.map(|b| super::crc32(b)));
    }
}
