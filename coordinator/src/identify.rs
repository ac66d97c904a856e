//! `slipstream identify INPUT ...`: POD + N4SID on a recording or a CSV file
//! (paper §3, eqs. 22–29), with modal extraction, MAC against a reference and plots.
//!
//! The identification itself is `recordings::sysid`; this module turns a recording (or a CSV file) into
//! uniformly sampled input–output data, reads the reference modes, runs the identification and reports.
//!
//! **Sampling of a recording.** Sample k is the coupling step k at t_k = t0 + k·Δt (the time of
//! `structure/step/request` k):
//! - the inputs u_k are the loads of that request, held over [t_k, t_{k+1}] (zero-order hold);
//! - the outputs y_k are the nodal displacements at t_k, *before* those loads act: the beam state of the
//!   configure reply for k = 0, and of `structure/step/reply` k − 1 (which holds the state at
//!   t_{k−1} + Δt = t_k) for k ≥ 1.
//!
//! so that x_{k+1} = A·x_k + B·u_k, y_k = C·x_k holds without a direct feedthrough (D = 0). The state
//! after the last step has no load and is not used.
//!
//! Channel names: outputs `n<i>.x|y|z` (displacement of node i, position − undeformed position, body
//! frame, m); inputs `<source>.n<i>.fx|fy|fz|mx|my|mz` (N, N·m) for the body-frame loads of each source
//! (`perturbation`, `aero`, `propeller`), `<source>.local.n<i>.…` for node-local (follower) ones, summed
//! over the entries of one node. Default inputs: the perturbation components that are ever non-zero;
//! default outputs: every node's three displacements.

use anyhow::{anyhow, bail, Context, Result};
use recordings::sysid::{
    self, csv as sysid_csv, modal, IdData, Identification, IdentifyOptions, ModalOptions, Mode,
    N4sidOptions, PodOptions, PodRank, PodReference, ReferenceModes, StabilisationDiagram,
    StabilisationOptions, Weighting,
};
use recordings::Recording;
use schemas::v1;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::plots;

