//! Reading a recording back, including one cut short by a crash: every
//! complete record before the damage is returned, and where it stopped is said.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("reading recording {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not an MCAP recording: {detail}")]
    NotMcap { path: PathBuf, detail: String },
    #[error("{path}: message {index} on {topic} does not decode as {schema}: {detail}")]
    Decode {
        path: PathBuf,
        index: usize,
        topic: String,
        schema: String,
        detail: String,
    },
}

/// One channel of a recording.
#[derive(Debug, Clone)]
pub struct ChannelInfo {
    pub topic: String,
    /// Fully-qualified protobuf message name of the channel's schema.
    pub schema: String,
}

/// One recorded message.
#[derive(Debug, Clone)]
pub struct RecordedMessage {
    pub channel: u16,
    /// Simulation time, ns.
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// Where and why reading stopped early.
#[derive(Debug, Clone)]
pub struct Truncation {
    /// Messages read before the damage.
    pub messages_read: usize,
    /// Simulation time of the last complete message, ns.
    pub last_log_time: Option<u64>,
    pub reason: String,
}

/// A whole recording in memory.
#[derive(Debug, Clone)]
pub struct Recording {
    pub path: PathBuf,
    pub file_size: u64,
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub messages: Vec<RecordedMessage>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Attachments: name, media type, content.
    pub attachments: Vec<(String, String, Vec<u8>)>,
    /// `Some` when the file ends before its summary (a crashed writer, a cut file).
    pub truncated: Option<Truncation>,
}

impl Recording {
    /// Read `path`, tolerating a truncated tail.
    pub fn open(path: &Path) -> Result<Recording, ReadError> {
        Self::open_topics(path, |_| true)
    }

    /// Read `path` keeping only the messages of the topics `keep` accepts (channels, metadata
    /// and attachments are all kept), streaming the file: memory holds the kept messages, not
    /// the file. A full X-HALE recording is 10–12 GB, more than half of this machine's memory
    /// once read whole, and its beam histories are a few MB of it.
    pub fn open_topics(path: &Path, keep: impl Fn(&str) -> bool) -> Result<Recording, ReadError> {
        let mut stream = MessageStream::open(path, keep)?;
        let mut messages = Vec::new();
        while let Some(m) = stream.next_message()? {
            messages.push(m);
        }
        Ok(stream.into_recording(messages))
    }

    /// Topic of a message.
    pub fn topic(&self, m: &RecordedMessage) -> &str {
        self.channels
            .get(&m.channel)
            .map(|c| c.topic.as_str())
            .unwrap_or("")
    }

    /// Messages on `topic`, in recorded order.
    pub fn on<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a RecordedMessage> + 'a {
        self.messages.iter().filter(move |m| self.topic(m) == topic)
    }

    /// Decode every message on `topic` as `M`.
    pub fn decode_all<M: prost::Message + Default>(
        &self,
        topic: &str,
    ) -> Result<Vec<(u64, M)>, ReadError> {
        self.messages
            .iter()
            .enumerate()
            .filter(|(_, m)| self.topic(m) == topic)
            .map(|(index, m)| {
                M::decode(m.data.as_slice())
                    .map(|d| (m.log_time, d))
                    .map_err(|e| ReadError::Decode {
                        path: self.path.clone(),
                        index,
                        topic: topic.into(),
                        schema: std::any::type_name::<M>().into(),
                        detail: e.to_string(),
                    })
            })
            .collect()
    }

    /// The metadata record called `name`.
    pub fn metadata_named(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }
}

/// A recording read message by message, without holding it: the kept topics' messages in
/// recorded order, with the channels, metadata and attachments met so far. A node replay
/// drives the node from it, so a 12 GB recording needs no more memory than a few steps.
pub struct MessageStream<'k> {
    path: PathBuf,
    file: std::fs::File,
    file_size: u64,
    reader: mcap::sans_io::linear_reader::LinearReader,
    keep: Box<dyn Fn(&str) -> bool + 'k>,
    schema_names: BTreeMap<u16, String>,
    kept: BTreeMap<u16, bool>,
    /// Every channel met so far.
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// Every metadata record met so far (the run's description comes before the first step,
    /// the run's summary at the end).
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    pub attachments: Vec<(String, String, Vec<u8>)>,
    saw_footer: bool,
    failure: Option<String>,
    done: bool,
    messages_read: usize,
    last_log_time: Option<u64>,
}

