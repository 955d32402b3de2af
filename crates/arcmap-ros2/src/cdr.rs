//! A small reader for OMG CDR (XCDR1, plain), the encoding ROS 2 serialises
//! messages with.
//!
//! Only what the three messages arcmap reads need: the 4-byte encapsulation
//! header (`CDR_BE` = `00 00`, `CDR_LE` = `00 01`; the two option bytes are
//! ignored), primitives aligned to their size counted from the end of that
//! header, strings (a `u32` length that counts the trailing NUL) and
//! sequence lengths. Every read is bounds-checked, and a length is checked
//! against the bytes that remain before anything is allocated, so a
//! malformed or hostile message gives a [`CdrError`], never a panic or a
//! huge allocation.

/// Why a CDR message could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The message is shorter than the 4-byte encapsulation header.
    #[error("the message is {0} bytes long, shorter than the 4-byte CDR header")]
    NoHeader(usize),
    /// The encapsulation kind is not plain CDR (e.g. PL_CDR or XCDR2).
    #[error("unsupported CDR encapsulation {0:#06x} (arcmap reads CDR_BE and CDR_LE)")]
    UnsupportedEncapsulation(u16),
    /// A field runs past the end of the message.
    #[error("the message ends early: {field} needs {needed} bytes at offset {offset}, {available} remain")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Offset of the field from the start of the message, bytes.
        offset: usize,
        /// Bytes the field needs.
        needed: usize,
        /// Bytes left from `offset`.
        available: usize,
    },
    /// A string is not NUL-terminated UTF-8, or its length is zero.
    #[error("{field} is not a valid CDR string: {reason}")]
    BadString {
        /// The field being read.
        field: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
}

/// A cursor over one CDR-encoded message.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    /// Position in `data`; alignment counts from [`HEADER_LEN`].
    pos: usize,
    little_endian: bool,
}

/// Length of the encapsulation header; alignment is relative to its end.
pub const HEADER_LEN: usize = 4;