/// Flags of `slipstream identify`.
#[derive(clap::Args, Debug, Clone)]
pub struct IdentifyArgs {
    /// An MCAP recording (inputs default to the perturbation loads, outputs to the beam
    /// nodal displacements) or a CSV file whose first column is time `t` in seconds.
    pub input: PathBuf,
    /// Start of the window, s.
    #[arg(long)]
    pub start: Option<f64>,
    /// End of the window, s.
    #[arg(long)]
    pub end: Option<f64>,
    /// Input channels (comma-separated names). Recording: `perturbation.n32.fz`-style load components
    /// (`<source>.n<node>.fx|fy|fz|mx|my|mz`; default: the perturbation components that are ever
    /// non-zero). CSV: column names (required).
    #[arg(long, value_delimiter = ',')]
    pub inputs: Option<Vec<String>>,
    /// Output channels (comma-separated names). Recording: nodal displacements `n<node>.x|y|z`
    /// (default: every node). CSV: column names (default: every non-input column).
    #[arg(long, value_delimiter = ',')]
    pub outputs: Option<Vec<String>>,
    /// Decimate by this factor before identifying: the outputs low-passed (zero-phase 4th-order
    /// Butterworth at 0.8 of the new Nyquist frequency), the inputs averaged over each new step,
    /// 0.04 s of a 500 Hz record left out at each end. Keeps the rotors' harmonics (100–120 Hz
    /// in the X-HALE runs) out of a model of the aeroelastic modes (below 10 Hz). A decimated
    /// record has fewer samples: lower the order with it (the full X-HALE runs by 10 at order 8
    /// fit 87–96 % on the first POD coefficient; at order 18 some do not fit at all: with the
    /// step 0.06 s into 223 samples, B is ill-determined and the forced response runs to 1e8).
    #[arg(long, default_value_t = 1)]
    pub decimate: usize,
    /// Number of POD modes kept (POD about the window's first snapshot). Without --pod or --energy, a
    /// recording keeps 99 % of the energy and CSV outputs go to N4SID as they are.
    #[arg(long, conflicts_with = "energy")]
    pub pod: Option<usize>,
    /// Keep the POD modes that hold this fraction of the energy (e.g. 0.999).
    #[arg(long)]
    pub energy: Option<f64>,
    /// Model order (default 18); the modes are the physical poles with the largest columns of C·E,
    /// as many as the identified outputs (POD modes).
    #[arg(long, conflicts_with = "orders")]
    pub order: Option<usize>,
    /// Orders of a stabilisation diagram, e.g. 2..40; the modes are those stable at 5 or more orders.
    #[arg(long)]
    pub orders: Option<String>,
    /// Block-Hankel horizon (block rows; default max(⌈2n/l⌉, ⌈n/l⌉ + 1) for the largest order n and
    /// l identified outputs).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Reference modes: the JSON of `structure-node modal`.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Write the identification as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the stabilisation diagram, root locus, MAC matrix and POD fits here.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Weighting of the N4SID SVD step: n4sid, moesp or cva.
    #[arg(long, default_value = "moesp", value_parser = parse_weighting)]
    pub weighting: Weighting,
    /// Estimate a direct feedthrough D (default D = 0: displacements of a force-driven structure
    /// sampled with a zero-order hold have none).
    #[arg(long)]
    pub feedthrough: bool,
    /// Poles with a damping ratio at or below this are rejected. The default −0.01 keeps the modes of
    /// undamped structures (identified ζ scatter around 0 by round-off); 0 keeps decaying modes only;
    /// a flutter study needs the growing ones, e.g. −0.25. A growing pole (ζ < 0) counts only if
    /// the models of orders n ± 2 have it too (within 2 % in frequency and 0.02 in ζ).
    #[arg(long, default_value_t = -0.01, allow_hyphen_values = true)]
    pub zeta_min: f64,
    /// Poles with a damping ratio at or above this are rejected.
    #[arg(long, default_value_t = 0.25)]
    pub zeta_max: f64,
    /// Poles above this frequency (Hz) are rejected: the band of the modes of interest. With a
    /// negative --zeta-min below −0.01 (a flutter study: growing modes kept) it keeps out the
    /// spare poles a model puts in the noise or at a forced harmonic, e.g. the rotors' once per
    /// revolution (default: no limit).
    #[arg(long)]
    pub max_frequency: Option<f64>,
}

fn parse_weighting(s: &str) -> std::result::Result<Weighting, String> {
    match s.to_ascii_lowercase().as_str() {
        "n4sid" => Ok(Weighting::N4sid),
        "moesp" => Ok(Weighting::Moesp),
        "cva" => Ok(Weighting::Cva),
        other => Err(format!("`{other}`: use n4sid, moesp or cva")),
    }
}

/// Parse `A..B`, `A..=B` or `A-B` (inclusive).
pub fn parse_orders(s: &str) -> Result<(usize, usize)> {
    let (a, b) = if let Some((a, b)) = s.split_once("..=") {
        (a, b)
    } else if let Some((a, b)) = s.split_once("..") {
        (a, b)
    } else if let Some((a, b)) = s.split_once('-') {
        (a, b)
    } else {
        bail!("--orders {s}: expected a range such as 2..40");
    };
    let parse = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| anyhow!("--orders {s}: `{}` is not a whole number", v.trim()))
    };
    let (a, b) = (parse(a)?, parse(b)?);
    if a == 0 || a > b {
        bail!("--orders {s}: the range must run from 1 or more up to at least its start");
    }
    Ok((a, b))
}

/// Data read from the input file, before the time window.
pub struct Loaded {
    /// Uniformly sampled inputs and outputs.
    pub data: IdData,
    /// "mcap" or "csv".
    pub kind: &'static str,
    /// Number of beam nodes of a recording (`None` for CSV).
    pub nodes: Option<usize>,
}