impl<'k> MessageStream<'k> {
    /// Open `path` for reading the messages of the topics `keep` accepts.
    pub fn open(path: &Path, keep: impl Fn(&str) -> bool + 'k) -> Result<Self, ReadError> {
        use mcap::sans_io::linear_reader::{LinearReader, LinearReaderOptions};
        use std::io::Read;
        let io = |source| ReadError::Io {
            path: path.into(),
            source,
        };
        let mut file = std::fs::File::open(path).map_err(io)?;
        let file_size = file.metadata().map_err(io)?.len();
        let mut magic = [0u8; 8];
        let got = file.read(&mut magic).map_err(io)?;
        if got < magic.len() || magic[..] != *mcap::MAGIC {
            return Err(ReadError::NotMcap {
                path: path.into(),
                detail: "it does not start with the MCAP magic".into(),
            });
        }
        Ok(MessageStream {
            path: path.into(),
            file,
            file_size,
            reader: LinearReader::new_with_options(
                LinearReaderOptions::default()
                    .with_skip_start_magic(true)
                    .with_skip_end_magic(true),
            ),
            keep: Box::new(keep),
            schema_names: BTreeMap::new(),
            kept: BTreeMap::new(),
            channels: BTreeMap::new(),
            metadata: Vec::new(),
            attachments: Vec::new(),
            saw_footer: false,
            failure: None,
            done: false,
            messages_read: 0,
            last_log_time: None,
        })
    }

