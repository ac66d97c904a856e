//! `slipstream info FILE`: what a recording holds.

use anyhow::Result;
use recordings::MessageStream;
use std::collections::BTreeMap;
use std::path::Path;

/// Per-channel statistics.
#[derive(Debug, Default, serde::Serialize)]
pub struct ChannelStats {
    pub topic: String,
    pub schema: String,
    pub messages: u64,
    pub bytes: u64,
    pub first_time_s: f64,
    pub last_time_s: f64,
    /// Messages per simulated second.
    pub rate_hz: f64,
}

#[derive(Debug, serde::Serialize)]
pub struct Info {
    pub path: String,
    pub file_bytes: u64,
    pub messages: u64,
    pub start_time_s: f64,
    pub end_time_s: f64,
    pub run_id: Option<String>,
    pub protocol_version: Option<String>,
    /// Commit of the coordinator binary that made the run (recordings since 2026-12-21).
    pub coordinator_commit: Option<String>,
    /// role → model.
    pub nodes: BTreeMap<String, NodeInfo>,
    pub channels: Vec<ChannelStats>,
    /// role → steps at which a state checkpoint is recorded.
    pub checkpoints: BTreeMap<String, Vec<u64>>,
    pub attachments: Vec<String>,
    /// role → wall-clock time the node reported for its steps (`diagnostics.wall_time_s`).
    pub step_times: BTreeMap<String, StepTimes>,
    /// The static trim before step 0 (the `slipstream.trim` record), when the run had one.
    pub trim: Option<BTreeMap<String, String>>,
    pub truncated: Option<String>,
}

/// Wall-clock seconds a node spent on its steps, as it reported them.
#[derive(Debug, serde::Serialize)]
pub struct StepTimes {
    pub steps: usize,
    pub median_s: f64,
    pub mean_s: f64,
    pub total_s: f64,
}

impl StepTimes {
    fn of(mut t: Vec<f64>) -> Option<StepTimes> {
        if t.is_empty() {
            return None;
        }
        t.sort_by(f64::total_cmp);
        let n = t.len();
        let median_s = if n % 2 == 1 {
            t[n / 2]
        } else {
            0.5 * (t[n / 2 - 1] + t[n / 2])
        };
        let total_s: f64 = t.iter().sum();
        Some(StepTimes {
            steps: n,
            median_s,
            mean_s: total_s / n as f64,
            total_s,
        })
    }
}

#[derive(Debug, serde::Serialize)]
pub struct NodeInfo {
    pub model: String,
    pub version: String,
    pub host: String,
}

