//! The checkpoint file format: a little-endian binary stream with a magic, a format version,
//! the fingerprint of the scene it belongs to, and a trailing FNV-1a checksum.
//!
//! Floating-point values are stored as their exact bit patterns, so a run resumed from a
//! checkpoint continues bit for bit. What goes into a checkpoint is decided by
//! [`crate::engine::Simulation::write_checkpoint`]; this module only encodes and decodes, and
//! every decoding failure (truncated, corrupt, foreign file) is an error, never a panic or an
//! unbounded allocation.

use std::path::{Path, PathBuf};

use crate::error::RuntimeError;
use crate::math::{Quat, Vec3};

/// First bytes of every checkpoint.
pub const MAGIC: &[u8; 8] = b"DEMCKPT\0";

/// Format version written; a reader also takes versions 3 (without the scene's description,
/// and with a fingerprint that covers the run's end time) and 2 (whose contact records have
/// no overlap volume and contact area either), and refuses any other.
pub const VERSION: u32 = 4;

/// FNV-1a, 64 bit: the checksum and the scene fingerprint (not cryptographic; it detects
/// truncation, corruption and a checkpoint of another scene).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Encodes values into a byte buffer.
#[derive(Debug, Default)]
pub struct Writer {
    /// The bytes so far.
    pub buf: Vec<u8>,
}

impl Writer {
    /// A writer that has written the magic and version.
    pub fn new() -> Writer {
        let mut w = Writer { buf: Vec::new() };
        w.buf.extend_from_slice(MAGIC);
        w.u32(VERSION);
        w
    }

    /// A `u8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `bool` as one byte.
    pub fn bool(&mut self, v: bool) {
        self.u8(v as u8);
    }

    /// A `u32`.
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// An `f64` (its bits).
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    /// A vector.
    pub fn vec3(&mut self, v: Vec3) {
        self.f64(v.x);
        self.f64(v.y);
        self.f64(v.z);
    }

    /// A quaternion.
    pub fn quat(&mut self, q: Quat) {
        self.f64(q.w);
        self.f64(q.x);
        self.f64(q.y);
        self.f64(q.z);
    }

    /// A length-prefixed string.
    pub fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.buf.extend_from_slice(s.as_bytes());
    }

    /// A length-prefixed sequence, each element written by `f`.
    pub fn seq<T>(&mut self, items: &[T], mut f: impl FnMut(&mut Writer, &T)) {
        self.u64(items.len() as u64);
        for it in items {
            f(self, it);
        }
    }

    /// The finished bytes, with the checksum appended.
    pub fn finish(mut self) -> Vec<u8> {
        let h = fnv1a(&self.buf);
        self.u64(h);
        self.buf
    }
}

/// Decodes values from a checkpoint's bytes.
#[derive(Debug)]
pub struct Reader<'a> {
    b: &'a [u8],
    at: usize,
    path: PathBuf,
    version: u32,
}

impl<'a> Reader<'a> {
    /// The file's format version.
    pub fn version(&self) -> u32 {
        self.version
    }

    /// A reader over `bytes` (the whole file): checks the magic, version and checksum.
    pub fn new(bytes: &'a [u8], path: &Path) -> Result<Reader<'a>, RuntimeError> {
        let err = |m: &str| RuntimeError::Checkpoint {
            path: path.to_path_buf(),
            message: m.to_string(),
        };
        if bytes.len() < MAGIC.len() + 4 + 8 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(err("not a dem checkpoint (bad magic)"));
        }
        let body = &bytes[..bytes.len() - 8];
        let mut sum = [0u8; 8];
        sum.copy_from_slice(&bytes[bytes.len() - 8..]);
        if fnv1a(body) != u64::from_le_bytes(sum) {
            return Err(err("checksum mismatch: the file is truncated or corrupt"));
        }
        let mut r = Reader {
            b: body,
            at: MAGIC.len(),
            path: path.to_path_buf(),
            version: VERSION,
        };
        let v = r.u32()?;
        r.version = v;
        if !(2..=VERSION).contains(&v) {
            return Err(err(&format!(
                "format version {v}; this build reads version {VERSION}"
            )));
        }
        Ok(r)
    }

