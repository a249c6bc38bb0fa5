//! CDR (XCDR1) serialisation as used by ROS 2: a writer (little-endian, encapsulation header
//! `00 01 00 00`), a bounded reader that also accepts big-endian (`00 00 00 00`) input, the
//! [`Encode`] / [`Decode`] traits message structs implement, and [`DecodeError`].
//!
//! Primitives are aligned to their size (8 for 64-bit values) counted from the first byte after
//! the 4-byte encapsulation header. Strings are a `uint32` length that includes the trailing NUL,
//! then the bytes and the NUL. Sequences are a `uint32` count then the elements (an empty
//! sequence adds no padding after its count); fixed-size arrays have no count.

use std::fmt;

/// Encapsulation header of little-endian plain CDR (the ROS 2 default), which the writer emits.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of big-endian plain CDR, accepted by the reader.
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why a CDR payload could not be decoded, where, and what was read instead: the
/// `DecodeErrorDetails`, boxed so that a `Result` of a decoded value stays the size of the
/// value (every field read returns one).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecodeError(Box<DecodeErrorDetails>);

impl std::ops::Deref for DecodeError {
    type Target = DecodeErrorDetails;
    fn deref(&self) -> &DecodeErrorDetails {
        &self.0
    }
}

/// What a [`DecodeError`] says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecodeErrorDetails {
    /// Dotted path of the value being read, e.g. `LaserScan.ranges`.
    pub path: String,
    /// Byte offset in the whole payload (encapsulation header included) where it went wrong.
    pub offset: usize,
    /// What went wrong.
    pub kind: DecodeErrorKind,
}

/// The kinds of [`DecodeError`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeErrorKind {
    /// Fewer bytes left than the value needs. `what` describes the value, e.g.
    /// `1000000000 float32 elements`.
    Truncated {
        what: String,
        needed: u64,
        left: usize,
    },
    /// The 4-byte encapsulation header is not plain CDR (LE or BE).
    Encapsulation { found: Vec<u8> },
    /// A string with a length of 0 (the length must count the trailing NUL).
    ZeroLengthString,
    /// A string whose last byte is not NUL.
    MissingNul { found: u8 },
    /// A string that is not UTF-8.
    InvalidUtf8 { error: String },
    /// A `bool` byte other than 0 or 1.
    InvalidBool { found: u8 },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (path, at) = (&self.path, self.offset);
        match &self.kind {
            DecodeErrorKind::Truncated { what, needed, left } => {
                write!(f, "{path}: {what} need {needed} bytes at offset {at}, only {left} left")
            }
            DecodeErrorKind::Encapsulation { found } => write!(
                f,
                "{path}: expected CDR encapsulation header 00 01 00 00 (or 00 00 00 00) at offset {at}, found {}",
                hex(found)
            ),
            DecodeErrorKind::ZeroLengthString => write!(
                f,
                "{path}: string length 0 at offset {at}, expected at least 1 (the trailing NUL)"
            ),
            DecodeErrorKind::MissingNul { found } => {
                write!(f, "{path}: expected NUL at end of string at offset {at}, found 0x{found:02x}")
            }
            DecodeErrorKind::InvalidUtf8 { error } => {
                write!(f, "{path}: string at offset {at} is not valid UTF-8: {error}")
            }
            DecodeErrorKind::InvalidBool { found } => {
                write!(f, "{path}: expected bool 0 or 1 at offset {at}, found {found}")
            }
        }
    }
}

impl std::error::Error for DecodeError {}