/// Read `path` message by message (a full X-HALE recording is 10–12 GB): per channel its
/// counts and time span; step replies' wall times and checkpoints' steps as they come.
pub fn info(path: &Path) -> Result<Info> {
    let mut stream = MessageStream::open(path, |_| true)?;
    let mut stats: BTreeMap<u16, ChannelStats> = BTreeMap::new();
    let mut checkpoints: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    let mut wall_times: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let (mut messages, mut start, mut end) = (0u64, f64::INFINITY, 0.0f64);
    while let Some(m) = stream.next_message()? {
        let topic = stream.topic(&m);
        let time = m.log_time as f64 * 1e-9;
        let s = stats.entry(m.channel).or_insert_with(|| ChannelStats {
            topic: topic.to_string(),
            schema: stream
                .channels
                .get(&m.channel)
                .map(|c| c.schema.clone())
                .unwrap_or_default(),
            first_time_s: time,
            ..Default::default()
        });
        s.messages += 1;
        s.bytes += m.data.len() as u64;
        s.last_time_s = time;
        messages += 1;
        start = start.min(time);
        end = end.max(time);
        if let Some(role) = topic.strip_suffix("/save/reply") {
            if let Ok(ack) = <schemas::v1::Ack as prost::Message>::decode(m.data.as_slice()) {
                if let Some(snap) = ack.snapshot {
                    checkpoints.entry(role.into()).or_default().push(snap.step);
                }
            }
        } else if let Some(role) = topic.strip_suffix("/step/reply") {
            if let Ok(r) = <schemas::v1::StepReply as prost::Message>::decode(m.data.as_slice()) {
                if let Some(d) = r.diagnostics {
                    wall_times
                        .entry(role.into())
                        .or_default()
                        .push(d.wall_time_s);
                }
            }
        }
    }
    let rec = stream.into_recording(Vec::new());
    for s in stats.values_mut() {
        let span = s.last_time_s - s.first_time_s;
        s.rate_hz = if span > 0.0 {
            (s.messages.saturating_sub(1)) as f64 / span
        } else {
            0.0
        };
    }
    let meta = rec.metadata_named(recordings::RUN_METADATA);
    let mut nodes = BTreeMap::new();
    if let Some(meta) = meta {
        for (k, v) in meta {
            if let Some(role) = k
                .strip_prefix("node.")
                .and_then(|r| r.strip_suffix(".model"))
            {
                let get = |f: &str| {
                    meta.get(&format!("node.{role}.{f}"))
                        .cloned()
                        .unwrap_or_default()
                };
                nodes.insert(
                    role.to_string(),
                    NodeInfo {
                        model: v.clone(),
                        version: get("version"),
                        host: get("host"),
                    },
                );
            }
        }
    }
    let step_times = wall_times
        .into_iter()
        .filter_map(|(role, t)| StepTimes::of(t).map(|st| (role, st)))
        .collect();
    Ok(Info {
        path: path.display().to_string(),
        file_bytes: rec.file_size,
        messages,
        start_time_s: start.min(f64::MAX),
        end_time_s: end,
        run_id: meta.and_then(|m| m.get("run_id").cloned()),
        protocol_version: meta.and_then(|m| m.get("protocol_version").cloned()),
        coordinator_commit: meta.and_then(|m| m.get("coordinator_commit").cloned()),
        nodes,
        channels: stats.into_values().collect(),
        checkpoints,
        attachments: rec.attachments.iter().map(|a| a.0.clone()).collect(),
        step_times,
        trim: rec.metadata_named(recordings::TRIM_METADATA).cloned(),
        truncated: rec.truncated.as_ref().map(|t| {
            format!(
                "read {} messages up to t = {} s, then: {}",
                t.messages_read,
                t.last_log_time.map_or(0.0, |l| l as f64 * 1e-9),
                t.reason
            )
        }),
    })
}

pub fn print(info: &Info) {
    println!(
        "recording  {} ({:.1} kB)",
        info.path,
        info.file_bytes as f64 / 1e3
    );
    if let Some(run) = &info.run_id {
        println!("run        {run}");
    }
    if let Some(v) = &info.protocol_version {
        println!("protocol   {v}");
    }
    if let Some(c) = &info.coordinator_commit {
        println!("commit     {c} (the slipstream binary that ran it)");
    }
    println!(
        "time       {:.6} s .. {:.6} s ({} messages)",
        if info.messages > 0 {
            info.start_time_s
        } else {
            0.0
        },
        info.end_time_s,
        info.messages
    );
    for (role, n) in &info.nodes {
        println!(
            "node       {role:<10} model {:<14} version {:<8} host {}",
            n.model, n.version, n.host
        );
    }
    for (role, t) in &info.step_times {
        println!(
            "step time  {role:<10} median {:>10.3} ms, mean {:>10.3} ms, total {:>9.2} s over {} steps",
            t.median_s * 1e3,
            t.mean_s * 1e3,
            t.total_s,
            t.steps
        );
    }
    if let Some(t) = &info.trim {
        let get = |k: &str| t.get(k).map_or("?", |v| v.as_str());
        println!(
            "trim       {} iterations ({}converged, {} s): largest deflection {} m (node {}), rotation {} rad (node {})",
            get("iterations"),
            if get("converged") == "true" { "" } else { "NOT " },
            get("wall_s"),
            get("largest_deflection_m"),
            get("largest_deflection_node"),
            get("largest_rotation_rad"),
            get("largest_rotation_node")
        );
    }
    println!(
        "{:<28} {:<32} {:>8} {:>12} {:>10}",
        "channel", "schema", "messages", "bytes", "rate (Hz)"
    );
    for c in &info.channels {
        println!(
            "{:<28} {:<32} {:>8} {:>12} {:>10.2}",
            c.topic, c.schema, c.messages, c.bytes, c.rate_hz
        );
    }
    for (role, steps) in &info.checkpoints {
        println!("checkpoints {role}: {} (steps {:?})", steps.len(), steps);
    }
    if !info.attachments.is_empty() {
        println!("attachments {}", info.attachments.join(", "));
    }
    if let Some(t) = &info.truncated {
        println!("TRUNCATED  {t}");
    }
}