    /// An error about this file.
    pub fn error(&self, message: impl Into<String>) -> RuntimeError {
        RuntimeError::Checkpoint {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], RuntimeError> {
        if self.b.len() - self.at < n {
            return Err(self.error("the file ends early"));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    /// A `u8`.
    pub fn u8(&mut self) -> Result<u8, RuntimeError> {
        Ok(self.take(1)?[0])
    }

    /// A `bool`.
    pub fn bool(&mut self) -> Result<bool, RuntimeError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(self.error(format!("bad boolean byte {v}"))),
        }
    }

    /// A `u32`.
    pub fn u32(&mut self) -> Result<u32, RuntimeError> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }

    /// A `u64`.
    pub fn u64(&mut self) -> Result<u64, RuntimeError> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }

    /// An `f64`.
    pub fn f64(&mut self) -> Result<f64, RuntimeError> {
        Ok(f64::from_bits(self.u64()?))
    }

    /// A vector.
    pub fn vec3(&mut self) -> Result<Vec3, RuntimeError> {
        Ok(Vec3::new(self.f64()?, self.f64()?, self.f64()?))
    }

    /// A quaternion.
    pub fn quat(&mut self) -> Result<Quat, RuntimeError> {
        Ok(Quat::new(
            self.f64()?,
            self.f64()?,
            self.f64()?,
            self.f64()?,
        ))
    }

    /// A length-prefixed string.
    pub fn str(&mut self) -> Result<String, RuntimeError> {
        let n = self.len(1)?;
        let s = self.take(n)?;
        String::from_utf8(s.to_vec()).map_err(|_| self.error("a string is not UTF-8"))
    }

    /// A sequence length whose elements take at least `min_bytes` each: refused if the rest
    /// of the file cannot hold that many (no allocation from a corrupt count).
    pub fn len(&mut self, min_bytes: usize) -> Result<usize, RuntimeError> {
        let n = self.u64()?;
        let room = (self.b.len() - self.at) as u64 / min_bytes.max(1) as u64;
        if n > room {
            return Err(self.error(format!("a count of {n} does not fit in the file")));
        }
        Ok(n as usize)
    }

    /// A length-prefixed sequence of elements of at least `min_bytes` each, read by `f`.
    pub fn seq<T>(
        &mut self,
        min_bytes: usize,
        mut f: impl FnMut(&mut Reader<'a>) -> Result<T, RuntimeError>,
    ) -> Result<Vec<T>, RuntimeError> {
        let n = self.len(min_bytes)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(f(self)?);
        }
        Ok(v)
    }

    /// Fails unless every byte was read.
    pub fn end(&self) -> Result<(), RuntimeError> {
        if self.at == self.b.len() {
            Ok(())
        } else {
            Err(self.error(format!(
                "{} bytes left over after the last field",
                self.b.len() - self.at
            )))
        }
    }
}

/// The leaves in which two scene descriptions (the JSON of [`crate::engine`]'s fingerprint)
/// differ, as lines `path: OLD in the checkpoint, NEW now`, at most `limit` of them, and the
/// number of differences in all. A path names list entries by their `name` where they have
/// one (`groups[grains].count`) and leaves out the variant of an enum both sides share.
pub fn differences(
    old: &serde_json::Value,
    new: &serde_json::Value,
    limit: usize,
) -> (Vec<String>, usize) {
    let mut found = Vec::new();
    let mut count = 0;
    diff_into(old, new, &mut String::new(), limit, &mut found, &mut count);
    (found, count)
}

