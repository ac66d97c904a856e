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
        let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.into(),
            source,
        })?;
        Self::from_bytes(path, &bytes)
    }

    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Recording, ReadError> {
        const MAGIC: &[u8] = b"\x89MCAP0\r\n";
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(ReadError::NotMcap {
                path: path.into(),
                detail: "it does not start with the MCAP magic".into(),
            });
        }
        let mut rec = Recording {
            path: path.into(),
            file_size: bytes.len() as u64,
            channels: BTreeMap::new(),
            messages: Vec::new(),
            metadata: Vec::new(),
            attachments: Vec::new(),
            truncated: None,
        };
        let mut schema_names: BTreeMap<u16, String> = BTreeMap::new();
        let mut saw_footer = false;
        let reader = mcap::read::ChunkFlattener::new_with_options(
            bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|e| ReadError::NotMcap {
            path: path.into(),
            detail: e.to_string(),
        })?;
        use mcap::records::Record;
        for record in reader {
            let record = match record {
                Ok(r) => r,
                Err(e) => {
                    rec.truncated = Some(Truncation {
                        messages_read: rec.messages.len(),
                        last_log_time: rec.messages.last().map(|m| m.log_time),
                        reason: e.to_string(),
                    });
                    break;
                }
            };
            match record {
                Record::Schema { header, .. } => {
                    schema_names.insert(header.id, header.name);
                }
                Record::Channel(c) => {
                    let schema = schema_names.get(&c.schema_id).cloned().unwrap_or_default();
                    rec.channels.insert(
                        c.id,
                        ChannelInfo {
                            topic: c.topic,
                            schema,
                        },
                    );
                }
                Record::Message { header, data } => rec.messages.push(RecordedMessage {
                    channel: header.channel_id,
                    log_time: header.log_time,
                    data: data.into_owned(),
                }),
                Record::Metadata(m) => rec.metadata.push((m.name, m.metadata)),
                Record::Attachment { header, data, .. } => {
                    rec.attachments
                        .push((header.name, header.media_type, data.into_owned()))
                }
                Record::Footer(_) => saw_footer = true,
                _ => {}
            }
        }
        if rec.truncated.is_none() && !saw_footer {
            rec.truncated = Some(Truncation {
                messages_read: rec.messages.len(),
                last_log_time: rec.messages.last().map(|m| m.log_time),
                reason: "the file ends before its footer (the writer did not finish)".into(),
            });
        }
        Ok(rec)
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
