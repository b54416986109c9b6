//! Little-endian binary files with a checksum, written atomically: the demonstration
//! format (`docs/demos.md`) and checkpoints share these pieces.

use anyhow::Context;
use std::path::Path;

/// CRC-32 (IEEE 802.3, the zlib/PNG one), to tell a corrupted file from a good one.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// Writes `bytes` to a temporary file beside `path`, syncs it and renames it over `path`,
/// so that a reader (or a resumed run after a crash) sees the old file or the new one,
/// never half of one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write;
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let mut f = std::fs::File::create(&tmp).with_context(|| format!("writing {}", tmp.display()))?;
    f.write_all(bytes).with_context(|| format!("writing {}", tmp.display()))?;
    f.sync_all().with_context(|| format!("writing {}", tmp.display()))?;
    drop(f);
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Appends little-endian values.
#[derive(Default)]
pub struct Writer {
    pub bytes: Vec<u8>,
}

impl Writer {
    pub fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn u32s(&mut self, v: &[u32]) {
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    /// A u32 length and the bytes.
    pub fn blob(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.bytes.extend_from_slice(b);
    }
    /// Appends the CRC-32 of everything written so far.
    pub fn finish(mut self) -> Vec<u8> {
        let c = crc32(&self.bytes);
        self.u32(c);
        self.bytes
    }
}

/// Reads little-endian values; running off the end is an error naming what was being read.
pub struct Reader<'a> {
    pub bytes: &'a [u8],
    pub at: usize,
    /// What the file is, for error messages ("demo file x.demo").
    pub what: String,
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8], what: impl Into<String>) -> Self {
        Reader { bytes, at: 0, what: what.into() }
    }
    pub fn take(&mut self, n: usize, field: &str) -> anyhow::Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            anyhow::bail!(
                "{} is truncated: it ends inside the {field} ({} bytes long, {} more needed)",
                self.what,
                self.bytes.len(),
                self.at + n - self.bytes.len()
            );
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    pub fn u8(&mut self, field: &str) -> anyhow::Result<u8> {
        Ok(self.take(1, field)?[0])
    }
    pub fn u32(&mut self, field: &str) -> anyhow::Result<u32> {
        Ok(u32::from_le_bytes(self.take(4, field)?.try_into().unwrap()))
    }
    pub fn u64(&mut self, field: &str) -> anyhow::Result<u64> {
        Ok(u64::from_le_bytes(self.take(8, field)?.try_into().unwrap()))
    }
    pub fn f32s(&mut self, n: usize, field: &str) -> anyhow::Result<Vec<f32>> {
        let b =
            self.take(n.checked_mul(4).ok_or_else(|| anyhow::anyhow!("{}: {field} too large", self.what))?, field)?;
        Ok(b.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect())
    }
    pub fn u32s(&mut self, n: usize, field: &str) -> anyhow::Result<Vec<u32>> {
        let b =
            self.take(n.checked_mul(4).ok_or_else(|| anyhow::anyhow!("{}: {field} too large", self.what))?, field)?;
        Ok(b.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect())
    }
    pub fn blob(&mut self, field: &str) -> anyhow::Result<&'a [u8]> {
        let n = self.u32(field)? as usize;
        self.take(n, field)
    }
    /// Checks that exactly the CRC-32 of everything before it remains.
    pub fn finish(mut self) -> anyhow::Result<()> {
        let body = self.at;
        let stored = self.u32("checksum")?;
        anyhow::ensure!(
            self.at == self.bytes.len(),
            "{} is corrupted: {} unexpected bytes after the checksum",
            self.what,
            self.bytes.len() - self.at
        );
        let actual = crc32(&self.bytes[..body]);
        anyhow::ensure!(
            stored == actual,
            "{} is corrupted: checksum {actual:08x} does not match the stored {stored:08x}",
            self.what
        );
        Ok(())
    }
}

/// A file of named sections (checkpoints): magic, version, count, then per section a
/// name and a blob, then the CRC-32.
pub fn write_sections(magic: &[u8; 8], version: u32, sections: &[(&str, Vec<u8>)]) -> Vec<u8> {
    let mut w = Writer::default();
    w.bytes.extend_from_slice(magic);
    w.u32(version);
    w.u32(sections.len() as u32);
    for (name, data) in sections {
        w.blob(name.as_bytes());
        w.u64(data.len() as u64);
        w.bytes.extend_from_slice(data);
    }
    w.finish()
}

pub fn read_sections(
    bytes: &[u8],
    magic: &[u8; 8],
    version: u32,
    what: &str,
) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let mut r = Reader::new(bytes, what);
    let m = r.take(8, "magic number")?;
    anyhow::ensure!(
        m == magic,
        "{what} is not a {} file (wrong magic number)",
        String::from_utf8_lossy(magic).trim_end_matches('\0')
    );
    let v = r.u32("version")?;
    anyhow::ensure!(v == version, "{what} has format version {v}; this build reads version {version}");
    let n = r.u32("section count")?;
    let mut out = vec![];
    for _ in 0..n {
        let name = String::from_utf8_lossy(r.blob("section name")?).into_owned();
        let len = r.u64("section length")? as usize;
        let data = r.take(len, &format!("section `{name}`"))?.to_vec();
        out.push((name, data));
    }
    r.finish()?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
    }

    #[test]
    fn sections_round_trip_and_damage_is_named() {
        let bytes = write_sections(b"TESTFILE", 3, &[("a", vec![1, 2, 3]), ("b", vec![])]);
        let s = read_sections(&bytes, b"TESTFILE", 3, "t").unwrap();
        assert_eq!(s, vec![("a".to_string(), vec![1, 2, 3]), ("b".to_string(), vec![])]);
        let e = read_sections(&bytes[..bytes.len() - 5], b"TESTFILE", 3, "t").unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
        let mut bad = bytes.clone();
        bad[20] ^= 1;
        let e = read_sections(&bad, b"TESTFILE", 3, "t").unwrap_err().to_string();
        assert!(e.contains("corrupted"), "{e}");
        let e = read_sections(&bytes, b"TESTFILE", 4, "t").unwrap_err().to_string();
        assert!(e.contains("version 3"), "{e}");
    }
}
