//! The binary encoding of VTK XML arrays: base64 text made of separately
//! padded blocks, and a header of UInt32 or UInt64 words (in the file's byte
//! order) in front of the payload, which is plain or split into zlib blocks.

use crate::io::scalar::Ty;
use base64::Engine;
use std::borrow::Cow;
use std::io::Read;

/// How the `<VTKFile>` element says every binary array is stored.
#[derive(Clone, Copy, Debug)]
pub(super) struct Layout {
    pub big_endian: bool,
    /// The header word: UInt32 (VTK's default) or UInt64.
    pub header: Ty,
    /// vtkZLibDataCompressor.
    pub zlib: bool,
}

/// Decode base64 text made of one or more padded blocks one after another.
/// VTK encodes the header and the data of an array separately, so padding can
/// stand in the middle (`…AA==eJx…`): each block ends with the first quantum
/// that holds `=`, and decodes on its own. Whitespace is ignored.
pub(super) fn decode_base64(text: &[u8]) -> Result<Vec<u8>, String> {
    let clean: Vec<u8> = text
        .iter()
        .copied()
        .filter(|c| !c.is_ascii_whitespace())
        .collect();
    let mut out = Vec::with_capacity(clean.len() / 4 * 3);
    let mut rest = &clean[..];
    while !rest.is_empty() {
        let end = rest
            .chunks(4)
            .position(|q| q.contains(&b'='))
            .map_or(rest.len(), |k| (4 * k + 4).min(rest.len()));
        base64::engine::general_purpose::STANDARD
            .decode_vec(&rest[..end], &mut out)
            .map_err(|e| format!("invalid base64 ({e}): truncated or damaged"))?;
        rest = &rest[end..];
    }
    Ok(out)
}

/// The header of a zlib-compressed array: `[#blocks, block size, size of the
/// last block (0: full), compressed size of each block]`.
struct ZlibHeader {
    block: usize,
    last: usize,
    compressed: Vec<usize>,
    /// Bytes taken by the header itself.
    len: usize,
}

impl ZlibHeader {
    /// Uncompressed size of block `b`.
    fn raw_size(&self, b: usize) -> usize {
        if b + 1 == self.compressed.len() && self.last != 0 {
            self.last
        } else {
            self.block
        }
    }
    /// Uncompressed size of the whole array, if it fits a usize.
    fn raw_len(&self) -> Option<usize> {
        let n = self.compressed.len();
        if n == 0 {
            return Some(0);
        }
        self.block
            .checked_mul(n - 1)?
            .checked_add(self.raw_size(n - 1))
    }
}

impl Layout {
    /// Header word `i` of `bytes`, None when the bytes end first.
    fn word(&self, bytes: &[u8], i: usize) -> Option<usize> {
        let hs = self.header.size();
        let w = bytes.get(i.checked_mul(hs)?..i.checked_add(1)?.checked_mul(hs)?)?;
        usize::try_from(self.header.decode_int(w, self.big_endian)[0]).ok()
    }

    /// The payload of one array from its header and data bytes. `want` is the
    /// byte count that the XML attributes imply (NumberOfPoints × components ×
    /// type size): it is checked against the header before anything is
    /// inflated or copied, so a count the file cannot hold costs nothing.
    pub fn unpack<'b>(
        &self,
        bytes: &'b [u8],
        want: Option<usize>,
    ) -> Result<Cow<'b, [u8]>, String> {
        if self.zlib {
            self.inflate(bytes, want).map(Cow::Owned)
        } else {
            self.plain(bytes, want).map(Cow::Borrowed)
        }
    }

    /// Uncompressed: one header word (the byte count), then the bytes.
    fn plain<'b>(&self, bytes: &'b [u8], want: Option<usize>) -> Result<&'b [u8], String> {
        let hs = self.header.size();
        let n = self
            .word(bytes, 0)
            .ok_or("binary block shorter than its header (truncated)")?;
        check_size(n, want)?;
        let body = &bytes[hs..];
        body.get(..n)
            .ok_or_else(|| format!("binary block holds {} of {n} bytes (truncated)", body.len()))
    }

    /// Read the zlib header, refusing a block count the bytes cannot hold
    /// before a list of that length is made.
    fn zlib_header(&self, bytes: &[u8]) -> Result<ZlibHeader, String> {
        let truncated = || "compressed header truncated".to_string();
        let nb = self.word(bytes, 0).ok_or_else(truncated)?;
        let len = nb
            .checked_add(3)
            .and_then(|k| k.checked_mul(self.header.size()))
            .filter(|&l| l <= bytes.len())
            .ok_or_else(truncated)?;
        let word = |i| self.word(bytes, i).ok_or_else(truncated);
        Ok(ZlibHeader {
            block: word(1)?,
            last: word(2)?,
            compressed: (0..nb).map(|b| word(3 + b)).collect::<Result<_, _>>()?,
            len,
        })
    }

    /// Compressed: the header, then each block inflated to the size the
    /// header gives it (a short or long block is an error, not a shift of
    /// every value after it).
    fn inflate(&self, bytes: &[u8], want: Option<usize>) -> Result<Vec<u8>, String> {
        let head = self.zlib_header(bytes)?;
        let total = head
            .raw_len()
            .ok_or("compressed header announces more bytes than memory can hold")?;
        check_size(total, want)?;
        let mut out = Vec::new();
        let mut off = head.len;
        for (b, &cs) in head.compressed.iter().enumerate() {
            let z = off
                .checked_add(cs)
                .and_then(|end| bytes.get(off..end))
                .ok_or_else(|| format!("zlib block {b} truncated"))?;
            let expect = head.raw_size(b);
            let got = flate2::read::ZlibDecoder::new(z)
                .take((expect as u64).saturating_add(1))
                .read_to_end(&mut out)
                .map_err(|e| format!("zlib block {b}: {e}"))?;
            if got != expect {
                return Err(format!(
                    "zlib block {b} inflates to {got} bytes, the header says {expect} (truncated or damaged)"
                ));
            }
            off += cs;
        }
        Ok(out)
    }
}

/// The header's byte count against the one the XML attributes imply.
fn check_size(n: usize, want: Option<usize>) -> Result<(), String> {
    match want {
        Some(w) if w != n => Err(format!(
            "the binary header announces {n} bytes where the element's counts need {w}"
        )),
        _ => Ok(()),
    }
}