    /// The next kept message; `None` at the end of the file or where it is damaged (then
    /// [`Self::truncated`] says where and why).
    pub fn next_message(&mut self) -> Result<Option<RecordedMessage>, ReadError> {
        use mcap::records::Record;
        use mcap::sans_io::linear_reader::LinearReadEvent;
        use std::io::Read;
        while !self.done {
            let Some(event) = self.reader.next_event() else {
                self.done = true;
                break;
            };
            let (opcode, data) = match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = self.file.read(self.reader.insert(need)).map_err(|source| {
                        ReadError::Io {
                            path: self.path.clone(),
                            source,
                        }
                    })?;
                    self.reader.notify_read(n);
                    continue;
                }
                Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
                Err(e) => {
                    self.failure = Some(e.to_string());
                    self.done = true;
                    break;
                }
            };
            // Messages of topics not kept are skipped before parsing.
            if opcode == mcap::records::op::MESSAGE && data.len() >= 2 {
                let channel = u16::from_le_bytes([data[0], data[1]]);
                if !self.kept.get(&channel).copied().unwrap_or(true) {
                    continue;
                }
            }
            let record = match mcap::parse_record(opcode, data) {
                Ok(r) => r,
                Err(e) => {
                    self.failure = Some(e.to_string());
                    self.done = true;
                    break;
                }
            };
            match record {
                Record::Schema { header, .. } => {
                    self.schema_names.insert(header.id, header.name);
                }
                Record::Channel(c) => {
                    let schema = self
                        .schema_names
                        .get(&c.schema_id)
                        .cloned()
                        .unwrap_or_default();
                    self.kept.insert(c.id, (self.keep)(&c.topic));
                    self.channels.insert(
                        c.id,
                        ChannelInfo {
                            topic: c.topic,
                            schema,
                        },
                    );
                }
                Record::Message { header, data } => {
                    self.messages_read += 1;
                    self.last_log_time = Some(header.log_time);
                    return Ok(Some(RecordedMessage {
                        channel: header.channel_id,
                        log_time: header.log_time,
                        data: data.into_owned(),
                    }));
                }
                Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
                Record::Attachment { header, data, .. } => {
                    self.attachments
                        .push((header.name, header.media_type, data.into_owned()))
                }
                Record::Footer(_) => self.saw_footer = true,
                _ => {}
            }
        }
        Ok(None)
    }

    /// Topic of a message's channel.
    pub fn topic(&self, m: &RecordedMessage) -> &str {
        self.channels
            .get(&m.channel)
            .map(|c| c.topic.as_str())
            .unwrap_or("")
    }

    /// The metadata record called `name`, if met so far.
    pub fn metadata_named(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How many kept messages the stream has returned: the last one returned is message
    /// `messages_read() - 1` of the kept topics (the index [`ReadError::Decode`] names).
    pub fn messages_read(&self) -> usize {
        self.messages_read
    }

    /// Once the stream has ended: `Some` when the file ends before its footer or is damaged.
    pub fn truncated(&self) -> Option<Truncation> {
        if !self.done {
            return None;
        }
        let reason = self.failure.clone().or_else(|| {
            (!self.saw_footer)
                .then(|| "the file ends before its footer (the writer did not finish)".to_string())
        })?;
        Some(Truncation {
            messages_read: self.messages_read,
            last_log_time: self.last_log_time,
            reason,
        })
    }

    /// The stream's channels, metadata and attachments with `messages` as a [`Recording`].
    pub fn into_recording(self, messages: Vec<RecordedMessage>) -> Recording {
        let truncated = self.truncated();
        Recording {
            path: self.path,
            file_size: self.file_size,
            channels: self.channels,
            messages,
            metadata: self.metadata,
            attachments: self.attachments,
            truncated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::writer::Recorder;
    use schemas::v1;

    /// `open_topics` keeps the accepted topics' messages only (in order, with their times and
    /// bytes), every channel, and the metadata; on a file cut in its last chunk it returns what
    /// the complete chunks hold and says it was cut.
    #[test]
    fn open_topics_keeps_the_chosen_topics_and_reads_a_cut_file() {
        let dir = std::env::temp_dir().join(format!("open-topics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.mcap");
        let mut w = Recorder::create(&path).unwrap();
        w.metadata("run", [("case".to_string(), "x".to_string())].into())
            .unwrap();
        for k in 0..200u64 {
            // 4 kB of incompressible-enough bytes per message: the data section, not the
            // summary (schemas, indexes), is most of the file.
            let req = v1::StateSnapshot {
                step: k,
                data: (0..4096u64)
                    .map(|i| ((i * 2654435761 + k * 97) >> 7) as u8)
                    .collect(),
                ..Default::default()
            };
            let t = k as f64 * 0.01;
            w.write("a/step/request", t, &req).unwrap();
            w.write("b/step/request", t, &req).unwrap();
            if k == 99 {
                w.flush().unwrap();
            }
        }
        w.finish().unwrap();
        let all = Recording::open(&path).unwrap();
        let some = Recording::open_topics(&path, |t| t == "b/step/request").unwrap();
        assert!(all.truncated.is_none() && some.truncated.is_none());
        assert_eq!(all.messages.len(), 400);
        assert_eq!(some.channels.len(), all.channels.len());
        assert_eq!(some.metadata, all.metadata);
        let b: Vec<&RecordedMessage> = all.on("b/step/request").collect();
        assert_eq!(some.messages.len(), 200);
        for (m, n) in some.messages.iter().zip(b) {
            assert_eq!((m.log_time, &m.data), (n.log_time, &n.data));
        }
        // Cut halfway through the data: the messages of the chunks before the cut remain, in
        // order (the chunks hold fewer than the 100 steps between the flushes: the writer cuts
        // chunks by size too).
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let c = Recording::open_topics(&cut, |t| t == "b/step/request").unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(c.truncated.is_some());
        assert!(
            (50..150).contains(&c.messages.len()),
            "{} messages, {:?}",
            c.messages.len(),
            c.truncated
        );
        assert!(c
            .messages
            .iter()
            .zip(&some.messages)
            .all(|(m, n)| m.data == n.data));
    }
}