/// Components of a nodal load, in channel order.
const LOAD_COMPONENTS: [&str; 6] = ["fx", "fy", "fz", "mx", "my", "mz"];
const AXES: [&str; 3] = ["x", "y", "z"];

/// A load channel: source, frame, node, component; ordered for a stable channel order.
#[derive(Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct LoadKey {
    source: String,
    local: bool,
    node: u32,
    component: usize,
}

impl LoadKey {
    fn name(&self) -> String {
        format!(
            "{}.{}n{}.{}",
            self.source,
            if self.local { "local." } else { "" },
            self.node,
            LOAD_COMPONENTS[self.component]
        )
    }
}

/// Is this file an MCAP recording (magic bytes `\x89MCAP`)?
fn is_mcap(path: &Path) -> Result<bool> {
    let mut f =
        std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut magic = [0u8; 5];
    let n = f.read(&mut magic).unwrap_or(0);
    Ok(n == 5 && &magic == b"\x89MCAP")
}

/// Read the input file: an MCAP recording or a CSV file, by content.
pub fn load(path: &Path, inputs: Option<&[String]>, outputs: Option<&[String]>) -> Result<Loaded> {
    if is_mcap(path)? {
        let (data, nodes) = load_recording(path, inputs, outputs)?;
        Ok(Loaded {
            data,
            kind: "mcap",
            nodes: Some(nodes),
        })
    } else {
        let data = sysid_csv::load_csv(path, inputs.unwrap_or(&[]), outputs)
            .with_context(|| format!("{}", path.display()))?;
        Ok(Loaded {
            data,
            kind: "csv",
            nodes: None,
        })
    }
}

