//! `slipstream export FILE --topic T --csv OUT`: one channel's numeric fields as CSV,
//! simulation time `t` (s) in the first column.

use anyhow::{bail, Context, Result};
use recordings::reader::RecordedMessage;
use recordings::{flatten, MessageStream};
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// Write the CSV; returns (rows, columns) and a note when the recording was cut short.
///
/// The recording is read twice as a stream, first for the columns (a message's fields can
/// grow from one message to the next: the particles), then for the rows, so memory holds one
/// message and the header, not the topic (the propeller replies of a full X-HALE run are 5 GB).
pub fn export(file: &Path, topic: &str, csv: &Path) -> Result<(usize, usize, Option<String>)> {
    let flat = |schema: &str, i: usize, m: &RecordedMessage| -> Result<Vec<(String, f64)>> {
        match flatten::message(schema, &m.data) {
            None => {
                bail!("topic `{topic}` carries {schema}, which has no numeric fields to export")
            }
            Some(r) => r.with_context(|| format!("{}: message {i} on {topic}", file.display())),
        }
    };
    let mut stream = MessageStream::open(file, |t| t == topic)?;
    let mut header: Vec<String> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut schema: Option<String> = None;
    let mut rows = 0usize;
    while let Some(m) = stream.next_message()? {
        let sch = schema
            .get_or_insert_with(|| {
                stream
                    .channels
                    .get(&m.channel)
                    .map(|c| c.schema.clone())
                    .unwrap_or_default()
            })
            .clone();
        for (name, _) in flat(&sch, rows, &m)? {
            if !index.contains_key(&name) {
                index.insert(name.clone(), header.len());
                header.push(name);
            }
        }
        rows += 1;
    }
    if schema.is_none() && !stream.channels.values().any(|c| c.topic == topic) {
        let topics: Vec<&str> = stream.channels.values().map(|c| c.topic.as_str()).collect();
        bail!(
            "{} has no topic `{topic}`; it has: {}",
            file.display(),
            topics.join(", ")
        );
    }
    let note = stream.truncated().map(|t| {
        format!(
            "the recording is cut short: exported up to t = {} s ({} messages read), then: {}",
            t.last_log_time.map_or(0.0, |l| l as f64 * 1e-9),
            t.messages_read,
            t.reason
        )
    });
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(csv).with_context(|| format!("creating {}", csv.display()))?,
    );
    write!(w, "t")?;
    for h in &header {
        write!(w, ",{h}")?;
    }
    writeln!(w)?;
    // The rows of the first pass (a recording still being written may have grown since).
    let mut stream = MessageStream::open(file, |t| t == topic)?;
    let schema = schema.unwrap_or_default();
    let mut line = vec![None; header.len()];
    for i in 0..rows {
        let Some(m) = stream.next_message()? else {
            bail!("{} changed while it was exported", file.display());
        };
        line.iter_mut().for_each(|x| *x = None);
        for (name, v) in flat(&schema, i, &m)? {
            match index.get(&name) {
                Some(&c) => line[c] = Some(v),
                None => bail!("{} changed while it was exported", file.display()),
            }
        }
        write!(w, "{}", m.log_time as f64 * 1e-9)?;
        for x in &line {
            match x {
                Some(v) => write!(w, ",{v}")?,
                None => write!(w, ",")?,
            }
        }
        writeln!(w)?;
    }
    w.flush()?;
    Ok((rows, header.len(), note))
}
