//! TFRecord framing: each record is `u64 LE length`, `u32 LE masked CRC32C(length bytes)`, `data`,
//! `u32 LE masked CRC32C(data)`. Both checksums are verified; a bad one or a cut-off record is an error
//! naming the shard file, the record index and its byte offset.

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// TFRecord's CRC mask: rotate right by 15 and add a constant, so that CRCs of data holding CRCs stay useful.
pub fn masked_crc32c(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

#[derive(Debug, thiserror::Error)]
pub enum TfRecordError {
    #[error("{path}: record {index} at byte {offset}: {reason}")]
    Corrupt { path: PathBuf, index: usize, offset: u64, reason: String },
    #[error("{path}: record {index} at byte {offset}: {source}")]
    Io { path: PathBuf, index: usize, offset: u64, source: io::Error },
}

/// Reads records one by one; after the first error it stops (framing is lost past a bad length).
pub struct TfRecordReader<R> {
    inner: R,
    path: PathBuf,
    index: usize,
    offset: u64,
    failed: bool,
}

impl TfRecordReader<BufReader<File>> {
    pub fn open(path: &Path) -> Result<Self, TfRecordError> {
        let file = File::open(path).map_err(|source| TfRecordError::Io {
            path: path.to_path_buf(),
            index: 0,
            offset: 0,
            source,
        })?;
        Ok(Self::new(BufReader::new(file), path))
    }
}

impl<R: Read> TfRecordReader<R> {
    /// `path` only names the source in errors.
    pub fn new(inner: R, path: &Path) -> Self {
        Self { inner, path: path.to_path_buf(), index: 0, offset: 0, failed: false }
    }

    fn corrupt(&self, reason: impl Into<String>) -> TfRecordError {
        TfRecordError::Corrupt {
            path: self.path.clone(),
            index: self.index,
            offset: self.offset,
            reason: reason.into(),
        }
    }

    /// Fills `buf`; `Ok(false)` on a clean end of file before the first byte (only allowed at a record start).
    fn read_full(&mut self, buf: &mut [u8], what: &str, eof_ok: bool) -> Result<bool, TfRecordError> {
        let mut filled = 0;
        while filled < buf.len() {
            match self.inner.read(&mut buf[filled..]) {
                Ok(0) if filled == 0 && eof_ok => return Ok(false),
                Ok(0) => {
                    return Err(
                        self.corrupt(format!("truncated: {what} needs {} bytes, file ends after {filled}", buf.len()))
                    );
                }
                Ok(n) => filled += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(source) => {
                    return Err(TfRecordError::Io {
                        path: self.path.clone(),
                        index: self.index,
                        offset: self.offset,
                        source,
                    });
                }
            }
        }
        Ok(true)
    }

    fn next_record(&mut self) -> Result<Option<Vec<u8>>, TfRecordError> {
        let mut header = [0u8; 12];
        if !self.read_full(&mut header, "the length header", true)? {
            return Ok(None);
        }
        let len_bytes: [u8; 8] = header[..8].try_into().expect("8 bytes");
        let len_crc = u32::from_le_bytes(header[8..].try_into().expect("4 bytes"));
        if masked_crc32c(&len_bytes) != len_crc {
            return Err(self.corrupt("bad CRC32C of the length (not a TFRecord file, or corrupt)"));
        }
        let len = u64::from_le_bytes(len_bytes);
        // A CRC-valid length is trusted, but read in chunks so a huge one fails as truncation, not OOM.
        let mut data = Vec::with_capacity(len.min(64 << 20) as usize);
        let mut remaining = len;
        let mut chunk = vec![0u8; 1 << 20];
        while remaining > 0 {
            let n = remaining.min(chunk.len() as u64) as usize;
            self.read_full(&mut chunk[..n], &format!("the {len}-byte record"), false)?;
            data.extend_from_slice(&chunk[..n]);
            remaining -= n as u64;
        }
        let mut crc = [0u8; 4];
        self.read_full(&mut crc, "the data CRC", false)?;
        if masked_crc32c(&data) != u32::from_le_bytes(crc) {
            return Err(self.corrupt(format!("bad CRC32C of the {len}-byte record data")));
        }
        self.index += 1;
        self.offset += 16 + len;
        Ok(Some(data))
    }

    /// Index of the next record to read (and of the record an error names).
    pub fn index(&self) -> usize {
        self.index
    }
}

impl<R: Read> Iterator for TfRecordReader<R> {
    type Item = Result<Vec<u8>, TfRecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        match self.next_record() {
            Ok(Some(data)) => Some(Ok(data)),
            Ok(None) => None,
            Err(e) => {
                self.failed = true;
                Some(Err(e))
            }
        }
    }
}