fn hex(bytes: &[u8]) -> String {
    if bytes.is_empty() {
        return "nothing".into();
    }
    bytes
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A value that can be written as CDR.
pub trait Encode {
    fn encode_cdr(&self, w: &mut CdrWriter);

    /// The elements of a sequence, after its count: one at a time unless the type knows
    /// better (a type of fixed size writes them all at once, [`CdrWriter::fixed_seq`]).
    fn encode_seq(items: &[Self], w: &mut CdrWriter)
    where
        Self: Sized,
    {
        items.iter().for_each(|x| x.encode_cdr(w));
    }
}

/// A value that can be read from CDR.
pub trait Decode: Sized {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError>;
}

/// Little-endian CDR writer; starts with the encapsulation header.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
    /// Where the payload (its encapsulation header) starts in `buf`.
    base: usize,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    pub fn new() -> Self {
        // room for posefix's own messages (a few hundred bytes), so that writing one does not
        // grow the buffer step by step
        Self::append_to(Vec::with_capacity(512))
    }

    /// A payload written at the end of `buf`, after what it already holds (a chunk being
    /// built): no buffer of its own. [`CdrWriter::finish`] gives `buf` back.
    pub fn append_to(mut buf: Vec<u8>) -> Self {
        let base = buf.len();
        buf.extend_from_slice(&CDR_LE_HEADER);
        Self { buf, base }
    }

    /// The payload written so far, header included (after what the buffer held before, for
    /// [`CdrWriter::append_to`]).
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }

    fn align(&mut self, n: usize) {
        // relative to the end of the encapsulation header; n is 1, 2, 4 or 8
        let pad = (n - (self.buf.len() - self.base - 4) % n) % n;
        if pad != 0 {
            self.buf.extend_from_slice(&[0; 8][..pad]);
        }
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn bool(&mut self, v: bool) {
        self.buf.push(v as u8);
    }
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// Panics if the string (plus NUL) is longer than `u32::MAX` bytes, which CDR cannot express.
    pub fn string(&mut self, v: &str) {
        self.u32(len_u32(v.len() + 1));
        self.buf.extend_from_slice(v.as_bytes());
        self.buf.push(0);
    }

    /// Sequence count. Panics above `u32::MAX` elements.
    pub fn count(&mut self, n: usize) {
        self.u32(len_u32(n));
    }

    pub fn seq_f32(&mut self, v: &[f32]) {
        self.count(v.len());
        self.fixed_seq::<4, _>(v, 4, |x, out| *out = x.to_le_bytes());
    }
    pub fn seq_f64(&mut self, v: &[f64]) {
        self.count(v.len());
        self.array_f64(v);
    }
    pub fn seq_i32(&mut self, v: &[i32]) {
        self.count(v.len());
        // after the count, aligned to 4: the elements stay aligned
        self.fixed_seq::<4, _>(v, 4, |x, out| *out = x.to_le_bytes());
    }
    pub fn seq_string(&mut self, v: &[String]) {
        self.count(v.len());
        v.iter().for_each(|s| self.string(s));
    }
    pub fn seq<T: Encode>(&mut self, v: &[T]) {
        self.count(v.len());
        T::encode_seq(v, self);
    }

    /// Elements of `N` bytes each, aligned once to `align` (`N` a multiple of it, so that the
    /// elements after the first stay aligned), each written by `write` into its bytes: the
    /// buffer grown once, no check of its capacity per field (a marker's points and colours,
    /// an alignment's landmarks).
    pub fn fixed_seq<const N: usize, T>(
        &mut self,
        v: &[T],
        align: usize,
        write: impl Fn(&T, &mut [u8; N]),
    ) {
        debug_assert_eq!(N % align, 0);
        if v.is_empty() {
            return;
        }
        self.align(align);
        let start = self.buf.len();
        self.buf.resize(start + N * v.len(), 0);
        for (x, out) in v.iter().zip(self.buf[start..].chunks_exact_mut(N)) {
            write(x, out.try_into().expect("N bytes"));
        }
    }
    /// Fixed-size array: no count. Aligned once: the elements after the first stay aligned.
    pub fn array_f64(&mut self, v: &[f64]) {
        if v.is_empty() {
            return;
        }
        self.align(8);
        self.buf.reserve(8 * v.len());
        v.iter()
            .for_each(|x| self.buf.extend_from_slice(&x.to_le_bytes()));
    }
    pub fn value<T: Encode>(&mut self, v: &T) {
        v.encode_cdr(self);
    }
}

fn len_u32(n: usize) -> u32 {
    u32::try_from(n).expect("CDR lengths are limited to u32::MAX")
}

/// Bounded CDR reader over one payload. Never panics and never allocates more than the
/// remaining input could hold.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
    big_endian: bool,
    /// The error path: the names of the values being read, innermost last. Inline, so that a
    /// reader costs no allocation; deeper nesting than it holds is counted, not named.
    path: [&'static str; PATH_DEPTH],
    depth: usize,
}