impl<'a> CdrReader<'a> {
    /// Starts reading `data`, checking its encapsulation header.
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        let header = data
            .get(..HEADER_LEN)
            .ok_or(CdrError::NoHeader(data.len()))?;
        let kind = u16::from_be_bytes([header[0], header[1]]);
        let little_endian = match kind {
            0x0000 => false,
            0x0001 => true,
            other => return Err(CdrError::UnsupportedEncapsulation(other)),
        };
        Ok(CdrReader {
            data,
            pos: HEADER_LEN,
            little_endian,
        })
    }

    /// Whether the message is little-endian (`CDR_LE`).
    pub fn is_little_endian(&self) -> bool {
        self.little_endian
    }

    /// Bytes not yet read (after any padding still to skip).
    pub fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    /// Skips padding to a multiple of `align` from the end of the header,
    /// then takes `n` bytes.
    fn take(&mut self, field: &'static str, align: usize, n: usize) -> Result<&'a [u8], CdrError> {
        let rel = self.pos - HEADER_LEN;
        let start = self.pos + (align - rel % align) % align;
        let available = self.data.len().saturating_sub(start);
        if n > available {
            return Err(CdrError::Truncated {
                field,
                offset: start,
                needed: n,
                available,
            });
        }
        self.pos = start + n;
        Ok(&self.data[start..start + n])
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let bytes = self.take(field, N, N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        if self.little_endian != cfg!(target_endian = "little") {
            out.reverse();
        }
        Ok(out)
    }

    /// Reads a `uint8`.
    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.array::<1>(field)?[0])
    }

    /// Reads a `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        Ok(u32::from_ne_bytes(self.array(field)?))
    }

    /// Reads an `int32`.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        Ok(i32::from_ne_bytes(self.array(field)?))
    }

    /// Reads a `float32`.
    pub fn f32(&mut self, field: &'static str) -> Result<f32, CdrError> {
        Ok(f32::from_ne_bytes(self.array(field)?))
    }

    /// Reads a `float64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        Ok(f64::from_ne_bytes(self.array(field)?))
    }

    /// Reads a `string`: a `u32` length that includes the terminating NUL,
    /// then the bytes. The length is checked before anything is copied.
    pub fn string(&mut self, field: &'static str) -> Result<String, CdrError> {
        let len = self.u32(field)? as usize;
        if len == 0 {
            // Some writers send 0 for the empty string; accept it as such.
            return Ok(String::new());
        }
        let bytes = self.take(field, 1, len)?;
        let (body, nul) = bytes.split_at(len - 1);
        if nul != [0] {
            return Err(CdrError::BadString {
                field,
                reason: "it does not end in NUL",
            });
        }
        std::str::from_utf8(body)
            .map(str::to_owned)
            .map_err(|_| CdrError::BadString {
                field,
                reason: "it is not UTF-8",
            })
    }

    /// Reads a sequence length and checks that `count` elements of at least
    /// `min_element_size` bytes each can fit in what remains, so that a
    /// caller may reserve `count` elements safely.
    pub fn sequence_len(
        &mut self,
        field: &'static str,
        min_element_size: usize,
    ) -> Result<usize, CdrError> {
        let count = self.u32(field)? as usize;
        let needed = count.saturating_mul(min_element_size.max(1));
        if needed > self.remaining() {
            return Err(CdrError::Truncated {
                field,
                offset: self.pos,
                needed,
                available: self.remaining(),
            });
        }
        Ok(count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_both_endiannesses_with_alignment_from_the_header() {
        // u8 7, then padding to 8 from the header's end, then f64 1.5.
        let mut le = vec![0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        le.extend_from_slice(&1.5f64.to_le_bytes());
        let mut r = CdrReader::new(&le).unwrap();
        assert!(r.is_little_endian());
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.5);
        assert_eq!(r.remaining(), 0);

        let mut be = vec![0, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        be.extend_from_slice(&1.5f64.to_be_bytes());
        let mut r = CdrReader::new(&be).unwrap();
        assert!(!r.is_little_endian());
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.5);
    }

    #[test]
    fn strings_count_their_nul_and_are_checked() {
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&4u32.to_le_bytes());
        m.extend_from_slice(b"odm\0");
        assert_eq!(CdrReader::new(&m).unwrap().string("s").unwrap(), "odm");

        let mut bad = vec![0, 1, 0, 0];
        bad.extend_from_slice(&3u32.to_le_bytes());
        bad.extend_from_slice(b"odm");
        assert!(matches!(
            CdrReader::new(&bad).unwrap().string("s"),
            Err(CdrError::BadString { .. })
        ));
    }

    #[test]
    fn absurd_lengths_are_refused_before_allocating() {
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&u32::MAX.to_le_bytes());
        m.extend_from_slice(b"abc\0");
        assert!(matches!(
            CdrReader::new(&m).unwrap().string("s"),
            Err(CdrError::Truncated { needed, .. }) if needed == u32::MAX as usize
        ));
        assert!(matches!(
            CdrReader::new(&m).unwrap().sequence_len("seq", 8),
            Err(CdrError::Truncated { .. })
        ));
    }

    #[test]
    fn short_and_foreign_inputs_are_errors() {
        assert_eq!(CdrReader::new(&[0, 1]).unwrap_err(), CdrError::NoHeader(2));
        assert_eq!(
            CdrReader::new(&[0, 3, 0, 0]).unwrap_err(),
            CdrError::UnsupportedEncapsulation(3)
        );
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 2]).unwrap();
        assert!(matches!(r.u32("x"), Err(CdrError::Truncated { .. })));
        // Every prefix of a valid message fails cleanly.
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&2u32.to_le_bytes());
        m.extend_from_slice(b"a\0");
        m.extend_from_slice(&[0; 2]);
        m.extend_from_slice(&2.0f64.to_le_bytes());
        for n in 0..m.len() {
            let read = |d: &[u8]| -> Result<(String, f64), CdrError> {
                let mut r = CdrReader::new(d)?;
                Ok((r.string("s")?, r.f64("x")?))
            };
            assert!(read(&m[..n]).is_err(), "prefix {n}");
            assert_eq!(read(&m).unwrap(), ("a".to_string(), 2.0));
        }
    }
}