/// The inputs (loads) and outputs (nodal displacements) of a recording, sampled as described in the
/// module documentation; also returns the number of beam nodes.
pub fn load_recording(
    path: &Path,
    inputs: Option<&[String]>,
    outputs: Option<&[String]>,
) -> Result<(IdData, usize)> {
    let p = path.display();
    // The beam's requests and replies only (a full X-HALE recording is 10–12 GB, mostly the
    // propeller's and the UVLM's fields).
    let rec = Recording::open_topics(path, |t| t.starts_with("structure/"))?;
    if let Some(t) = &rec.truncated {
        tracing::warn!(
            "{p}: the recording is cut short ({}); identifying from the {} messages read",
            t.reason,
            t.messages_read
        );
    }
    let configure: Vec<(u64, v1::ConfigureReply)> = rec.decode_all("structure/configure/reply")?;
    let Some((_, conf)) = configure.last() else {
        bail!("{p}: no structure/configure/reply: this is not a recording of a run with a structure node");
    };
    let initial = conf
        .outputs
        .as_ref()
        .and_then(|o| o.beam_state.as_ref())
        .ok_or_else(|| anyhow!("{p}: the structure's configure reply has no beam state"))?;
    let undeformed = if initial.undeformed_position.is_empty() {
        initial.position.clone()
    } else {
        initial.undeformed_position.clone()
    };
    if undeformed.is_empty() || undeformed.len() % 3 != 0 {
        bail!(
            "{p}: the structure's initial beam state has {} position values (3 per node expected)",
            undeformed.len()
        );
    }
    let nodes = undeformed.len() / 3;

    // Requests and replies by step (the last coupling iteration of a step wins).
    let mut requests: BTreeMap<u64, (f64, v1::StepRequest)> = BTreeMap::new();
    for (time, r) in rec.decode_all::<v1::StepRequest>("structure/step/request")? {
        requests.insert(r.step, (time as f64 * 1e-9, r));
    }
    let mut states: HashMap<u64, Vec<f64>> = HashMap::new();
    for (_, r) in rec.decode_all::<v1::StepReply>("structure/step/reply")? {
        if let Some(bs) = r.outputs.as_ref().and_then(|o| o.beam_state.as_ref()) {
            // The reply of step k holds the state at t_{k+1}: it is sample k + 1.
            states.insert(r.step + 1, bs.position.clone());
        }
    }
    if !initial.position.is_empty() {
        states.insert(0, initial.position.clone());
    }
    let first = requests
        .keys()
        .next()
        .copied()
        .ok_or_else(|| anyhow!("{p}: no structure/step/request: the run took no step"))?;

    let mut times = Vec::new();
    let mut ys: Vec<Vec<f64>> = Vec::new();
    let mut loads: Vec<HashMap<LoadKey, f64>> = Vec::new();
    let mut k = first;
    while let (Some((t, req)), Some(pos)) = (requests.get(&k), states.get(&k)) {
        if pos.len() != undeformed.len() {
            bail!(
                "{p}: the beam state at step {k} has {} position values, the initial one {}",
                pos.len(),
                undeformed.len()
            );
        }
        times.push(*t);
        ys.push(pos.iter().zip(&undeformed).map(|(a, b)| a - b).collect());
        let mut sample: HashMap<LoadKey, f64> = HashMap::new();
        for nl in req.inputs.iter().flat_map(|i| &i.loads) {
            let local = nl.frame == v1::Frame::NodeLocal as i32;
            for (e, &node) in nl.node.iter().enumerate() {
                let f = nl.force.get(3 * e..3 * e + 3).unwrap_or(&[0.0; 3]);
                let m = nl.moment.get(3 * e..3 * e + 3).unwrap_or(&[0.0; 3]);
                for (c, v) in f.iter().chain(m).enumerate() {
                    let key = LoadKey {
                        source: nl.source.clone(),
                        local,
                        node,
                        component: c,
                    };
                    *sample.entry(key).or_insert(0.0) += v;
                }
            }
        }
        loads.push(sample);
        k += 1;
    }
    if times.len() < 2 {
        bail!(
            "{p}: {} sample(s) with both a step request and the beam state before it: too few to identify",
            times.len()
        );
    }

    // Every load channel of the recording, in a stable order.
    let mut all: Vec<LoadKey> = loads
        .iter()
        .flat_map(|s| s.keys().cloned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    all.sort();
    let input_keys: Vec<LoadKey> = match inputs {
        Some(names) => {
            let by_name: HashMap<String, &LoadKey> = all.iter().map(|k| (k.name(), k)).collect();
            names
                .iter()
                .map(|n| {
                    by_name.get(n).map(|k| (*k).clone()).ok_or_else(|| {
                        anyhow!(
                            "{p}: unknown input `{n}`; the recording's load channels are: {}",
                            list_names(all.iter().map(LoadKey::name))
                        )
                    })
                })
                .collect::<Result<_>>()?
        }
        None => {
            let keys: Vec<LoadKey> = all
                .iter()
                .filter(|k| k.source == "perturbation")
                .filter(|k| loads.iter().any(|s| s.get(*k).is_some_and(|v| *v != 0.0)))
                .cloned()
                .collect();
            if keys.is_empty() {
                bail!(
                    "{p}: no input: the recording has no non-zero perturbation load (add [[perturbation]] \
                     loads to the case, or name load channels with --inputs; the recording has: {})",
                    list_names(all.iter().map(LoadKey::name))
                );
            }
            keys
        }
    };
    let input_names: Vec<String> = input_keys.iter().map(LoadKey::name).collect();
    let u: Vec<Vec<f64>> = loads
        .iter()
        .map(|s| {
            input_keys
                .iter()
                .map(|k| s.get(k).copied().unwrap_or(0.0))
                .collect()
        })
        .collect();

    let all_outputs: Vec<String> = (0..nodes)
        .flat_map(|i| AXES.iter().map(move |a| format!("n{i}.{a}")))
        .collect();
    let (output_names, y) = match outputs {
        None => (all_outputs, ys),
        Some(names) => {
            let index: HashMap<&str, usize> = all_outputs
                .iter()
                .enumerate()
                .map(|(c, n)| (n.as_str(), c))
                .collect();
            let cols: Vec<usize> = names
                .iter()
                .map(|n| {
                    index.get(n.as_str()).copied().ok_or_else(|| {
                        anyhow!(
                            "{p}: unknown output `{n}`; the outputs are the nodal displacements n0.x, n0.y, n0.z \
                             … n{}.z ({nodes} nodes)",
                            nodes - 1
                        )
                    })
                })
                .collect::<Result<_>>()?;
            let y = ys
                .iter()
                .map(|row| cols.iter().map(|&c| row[c]).collect())
                .collect();
            (names.to_vec(), y)
        }
    };
    let data = IdData::from_times(&times, input_names, u, output_names, y)
        .with_context(|| format!("{p}"))?;
    Ok((data, nodes))
}

/// A comma-separated list of names, cut after 24.
fn list_names(names: impl Iterator<Item = String>) -> String {
    let v: Vec<String> = names.collect();
    if v.is_empty() {
        return "(none)".into();
    }
    if v.len() <= 24 {
        v.join(", ")
    } else {
        format!("{}, … ({} more)", v[..24].join(", "), v.len() - 24)
    }
}

/// Index of a nodal-displacement channel name `n<i>.x|y|z` in the node-major flattening.
fn nodal_index(name: &str) -> Option<usize> {
    let rest = name.strip_prefix('n')?;
    let (node, axis) = rest.split_once('.')?;
    let node: usize = node.parse().ok()?;
    let a = AXES.iter().position(|x| *x == axis)?;
    Some(3 * node + a)
}

/// Reference modes for the data's output channels from a modal JSON report of structure-node (the
/// `linear-modal` report with `nodes` and `shape.displacement`, or the `strain-based` one with
/// `displacement` per mode). `nodes` is the recording's node count (`None` for CSV data, whose outputs
/// must then be named `n<i>.x|y|z`).
pub fn load_reference(
    path: &Path,
    nodes: Option<usize>,
    output_names: &[String],
) -> Result<ReferenceModes> {
    let p = path.display();
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {p}"))?;
    let mut v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{p}: not JSON"))?;
    // The strain-based report: no `nodes`, `displacement` directly in each mode. Bring it to the
    // linear report's layout.
    if let Some(modes) = v.get_mut("modes").and_then(|m| m.as_array_mut()) {
        for m in modes.iter_mut() {
            if m.get("shape").is_none() {
                if let Some(d) = m.get("displacement").cloned() {
                    m["shape"] = serde_json::json!({ "displacement": d });
                }
            }
        }
    }
    let report_nodes = v.get("nodes").and_then(|n| n.as_u64()).or_else(|| {
        v["modes"][0]["shape"]["displacement"]
            .as_array()
            .map(|a| a.len() as u64)
    });
    if v.get("nodes").is_none() {
        if let Some(n) = report_nodes {
            v["nodes"] = n.into();
        }
    }
    let nodes = nodes
        .or(report_nodes.map(|n| n as usize))
        .ok_or_else(|| anyhow!("{p}: the reference has no modes"))?;
    let full = ReferenceModes::from_modal_json(&v.to_string(), nodes)
        .with_context(|| format!("--reference {p}"))?;
    let idx: Vec<usize> = output_names
        .iter()
        .map(|n| {
            nodal_index(n).filter(|&i| i < 3 * nodes).ok_or_else(|| {
                anyhow!(
                    "--reference {p}: output `{n}` is not a nodal displacement n<i>.x|y|z of the reference's \
                     {nodes} nodes, so the reference shapes cannot be compared with the identified ones"
                )
            })
        })
        .collect::<Result<_>>()?;
    Ok(ReferenceModes {
        frequencies_hz: full.frequencies_hz.clone(),
        shapes: full
            .shapes
            .iter()
            .map(|s| idx.iter().map(|&i| s[i]).collect())
            .collect(),
    })
}

/// The JSON written by `--json`.
#[derive(Serialize)]
struct Report<'a> {
    /// The input file.
    input: String,
    /// "mcap" or "csv".
    source: &'static str,
    /// Time of the first and last sample used, s.
    window: [f64; 2],
    /// The reported modes: the column-norm selection at one order, or the stable modes of the
    /// stabilisation diagram with `--orders`.
    modes: &'a [Mode],
    /// The reference file, when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    reference: Option<String>,
    /// Reference frequencies, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    reference_frequencies_hz: Option<&'a [f64]>,
    /// MAC of every reported mode (rows) against every reference mode (columns).
    #[serde(skip_serializing_if = "Option::is_none")]
    mac_matrix: Option<Vec<Vec<f64>>>,
    /// The identification at the (largest) order: POD, model, all poles, fits, warnings.
    identification: &'a Identification,
    /// The stabilisation diagram (with `--orders`).
    #[serde(skip_serializing_if = "Option::is_none")]
    stabilisation: Option<&'a StabilisationDiagram>,
}