/// Nesting depth the error path names (posefix's messages nest 5 deep at most).
const PATH_DEPTH: usize = 12;

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header. `root` names the message in error paths.
    pub fn new(buf: &'a [u8], root: &'static str) -> Result<Self, DecodeError> {
        let mut path = [""; PATH_DEPTH];
        path[0] = root;
        let mut r = Self {
            buf,
            pos: 0,
            big_endian: false,
            path,
            depth: 1,
        };
        let header = buf.get(..4).unwrap_or(buf);
        r.big_endian = match header {
            h if h == CDR_LE_HEADER => false,
            h if h == CDR_BE_HEADER => true,
            _ => {
                return Err(r.error(DecodeErrorKind::Encapsulation {
                    found: header.to_vec(),
                }))
            }
        };
        r.pos = 4;
        Ok(r)
    }

    /// Byte offset of the next read in the whole payload.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn error(&self, kind: DecodeErrorKind) -> DecodeError {
        let mut path = self.path[..self.depth.min(PATH_DEPTH)].join(".");
        if self.depth > PATH_DEPTH {
            path += &format!(".(+{} levels)", self.depth - PATH_DEPTH);
        }
        DecodeError(Box::new(DecodeErrorDetails {
            path,
            offset: self.pos,
            kind,
        }))
    }

    fn truncated(&self, what: String, needed: u64) -> DecodeError {
        self.error(DecodeErrorKind::Truncated {
            what,
            needed,
            left: self.remaining(),
        })
    }

    /// Reads `f` with `name` appended to the error path.
    pub fn field<T>(
        &mut self,
        name: &'static str,
        f: impl FnOnce(&mut Self) -> Result<T, DecodeError>,
    ) -> Result<T, DecodeError> {
        if let Some(slot) = self.path.get_mut(self.depth) {
            *slot = name;
        }
        self.depth += 1;
        let v = f(self)?;
        self.depth -= 1;
        Ok(v)
    }

    /// Reads a nested value as field `name`.
    pub fn value<T: Decode>(&mut self, name: &'static str) -> Result<T, DecodeError> {
        self.field(name, T::decode_cdr)
    }

    fn align(&mut self, n: usize, what: &str) -> Result<(), DecodeError> {
        let pad = (n - (self.pos - 4) % n) % n;
        if pad > self.remaining() {
            return Err(self.truncated(format!("padding before {what}"), pad as u64));
        }
        self.pos += pad;
        Ok(())
    }

    fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N], DecodeError> {
        self.align(N, what)?;
        let bytes = self.bytes(N, || what.to_string())?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        if self.big_endian {
            out.reverse();
        }
        Ok(out)
    }

    fn bytes(&mut self, n: usize, what: impl FnOnce() -> String) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(self.truncated(what(), n as u64));
        }
        let out = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take::<1>("uint8")?[0])
    }
    pub fn bool(&mut self) -> Result<bool, DecodeError> {
        match self.take::<1>("bool")?[0] {
            0 => Ok(false),
            1 => Ok(true),
            found => {
                self.pos -= 1;
                Err(self.error(DecodeErrorKind::InvalidBool { found }))
            }
        }
    }
    pub fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.take("int32")?))
    }
    pub fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.take("uint32")?))
    }
    pub fn f32(&mut self) -> Result<f32, DecodeError> {
        Ok(f32::from_le_bytes(self.take("float32")?))
    }
    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.take("float64")?))
    }

    pub fn string(&mut self) -> Result<String, DecodeError> {
        self.str().map(str::to_owned)
    }

    /// A string, borrowed from the payload (no allocation).
    pub fn str(&mut self) -> Result<&'a str, DecodeError> {
        let len = self.field("length", |r| r.u32())? as usize;
        if len == 0 {
            self.pos -= 4;
            return Err(self.error(DecodeErrorKind::ZeroLengthString));
        }
        let start = self.pos;
        let bytes = self.bytes(len, || "string".to_string())?;
        let (text, nul) = bytes.split_at(len - 1);
        if nul[0] != 0 {
            self.pos = start + len - 1;
            return Err(self.error(DecodeErrorKind::MissingNul { found: nul[0] }));
        }
        match std::str::from_utf8(text) {
            Ok(s) => Ok(s),
            Err(e) => {
                self.pos = start;
                Err(self.error(DecodeErrorKind::InvalidUtf8 {
                    error: e.to_string(),
                }))
            }
        }
    }

    /// Reads a sequence count and checks that `count` elements of at least `min_size` bytes
    /// each (after alignment to `align`) fit in what is left.
    fn count(&mut self, elem: &str, min_size: usize, align: usize) -> Result<usize, DecodeError> {
        let count = self.field("count", |r| r.u32())? as usize;
        if count > 0 {
            let needed = count as u64 * min_size as u64;
            let pad = (align - (self.pos - 4) % align) % align;
            if needed + pad as u64 > self.remaining() as u64 {
                return Err(self.truncated(format!("{count} {elem} elements"), needed));
            }
        }
        Ok(count)
    }

    /// `n` primitives of `N` bytes in one go: aligned once (elements stay aligned), bounds
    /// checked once, then converted in bulk. The hot path of scan decoding.
    fn prim_run<const N: usize, T>(
        &mut self,
        n: usize,
        what: &str,
        // generic, not a fn pointer: the conversion inlines into the loop
        from: impl Fn([u8; N]) -> T,
    ) -> Result<Vec<T>, DecodeError> {
        if n == 0 {
            return Ok(Vec::new());
        }
        self.align(N, what)?;
        let big_endian = self.big_endian;
        let bytes = self.bytes(n * N, || format!("{n} {what} elements"))?;
        let chunks = bytes.chunks_exact(N);
        let fixed = |c: &[u8]| -> [u8; N] { c.try_into().expect("chunks of N") };
        // the byte order decided once, so the common little-endian loop is a plain copy
        Ok(if big_endian {
            chunks
                .map(|c| {
                    let mut b = fixed(c);
                    b.reverse();
                    from(b)
                })
                .collect()
        } else {
            chunks.map(|c| from(fixed(c))).collect()
        })
    }

    pub fn seq_f32(&mut self) -> Result<Vec<f32>, DecodeError> {
        let n = self.count("float32", 4, 4)?;
        self.prim_run(n, "float32", f32::from_le_bytes)
    }
    /// Checks a sequence of float32 and steps over it, without reading it.
    pub fn skip_seq_f32(&mut self) -> Result<(), DecodeError> {
        let n = self.count("float32", 4, 4)?;
        if n > 0 {
            self.align(4, "float32")?;
            self.bytes(4 * n, || format!("{n} float32 elements"))?;
        }
        Ok(())
    }
    pub fn seq_f64(&mut self) -> Result<Vec<f64>, DecodeError> {
        let n = self.count("float64", 8, 8)?;
        self.prim_run(n, "float64", f64::from_le_bytes)
    }
    pub fn seq_i32(&mut self) -> Result<Vec<i32>, DecodeError> {
        let n = self.count("int32", 4, 4)?;
        self.prim_run(n, "int32", i32::from_le_bytes)
    }
    /// Each string takes at least 5 bytes (length and NUL).
    pub fn seq_string(&mut self) -> Result<Vec<String>, DecodeError> {
        let n = self.count("string", 5, 4)?;
        (0..n).map(|_| self.string()).collect()
    }
    /// `min_size`: a lower bound on the encoded size of one element, used to reject counts the
    /// input cannot hold before allocating.
    pub fn seq<T: Decode>(&mut self, elem: &str, min_size: usize) -> Result<Vec<T>, DecodeError> {
        let n = self.count(elem, min_size.max(1), 1)?;
        (0..n).map(|_| T::decode_cdr(self)).collect()
    }
    /// Fixed-size array of `N` float64 (no count).
    pub fn array_f64<const N: usize>(&mut self) -> Result<[f64; N], DecodeError> {
        let mut out = [0.0; N];
        if N == 0 {
            return Ok(out);
        }
        self.align(8, "float64")?;
        let big_endian = self.big_endian;
        let bytes = self.bytes(8 * N, || format!("{N} float64 elements"))?;
        for (v, c) in out.iter_mut().zip(bytes.chunks_exact(8)) {
            let mut b: [u8; 8] = c.try_into().expect("chunks of 8");
            if big_endian {
                b.reverse();
            }
            *v = f64::from_le_bytes(b);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float64_after_uint8_is_padded_to_8() {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.5);
        w.u8(8);
        w.f32(2.0);
        let bytes = w.finish();
        let mut expected = vec![0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        expected.extend_from_slice(&1.5f64.to_le_bytes());
        expected.extend_from_slice(&[8, 0, 0, 0]);
        expected.extend_from_slice(&2.0f32.to_le_bytes());
        assert_eq!(bytes, expected);
        let mut r = CdrReader::new(&bytes, "T").unwrap();
        assert_eq!(r.u8().unwrap(), 7);
        assert_eq!(r.f64().unwrap(), 1.5);
        assert_eq!(r.u8().unwrap(), 8);
        assert_eq!(r.f32().unwrap(), 2.0);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn empty_sequence_adds_no_padding() {
        let mut w = CdrWriter::new();
        w.seq_f64(&[]);
        w.u32(9);
        assert_eq!(w.finish(), [0, 1, 0, 0, 0, 0, 0, 0, 9, 0, 0, 0]);
        let mut w = CdrWriter::new();
        w.seq_f64(&[1.0]);
        assert_eq!(w.finish().len(), 4 + 4 + 4 + 8);
    }

    #[test]
    fn big_endian_input() {
        let bytes = [
            0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 2, b'a', 0, 0, 0, 0, 0, 0, 0, 0x3f, 0xf8, 0, 0, 0, 0,
            0, 0,
        ];
        // u32 at 4, string at 8..14, padding to 20 (8-aligned counting from 4), float64 at 20.
        let mut r = CdrReader::new(&bytes, "T").unwrap();
        assert_eq!(r.u32().unwrap(), 5);
        assert_eq!(r.string().unwrap(), "a");
        assert_eq!(r.f64().unwrap(), 1.5);
    }

    #[test]
    fn bad_headers_and_strings() {
        let e = CdrReader::new(&[0, 1], "T").unwrap_err();
        assert!(e.to_string().contains("found 00 01"), "{e}");
        let e = CdrReader::new(&[0, 0x0b, 0, 0], "T").unwrap_err();
        assert!(matches!(e.kind, DecodeErrorKind::Encapsulation { .. }));

        let read = |bytes: &[u8]| {
            CdrReader::new(bytes, "T")
                .unwrap()
                .field("s", |r| r.string())
        };
        let e = read(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b']).unwrap_err();
        assert_eq!(e.kind, DecodeErrorKind::MissingNul { found: b'b' });
        assert_eq!(e.offset, 9);
        let e = read(&[0, 1, 0, 0, 0, 0, 0, 0]).unwrap_err();
        assert_eq!(e.kind, DecodeErrorKind::ZeroLengthString);
        let e = read(&[0, 1, 0, 0, 3, 0, 0, 0, 0xff, 0xfe, 0]).unwrap_err();
        assert!(matches!(e.kind, DecodeErrorKind::InvalidUtf8 { .. }), "{e}");
        assert_eq!(e.path, "T.s");
        let e = read(&[0, 1, 0, 0, 100, 0, 0, 0, b'a', 0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "T.s: string need 100 bytes at offset 8, only 2 left"
        );

        let e = CdrReader::new(&[0, 1, 0, 0, 2], "T")
            .unwrap()
            .bool()
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "T: expected bool 0 or 1 at offset 4, found 2"
        );
    }

    #[test]
    fn huge_counts_are_rejected_before_allocating() {
        let mut bytes = CDR_LE_HEADER.to_vec();
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        let mut r = CdrReader::new(&bytes, "T").unwrap();
        assert!(r.seq_f64().is_err());
        let mut r = CdrReader::new(&bytes, "T").unwrap();
        assert!(r.seq_string().is_err());
        let mut r = CdrReader::new(&bytes, "T").unwrap();
        assert!(r.seq::<Unit>("unit", 0).is_err());
    }

    #[derive(Debug)]
    struct Unit;
    impl Decode for Unit {
        fn decode_cdr(_: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
            Ok(Unit)
        }
    }
}