fn diff_into(
    a: &serde_json::Value,
    b: &serde_json::Value,
    path: &mut String,
    limit: usize,
    found: &mut Vec<String>,
    count: &mut usize,
) {
    use serde_json::Value;
    let note = |found: &mut Vec<String>, count: &mut usize, path: &str, what: String| {
        *count += 1;
        if found.len() < limit {
            let at = if path.is_empty() { "the scene" } else { path };
            found.push(format!("{at}: {what}"));
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            // An enum's variant: `{"Lattice": {...}}` on both sides.
            if let (Some(vx), Some(vy)) = (variant(a), variant(b)) {
                if vx != vy {
                    note(
                        found,
                        count,
                        path,
                        format!("{vx} in the checkpoint, {vy} now"),
                    );
                } else if let (Some(ix), Some(iy)) = (x.get(vx), y.get(vy)) {
                    diff_into(ix, iy, path, limit, found, count);
                }
                return;
            }
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => diff_into(u, v, path, limit, found, count),
                    (u, v) => note(
                        found,
                        count,
                        path,
                        format!(
                            "{} in the checkpoint, {} now",
                            u.map_or("absent".into(), show),
                            v.map_or("absent".into(), show)
                        ),
                    ),
                }
                path.truncate(len);
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() != y.len() => note(
            found,
            count,
            path,
            format!("{} entries in the checkpoint, {} now", x.len(), y.len()),
        ),
        (Value::Array(x), Value::Array(y)) => {
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                let len = path.len();
                match (u.get("name"), v.get("name")) {
                    (Some(Value::String(n)), Some(Value::String(m))) if n == m => {
                        path.push_str(&format!("[{n}]"))
                    }
                    _ => path.push_str(&format!("[{i}]")),
                }
                diff_into(u, v, path, limit, found, count);
                path.truncate(len);
            }
        }
        _ if a == b => {}
        _ => note(
            found,
            count,
            path,
            format!("{} in the checkpoint, {} now", show(a), show(b)),
        ),
    }
}

/// The variant of a serialised enum: an object of one key that starts with a capital.
fn variant(v: &serde_json::Value) -> Option<&str> {
    let o = v.as_object()?;
    let (k, _) = o.iter().next()?;
    (o.len() == 1 && k.starts_with(|c: char| c.is_ascii_uppercase())).then_some(k.as_str())
}

/// A value of a difference: numbers and strings as they are, a variant by its name, anything
/// longer cut short.
fn show(v: &serde_json::Value) -> String {
    if let Some(k) = variant(v) {
        return k.to_string();
    }
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(57).collect::<String>())
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differences_name_the_fields_by_path() {
        let old = serde_json::json!({
            "gravity": [0.0, 0.0, -9.81],
            "groups": [{"name": "grains", "placement": {"Lattice": {"count": 400}}}],
            "walls": [],
            "shape": {"Sphere": {"radius": 0.001}},
        });
        let new = serde_json::json!({
            "gravity": [0.0, 0.0, -9.0],
            "groups": [{"name": "grains", "placement": {"Lattice": {"count": 500}}}],
            "walls": [{"name": "gate"}],
            "shape": {"Ellipsoid": {"semi_axes": [1, 1, 2]}},
        });
        let (lines, n) = differences(&old, &new, 10);
        assert_eq!(n, 4);
        assert_eq!(
            lines,
            [
                "gravity[2]: -9.81 in the checkpoint, -9.0 now",
                "groups[grains].placement.count: 400 in the checkpoint, 500 now",
                "shape: Sphere in the checkpoint, Ellipsoid now",
                "walls: 0 entries in the checkpoint, 1 now",
            ]
        );
        let (lines, n) = differences(&old, &new, 1);
        assert_eq!((lines.len(), n), (1, 4));
        assert_eq!(differences(&old, &old, 10), (vec![], 0));
    }

    #[test]
    fn round_trip_and_corruption() {
        let mut w = Writer::new();
        w.f64(-0.0);
        w.f64(f64::from_bits(0x7ff8_0000_0000_1234));
        w.str("héllo");
        w.seq(&[1u64, 2, 3], |w, v| w.u64(*v));
        let bytes = w.finish();
        let p = Path::new("x.ckpt");
        let mut r = Reader::new(&bytes, p).unwrap();
        assert_eq!(r.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(r.f64().unwrap().to_bits(), 0x7ff8_0000_0000_1234);
        assert_eq!(r.str().unwrap(), "héllo");
        assert_eq!(r.seq(8, |r| r.u64()).unwrap(), vec![1, 2, 3]);
        r.end().unwrap();
        // Any flipped bit or cut is detected by the checksum.
        let mut bad = bytes.clone();
        bad[20] ^= 1;
        assert!(Reader::new(&bad, p).is_err());
        assert!(Reader::new(&bytes[..bytes.len() - 1], p).is_err());
        assert!(Reader::new(b"nope", p).is_err());
        // A corrupt count cannot allocate beyond the file.
        let mut w = Writer::new();
        w.u64(u64::MAX);
        let bytes = w.finish();
        let mut r = Reader::new(&bytes, p).unwrap();
        assert!(r.seq(8, |r| r.u64()).is_err());
    }
}