/// Run `slipstream identify`.
pub fn run(args: &IdentifyArgs) -> Result<()> {
    let input = &args.input;
    let p = input.display().to_string();
    let loaded = load(input, args.inputs.as_deref(), args.outputs.as_deref())?;
    let data = if args.start.is_some() || args.end.is_some() {
        loaded
            .data
            .window(args.start, args.end)
            .with_context(|| format!("{p}: --start/--end"))?
    } else {
        loaded.data.clone()
    };
    let data = data
        .decimate(args.decimate)
        .with_context(|| format!("{p}: --decimate {}", args.decimate))?;
    let reference = match &args.reference {
        Some(r) => Some(load_reference(r, loaded.nodes, &data.output_names)?),
        None => None,
    };

    // POD: always for a recording (nodal displacements), for CSV data only when asked.
    let rank = match (args.pod, args.energy) {
        (Some(p), _) => Some(PodRank::Modes(p)),
        (None, Some(e)) => Some(PodRank::Energy(e)),
        (None, None) if loaded.kind == "mcap" => Some(PodRank::Energy(0.99)),
        (None, None) => None,
    };
    let pod = rank.map(|rank| PodOptions {
        reference: PodReference::First,
        rank,
        ..Default::default()
    });
    let (orders, single) = match (&args.orders, args.order) {
        (Some(s), _) => (Some(parse_orders(s)?), false),
        (None, Some(n)) => ((n > 0).then_some((2.min(n), n)), true),
        (None, None) => (Some((2, N4sidOptions::default().order)), true),
    };
    let (lo, hi) = orders.ok_or_else(|| anyhow!("--order 0: the order must be at least 1"))?;
    let opts = IdentifyOptions {
        pod,
        n4sid: N4sidOptions {
            order: hi,
            horizon: args.horizon,
            weighting: args.weighting,
            feedthrough: args.feedthrough,
            ..Default::default()
        },
        modal: ModalOptions {
            zeta_min: args.zeta_min,
            zeta_max: args.zeta_max,
            max_modes: None,
            max_frequency_hz: args.max_frequency,
        },
    };
    let id = sysid::identify(&data, &opts, reference.as_ref()).with_context(|| p.clone())?;
    // The stabilisation diagram: the result with --orders, a plot with --order and --plots.
    let stab = if !single || args.plots.is_some() {
        Some(
            sysid::stabilisation(
                &data,
                lo..=hi,
                &opts,
                &StabilisationOptions::default(),
                reference.as_ref(),
            )
            .with_context(|| p.clone())?,
        )
    } else {
        None
    };
    let modes: &[Mode] = match (&stab, single) {
        (Some(s), false) => &s.modes,
        _ => &id.modes,
    };
    let mac_matrix = reference.as_ref().map(|r| {
        modes
            .iter()
            .map(|m| r.shapes.iter().map(|s| modal::mac(&m.shape, s)).collect())
            .collect::<Vec<Vec<f64>>>()
    });

    print_summary(&p, &data, &id, stab.as_ref(), single, modes);
    // Warnings (POD energy rule, dependent inputs, too few physical poles) are logged by the library
    // as they arise and kept in the JSON.

    if let Some(out) = &args.json {
        let report = Report {
            input: p.clone(),
            source: loaded.kind,
            window: [data.t0, data.time(data.len() - 1)],
            modes,
            reference: args.reference.as_ref().map(|r| r.display().to_string()),
            reference_frequencies_hz: reference.as_ref().map(|r| r.frequencies_hz.as_slice()),
            mac_matrix: mac_matrix.clone(),
            identification: &id,
            stabilisation: if single { None } else { stab.as_ref() },
        };
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
        eprintln!("slipstream: wrote {}", out.display());
    }
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let mut written = Vec::new();
        if let Some(s) = &stab {
            let f = dir.join("stabilisation.svg");
            plots::stabilisation(&f, s, modes)?;
            written.push(f);
        }
        let f = dir.join("root-locus.svg");
        plots::root_locus(&f, &id.poles, modes)?;
        written.push(f);
        if let (Some(mac), Some(r)) = (&mac_matrix, &reference) {
            let f = dir.join("mac.svg");
            let fi: Vec<f64> = modes.iter().map(|m| m.frequency_hz).collect();
            plots::mac_matrix(&f, mac, &fi, &r.frequencies_hz)?;
            written.push(f);
        }
        let f = dir.join("fits.svg");
        let rows = |m: &dyn Fn(usize, usize) -> f64, r: usize, n: usize| -> Vec<Vec<f64>> {
            (0..r).map(|a| (0..n).map(|k| m(a, k)).collect()).collect()
        };
        let (l, n) = (id.measured.nrows(), id.measured.ncols());
        let measured = rows(&|a, k| id.measured[(a, k)], l, n);
        let simulated = rows(&|a, k| id.simulated[(a, k)], l, n);
        let names: Vec<String> = id.fits.iter().map(|f| f.name.clone()).collect();
        let nrmse: Vec<f64> = id.fits.iter().map(|f| f.nrmse).collect();
        plots::fits(&f, data.t0, data.dt, &measured, &simulated, &names, &nrmse)?;
        written.push(f);
        for f in written {
            eprintln!("slipstream: wrote {}", f.display());
        }
    }
    Ok(())
}

