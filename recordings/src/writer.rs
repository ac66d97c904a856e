//! Writing a run to MCAP: protobuf schemas embedded, one channel per topic,
//! `log_time` = simulation time, zstd chunks.
//!
//! Where a chunk ends decides how well it compresses, and it is chosen from the messages, not
//! from the clock, so that the same run writes the same file however fast it ran: a chunk ends
//! at a *chunk point* once it holds [`CHUNK_BYTES`] of messages, and at every checkpoint and at
//! the end. The coordinator marks one before each step reply of the propeller node, so that a
//! chunk holds the messages that repeat a reply's data with the reply (the propellers'
//! particles go on to the UVLM in the next step's aero request, the UVLM's lattice to the
//! propellers' request of the same step), which zstd stores as a reference to the first copy:
//! 0.43 instead of 0.74 of the messages' bytes on 100 steps of the full X-HALE case
//! (`u12.5-6000.aero-gyro`, 2026-12-22). zstd's default level matches within 2 MiB, so a
//! repeat further than that from its first copy is stored twice.
//!
//! Only a slow writer also ends a chunk by the clock: one that has been open [`LIVE_INTERVAL`]
//! ends before the next message, so that a reader of a running recording, or of one cut off by
//! a killed coordinator, misses no more than that much of the run. Before 2026-12-25 that
//! interval was 0.5 s and decided most chunks of the thrust-only runs: one slowed down by
//! nice 19 stored 199.7 MB per simulated second, 103–107 MB at normal speed.

use prost::{Message, Name};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Uncompressed bytes of messages after which a chunk ends at the next chunk point.
pub const CHUNK_BYTES: usize = 4 << 20;
/// Longest wall-clock time a chunk with messages stays open.
pub const LIVE_INTERVAL: Duration = Duration::from_secs(5);
/// A writer that marks no chunk points still ends its chunks before a message that finds this
/// many bytes in the open chunk.
const MAX_CHUNK_BYTES: usize = 16 << 20;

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
    /// Bytes of messages in the open chunk, and when its first one was written.
    open_bytes: usize,
    opened: Option<Instant>,
    /// [`LIVE_INTERVAL`] (shorter in the tests).
    live_interval: Duration,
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
            // Chunks end only where `flush` ends them, so that `open_bytes` counts the open one.
            .chunk_size(None)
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
            open_bytes: 0,
            opened: None,
            live_interval: LIVE_INTERVAL,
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
        self.write_encoded(topic, &M::full_name(), sim_time_ns(t), data)
    }

    /// A point where the open chunk may end (the coordinator marks one before each propeller
    /// step reply): it ends here once it holds [`CHUNK_BYTES`] of messages.
    pub fn chunk_point(&mut self) -> Result<(), WriteError> {
        if self.open_bytes >= CHUNK_BYTES {
            self.flush()?;
        }
        Ok(())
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
        let stale = self
            .opened
            .is_some_and(|t| t.elapsed() >= self.live_interval);
        if stale || self.open_bytes >= MAX_CHUNK_BYTES {
            self.flush()?;
        }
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
            .map_err(|e| self.err(e))?;
        self.open_bytes += data.len();
        self.opened.get_or_insert_with(Instant::now);
        Ok(())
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
        self.open_bytes = 0;
        self.opened = None;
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

    /// Eight messages of 1 MiB at t = 0..7 s, as a coordinator writes them: a chunk point before
    /// each reply (odd t), each request after a reply forwarding the reply's payload; a node
    /// computes `compute` before each reply.
    fn write_exchange(path: &Path, compute: Duration, live: Duration) -> Vec<u8> {
        let mut w = Recorder::create(path).unwrap();
        w.live_interval = live;
        let mut last = Vec::new();
        for i in 0..8u64 {
            let data = if i % 2 == 1 {
                std::thread::sleep(compute);
                w.chunk_point().unwrap();
                noise(1 << 20, i + 1)
            } else if i == 0 {
                noise(1 << 20, 1)
            } else {
                last.clone()
            };
            let msg = v1::StateSnapshot {
                step: i.div_ceil(2),
                data,
                ..Default::default()
            };
            let topic = if i % 2 == 1 {
                "a/step/reply"
            } else {
                "b/step/request"
            };
            w.write(topic, i as f64, &msg).unwrap();
            last = msg.data;
        }
        w.finish().unwrap();
        std::fs::read(path).unwrap()
    }

    /// The simulated time (s) each chunk starts at.
    fn chunk_starts(file: &[u8]) -> Vec<f64> {
        let summary = mcap::Summary::read(file).unwrap().unwrap();
        let mut t: Vec<f64> = summary
            .chunk_indexes
            .iter()
            .map(|c| c.message_start_time as f64 * 1e-9)
            .collect();
        t.sort_by(f64::total_cmp);
        t
    }

    /// A chunk ends at the first chunk point after it holds 4 MiB: before the reply at t = 5 s
    /// (5 MiB written), not at t = 3 s (3 MiB), so each reply shares its chunk with the request
    /// that repeats it and the file holds the five distinct payloads once each (the MCAP
    /// writer's own 4 MiB limit, closing after the message at t = 3 s, stored that one's
    /// repeat whole: 6 MiB). And the file does not depend on how long the nodes took: with
    /// 0.6 s of computing before each reply (beyond the 0.5 s wall-clock interval that ended
    /// the chunks before 2026-12-25) it is the same byte for byte.
    #[test]
    fn chunks_end_at_reply_points_by_size_not_by_the_clock() {
        let dir = std::env::temp_dir().join(format!("chunk-points-{}", std::process::id()));
        let fast = write_exchange(&dir.join("fast.mcap"), Duration::ZERO, LIVE_INTERVAL);
        let slow = write_exchange(
            &dir.join("slow.mcap"),
            Duration::from_millis(600),
            LIVE_INTERVAL,
        );
        let rec = crate::Recording::open(&dir.join("fast.mcap")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(rec.messages.len(), 8);
        assert!(rec.messages[5].data == rec.messages[6].data, "not a repeat");
        assert_eq!(chunk_starts(&fast), vec![0.0, 5.0]);
        // Five payloads of 1 MiB, their repeats within a few kB each (zstd's match
        // encoding), the summary a few kB more.
        let mib = (1u64 << 20) as f64;
        let size = fast.len() as f64;
        assert!(
            size < 5.0 * mib + 64e3,
            "{size} bytes (5 MiB + 64 kB allowed)"
        );
        assert!(fast == slow, "{} against {} bytes", fast.len(), slow.len());
    }

    /// A chunk open longer than the live interval ends before the next message: a writer as
    /// slow as 0.3 s per reply with an interval of 0.2 s starts a chunk at every reply (t = 1,
    /// 3, 5, 7 s), where the sizes alone would have made one at 5 s.
    #[test]
    fn a_slow_writer_still_ends_its_chunks_by_the_clock() {
        let dir = std::env::temp_dir().join(format!("chunk-live-{}", std::process::id()));
        let file = write_exchange(
            &dir.join("r.mcap"),
            Duration::from_millis(300),
            Duration::from_millis(200),
        );
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(chunk_starts(&file), vec![0.0, 1.0, 3.0, 5.0, 7.0]);
    }
}
