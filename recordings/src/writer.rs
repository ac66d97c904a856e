//! Writing a run to MCAP: protobuf schemas embedded, one channel per topic,
//! `log_time` = simulation time, zstd chunks flushed at least every 0.5 s of wall
//! time while messages are written (and at every checkpoint and at the end).
//!
//! A chunk ends before the message that finds it older than that interval, not after: the
//! message that comes late is a node's reply after its computation, and it then opens a
//! chunk with the requests that forward it to the next node (the propellers' particles go on
//! to the UVLM in the next step's aero request), which zstd stores as a reference to the
//! first copy: 0.43 instead of 0.74 of the messages' bytes on 100 steps of the full X-HALE
//! case (`u12.5-6000.aero-gyro`, 2026-12-22). zstd's default level matches within 2 MiB, so
//! a repeat further than that from its first copy is stored twice.

use prost::{Message, Name};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Largest wall-clock interval between two flushed chunks.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(500);

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("recording {path}: {source}")]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("creating recording {path}: {source}")]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Simulation time in seconds → MCAP `log_time` in nanoseconds.
pub fn sim_time_ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// An MCAP file being written.
pub struct Recorder {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    sequence: u32,
    last_flush: Instant,
}

impl Recorder {
    /// Create (or truncate) `path`, creating its directory.
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| WriteError::Create {
                path: path.into(),
                source,
            })?;
        }
        let file = File::create(path).map_err(|source| WriteError::Create {
            path: path.into(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("slipstream")
            .library(concat!("slipstream-recordings ", env!("CARGO_PKG_VERSION")))
            .chunk_size(Some(4 << 20))
            .create(BufWriter::new(file))
            .map_err(|source| WriteError::Mcap {
                path: path.into(),
                source,
            })?;
        Ok(Recorder {
            path: path.into(),
            writer: Some(writer),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
            last_flush: Instant::now(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn err(&self, source: mcap::McapError) -> WriteError {
        WriteError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn writer(&mut self) -> &mut mcap::Writer<BufWriter<File>> {
        // The writer is only taken by `finish`, which consumes the recorder.
        self.writer.as_mut().expect("recorder used after finish")
    }

    /// Record `msg` on `topic` at simulation time `t` (s).
    pub fn write<M: Message + Name>(
        &mut self,
        topic: &str,
        t: f64,
        msg: &M,
    ) -> Result<(), WriteError> {
        self.write_bytes::<M>(topic, t, &msg.encode_to_vec())
    }

    /// [`Self::write`] of a message of type `M` already encoded: the bytes a node sent or
    /// received, recorded as they crossed the bus.
    pub fn write_bytes<M: Name>(
        &mut self,
        topic: &str,
        t: f64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
        }
        self.write_encoded(topic, &M::full_name(), sim_time_ns(t), data)
    }

    /// Record already-encoded bytes of the message type `schema` (a full protobuf name)
    /// on `topic` at simulation time `log_time` (ns): for tools that copy recordings.
    pub fn write_encoded(
        &mut self,
        topic: &str,
        schema: &str,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        let channel_id = match self.channels.get(topic) {
            Some(id) => *id,
            None => {
                let schema_id = match self.schemas.get(schema) {
                    Some(id) => *id,
                    None => {
                        let id = self
                            .writer()
                            .add_schema(schema, "protobuf", schemas::FILE_DESCRIPTOR_SET)
                            .map_err(|e| self.err(e))?;
                        self.schemas.insert(schema.to_string(), id);
                        id
                    }
                };
                let id = self
                    .writer()
                    .add_channel(schema_id, topic, "protobuf", &BTreeMap::new())
                    .map_err(|e| self.err(e))?;
                self.channels.insert(topic.to_string(), id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.sequence += 1;
        self.writer()
            .write_to_known_channel(&header, data)
            .map_err(|e| self.err(e))
    }

    /// Write a metadata record.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), WriteError> {
        let record = mcap::records::Metadata {
            name: name.into(),
            metadata: entries,
        };
        self.writer()
            .write_metadata(&record)
            .map_err(|e| self.err(e))
    }

    /// Attach a file.
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<(), WriteError> {
        let attachment = mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: name.into(),
            media_type: media_type.into(),
            data: std::borrow::Cow::Borrowed(data),
        };
        self.writer().attach(&attachment).map_err(|e| self.err(e))
    }

    /// End the current chunk and push it to disk, so a crash keeps everything so far.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.writer().flush().map_err(|e| self.err(e))?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Write the summary and close the file.
    pub fn finish(mut self) -> Result<PathBuf, WriteError> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| self.err(e))?;
        }
        Ok(self.path.clone())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // A recorder dropped on an error path still leaves a complete file.
        if let Some(mut w) = self.writer.take() {
            if let Err(e) = w.finish() {
                tracing::warn!("finishing {}: {e}", self.path.display());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use schemas::v1;

    /// Bytes no compressor shrinks (xorshift64).
    fn noise(n: usize, mut x: u64) -> Vec<u8> {
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 56) as u8
            })
            .collect()
    }

    /// A message that comes after the flush interval opens the next chunk, so the request
    /// that repeats it right after is stored as a reference: the file holds the two distinct
    /// 1 MiB payloads once each (the old order, a chunk ended after the late message, stored
    /// the repeat whole: 3 MiB).
    #[test]
    fn a_late_message_shares_its_chunk_with_its_repeat() {
        let dir = std::env::temp_dir().join(format!("late-chunk-{}", std::process::id()));
        let path = dir.join("r.mcap");
        let mut w = Recorder::create(&path).unwrap();
        let msg = |seed| v1::StateSnapshot {
            step: 0,
            data: noise(1 << 20, seed),
            ..Default::default()
        };
        let (first, reply) = (msg(1), msg(2));
        w.write("a/step/request", 0.0, &first).unwrap();
        // The node computes for longer than the flush interval, then replies; the
        // coordinator forwards the reply's payload to the next node at once.
        std::thread::sleep(FLUSH_INTERVAL + Duration::from_millis(100));
        w.write("a/step/reply", 0.0, &reply).unwrap();
        w.write("b/step/request", 0.0, &reply).unwrap();
        w.finish().unwrap();
        let size = std::fs::metadata(&path).unwrap().len() as f64;
        let rec = crate::Recording::open(&path).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(rec.messages.len(), 3);
        assert_eq!(rec.messages[1].data, rec.messages[2].data);
        // Two payloads of 1 MiB, their repeat within a few kB (zstd's match encoding), the
        // summary a few kB more.
        let mib = (1u64 << 20) as f64;
        assert!(
            size < 2.0 * mib + 64e3,
            "{size} bytes (2 MiB + 64 kB allowed)"
        );
    }
}