fn print_summary(
    p: &str,
    data: &IdData,
    id: &Identification,
    stab: Option<&StabilisationDiagram>,
    single: bool,
    modes: &[Mode],
) {
    println!(
        "{p}: {} samples, dt = {} s, t = {} .. {} s; {} input(s): {}; {} output(s)",
        data.len(),
        data.dt,
        data.t0,
        data.time(data.len() - 1),
        data.n_inputs(),
        list_names(data.input_names.iter().cloned()),
        data.n_outputs()
    );
    if let Some(pod) = &id.pod {
        let energy: Vec<String> = pod
            .cumulative_energy
            .iter()
            .take(pod.rank.max(1) + 2)
            .map(|e| format!("{e:.6}"))
            .collect();
        println!(
            "POD: {} mode(s) kept; cumulative energy {}",
            pod.rank,
            energy.join(", ")
        );
    }
    match (single, stab) {
        (false, Some(s)) => println!(
            "N4SID ({:?}): stabilisation over orders {}..={}, horizon {}; {} stable mode(s)",
            id.weighting,
            s.orders.first().map_or(0, |o| o.order),
            s.orders.last().map_or(0, |o| o.order),
            s.horizon,
            modes.len()
        ),
        _ => println!(
            "N4SID ({:?}): order {}, horizon {}; {} mode(s) selected by the norm of the columns of C·E",
            id.weighting,
            id.order,
            id.horizon,
            modes.len()
        ),
    }
    let has_ref = modes.iter().any(|m| m.mac.is_some());
    if has_ref {
        println!(
            "{:>4} {:>11} {:>12} {:>10} {:>11} {:>10} {:>9}",
            "mode", "f (Hz)", "zeta", "|C·E|", "ref f (Hz)", "error %", "MAC"
        );
    } else {
        println!(
            "{:>4} {:>11} {:>12} {:>10}",
            "mode", "f (Hz)", "zeta", "|C·E|"
        );
    }
    for (q, m) in modes.iter().enumerate() {
        print!(
            "{:>4} {:>11.5} {:>12.4e} {:>10.3e}",
            q + 1,
            m.frequency_hz,
            m.damping_ratio,
            m.output_norm
        );
        if let (Some(f), Some(e), Some(mac)) = (m.reference_frequency_hz, m.frequency_error, m.mac)
        {
            print!(" {:>11.5} {:>+10.2e} {:>9.6}", f, 100.0 * e, mac);
        }
        println!();
    }
    let fits: Vec<String> = id
        .fits
        .iter()
        .map(|f| format!("{} {:.2} %", f.name, f.fit_percent))
        .collect();
    println!("fit (100·(1 − NRMSE)): {}", fits.join(", "));
    if !id.fits_without.is_empty() {
        let poles: Vec<String> = id
            .fits_without
            .iter()
            .map(|(f, z)| format!("{f:.2} Hz (zeta {z:+.4})"))
            .collect();
        println!(
            "the fits simulate the model without its growing poles that are not modes: {}",
            poles.join(", ")
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_and_nodal_names_parse() {
        assert_eq!(parse_orders("2..40").unwrap(), (2, 40));
        assert_eq!(parse_orders("4..=9").unwrap(), (4, 9));
        assert_eq!(parse_orders("3-5").unwrap(), (3, 5));
        assert!(parse_orders("9..4").is_err());
        assert!(parse_orders("0..4").is_err());
        assert!(parse_orders("x").is_err());
        assert_eq!(nodal_index("n0.x"), Some(0));
        assert_eq!(nodal_index("n17.z"), Some(53));
        assert_eq!(nodal_index("n17.w"), None);
        assert_eq!(nodal_index("q1"), None);
    }

    /// The strain-based model's modal JSON (no `nodes`, `displacement` per mode) is read like the linear
    /// one, the shapes are picked for the named outputs, and a node-count mismatch or a non-nodal
    /// output is an error naming it.
    #[test]
    fn strain_based_reference_is_read_and_subset() {
        let dir =
            std::env::temp_dir().join(format!("slipstream-identify-ref-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("strain.json");
        std::fs::write(
            &p,
            r#"{"model":"strain-based","about":"undeformed","normalisation":"mass","modes":[
                {"frequency_hz":2.0,"omega_rad_s":12.566,"type":"bending","energy":[0,0,1,0],
                 "displacement":[[0,0,0],[0.1,0.2,0.3]],"rotation":[[0,0,0],[0,0,0]]}]}"#,
        )
        .unwrap();
        let names = vec!["n1.z".to_string(), "n1.x".to_string()];
        let r = load_reference(&p, Some(2), &names).unwrap();
        assert_eq!(r.frequencies_hz, vec![2.0]);
        assert_eq!(r.shapes[0], vec![0.3, 0.1]);
        let r = load_reference(&p, None, &names).unwrap();
        assert_eq!(r.shapes[0], vec![0.3, 0.1]);
        let e = format!("{:#}", load_reference(&p, Some(3), &names).unwrap_err());
        assert!(e.contains("for 2 nodes") && e.contains("3 nodes"), "{e}");
        let e = format!(
            "{:#}",
            load_reference(&p, Some(2), &["q1".into()]).unwrap_err()
        );
        assert!(e.contains("`q1` is not a nodal displacement"), "{e}");
        let e = format!(
            "{:#}",
            load_reference(&p, Some(2), &["n2.x".into()]).unwrap_err()
        );
        assert!(e.contains("`n2.x`"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
