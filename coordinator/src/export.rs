//! `slipstream export FILE --topic T --csv OUT`: one channel's numeric fields as CSV,
//! simulation time `t` (s) in the first column.

use anyhow::{bail, Context, Result};
use recordings::{flatten, Recording};
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// Write the CSV; returns (rows, columns) and a note when the recording was cut short.
pub fn export(file: &Path, topic: &str, csv: &Path) -> Result<(usize, usize, Option<String>)> {
    // The one topic's messages only (a full X-HALE recording is 10–12 GB).
    let rec = Recording::open_topics(file, |t| t == topic)?;
    let Some((_, channel)) = rec.channels.iter().find(|(_, c)| c.topic == topic) else {
        let topics: Vec<&str> = rec.channels.values().map(|c| c.topic.as_str()).collect();
        bail!(
            "{} has no topic `{topic}`; it has: {}",
            file.display(),
            topics.join(", ")
        );
    };
    let schema = channel.schema.clone();
    let mut header: Vec<String> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut rows: Vec<(f64, Vec<(usize, f64)>)> = Vec::new();
    for (i, m) in rec.on(topic).enumerate() {
        let cols = match flatten::message(&schema, &m.data) {
            None => {
                bail!("topic `{topic}` carries {schema}, which has no numeric fields to export")
            }
            Some(r) => r.with_context(|| format!("{}: message {i} on {topic}", file.display()))?,
        };
        let mut row = Vec::with_capacity(cols.len());
        for (name, v) in cols {
            let next = header.len();
            let c = *index.entry(name.clone()).or_insert_with(|| {
                header.push(name);
                next
            });
            row.push((c, v));
        }
        rows.push((m.log_time as f64 * 1e-9, row));
    }
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(csv).with_context(|| format!("creating {}", csv.display()))?,
    );
    write!(w, "t")?;
    for h in &header {
        write!(w, ",{h}")?;
    }
    writeln!(w)?;
    let mut line = vec![None; header.len()];
    for (t, row) in &rows {
        line.iter_mut().for_each(|x| *x = None);
        for (c, v) in row {
            line[*c] = Some(*v);
        }
        write!(w, "{t}")?;
        for x in &line {
            match x {
                Some(v) => write!(w, ",{v}")?,
                None => write!(w, ",")?,
            }
        }
        writeln!(w)?;
    }
    w.flush()?;
    let note = rec.truncated.as_ref().map(|t| {
        format!(
            "the recording is cut short: exported up to t = {} s ({} messages read), then: {}",
            t.last_log_time.map_or(0.0, |l| l as f64 * 1e-9),
            t.messages_read,
            t.reason
        )
    });
    Ok((rows.len(), header.len(), note))
}