/// Appends framed records to a writer.
pub struct TfRecordWriter<W: Write> {
    inner: W,
}

impl<W: Write> TfRecordWriter<W> {
    pub fn new(inner: W) -> Self {
        Self { inner }
    }

    pub fn write_record(&mut self, data: &[u8]) -> io::Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        self.inner.write_all(&len)?;
        self.inner.write_all(&masked_crc32c(&len).to_le_bytes())?;
        self.inner.write_all(data)?;
        self.inner.write_all(&masked_crc32c(data).to_le_bytes())
    }

    pub fn into_inner(self) -> W {
        self.inner
    }
}

/// Writes a whole shard atomically (temporary name + rename).
pub fn write_shard<'a>(path: &Path, records: impl IntoIterator<Item = &'a [u8]>) -> io::Result<()> {
    raap_schemas::write_atomic(path, |file| {
        let mut writer = TfRecordWriter::new(BufWriter::new(&mut *file));
        for record in records {
            writer.write_record(record)?;
        }
        writer.into_inner().flush()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn framed(records: &[&[u8]]) -> Vec<u8> {
        let mut w = TfRecordWriter::new(Vec::new());
        for r in records {
            w.write_record(r).unwrap();
        }
        w.into_inner()
    }

    fn read_all(bytes: &[u8]) -> Vec<Result<Vec<u8>, TfRecordError>> {
        TfRecordReader::new(bytes, Path::new("shard.tfrecord")).collect()
    }

    #[test]
    fn crc32c_matches_known_vectors() {
        // RFC 3720 test vector: 32 bytes of zeros → 0x8a9136aa.
        assert_eq!(crc32c::crc32c(&[0u8; 32]), 0x8a91_36aa);
        // TensorFlow's own masked value for the empty string's CRC (0) is the mask delta.
        assert_eq!(masked_crc32c(&[]), 0xa282_ead8);
    }

    #[test]
    fn round_trip_records() {
        let bytes = framed(&[b"hello", b"", b"world!"]);
        assert_eq!(bytes.len(), 16 * 3 + 11);
        let got: Vec<Vec<u8>> = read_all(&bytes).into_iter().map(Result::unwrap).collect();
        assert_eq!(got, vec![b"hello".to_vec(), vec![], b"world!".to_vec()]);
    }

    #[test]
    fn truncated_record_names_index_and_offset() {
        let bytes = framed(&[b"first", b"second record"]);
        let cut = &bytes[..bytes.len() - 6];
        let got = read_all(cut);
        assert_eq!(got.len(), 2);
        let err = got[1].as_ref().unwrap_err().to_string();
        assert!(err.contains("shard.tfrecord: record 1 at byte 21"), "{err}");
        assert!(err.contains("truncated"), "{err}");
    }

    #[test]
    fn bad_data_crc_is_refused() {
        let mut bytes = framed(&[b"payload"]);
        bytes[13] ^= 0x01;
        let err = read_all(&bytes).remove(0).unwrap_err().to_string();
        assert!(err.contains("record 0 at byte 0") && err.contains("bad CRC32C of the 7-byte record data"), "{err}");
    }

    #[test]
    fn bad_length_crc_is_refused() {
        let mut bytes = framed(&[b"payload"]);
        bytes[0] ^= 0x40;
        let err = read_all(&bytes).remove(0).unwrap_err().to_string();
        assert!(err.contains("bad CRC32C of the length"), "{err}");
    }
}
