//! `slipstream study STUDY.toml --out DIR`: a matrix of coupled runs — flight conditions
//! (speed, RPM, time step) × propeller modellings (thrust only, aero, aero + gyroscopic) —
//! each run recorded and identified, and one report (`DIR/report.md` with SVG plots) comparing
//! them, as the paper's §4.3–4.5.
//!
//! A study file names a base case and says what each run changes in it:
//!
//! ```toml
//! [study]
//! base = "xhale-coupled.toml"
//! probe_node = 32               # the wing tip of the histories
//! mirror_node = 64              # optional: the other tip (symmetric/antisymmetric decay)
//! identify = { start = 1.5, pod = 4, order = 18 }
//!
//! [[condition]]
//! name = "u13-6000"
//! speed = 13.0                 # free stream [speed, 0, 0]
//! rpm = 6000.0                 # every propeller's `rpm`
//! dt = 0.002
//!
//! [[modelling]]
//! name = "thrust-only"
//! replace."nodes.propeller" = { model = "thrust-only", config = { ... } }
//!
//! [[modelling]]
//! name = "aero"
//! set = { "nodes.propeller.config.gyroscopic" = false }
//!
//! [preset.coarse]              # `--preset coarse`: applied to every run
//! description = "..."
//! set = { "nodes.aero.config.uvlm.wake_rows" = 40 }
//!
//! [preset.coarse-short]        # starts from `coarse`; its own values take precedence
//! extends = "coarse"
//! description = "..."
//! set = { "run.t_end" = 2.0 }
//! ```
//!
//! `set` keys are dotted paths into the case; a `*` component applies to every element of an
//! array (`nodes.propeller.config.propellers.*.rpm`). Runs already identified in DIR are kept
//! unless `--force`: a long study can be stopped and continued.

mod history;
mod report;

use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub use history::{history, kept_history, History};

/// The study file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    pub study: StudySettings,
    /// Flight conditions.
    #[serde(default)]
    pub condition: Vec<Condition>,
    /// Propeller modellings (or any other node swap).
    #[serde(default)]
    pub modelling: Vec<Modelling>,
    /// Named sets of changes applied to every run with `--preset NAME`.
    #[serde(default)]
    pub preset: BTreeMap<String, Preset>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySettings {
    /// The base case, relative to the study file.
    pub base: String,
    /// Overrides the base case's `[run] t_end`.
    #[serde(default)]
    pub t_end: Option<f64>,
    /// Runs at a time (default: 1; each run's nodes share the machine's cores).
    #[serde(default = "one")]
    pub parallel: usize,
    /// Beam node whose vertical displacement and twist the report plots (the wing tip).
    pub probe_node: u32,
    /// The other wing's tip: the report then also gives the decay of the symmetric and
    /// antisymmetric tip motion, (z_probe ± z_mirror)/2. The clamped X-HALE's wings meet only
    /// through the air, so its first mode comes as a nearly degenerate symmetric/antisymmetric
    /// pair; perturbing one tip excites both, and that tip alone shows their beat.
    #[serde(default)]
    pub mirror_node: Option<u32>,
    /// Identification of every run (`slipstream identify`).
    pub identify: IdentifySettings,
    /// The modelling the others are compared with in the history plots (default: the first).
    #[serde(default)]
    pub reference_modelling: Option<String>,
}

fn one() -> usize {
    1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifySettings {
    /// First sample time, s (after the perturbation).
    pub start: f64,
    /// POD modes.
    pub pod: usize,
    /// N4SID order.
    pub order: usize,
    /// Decimation factor (`slipstream identify --decimate`; 1: none).
    #[serde(default = "one")]
    pub decimate: usize,
    /// Poles at or below this damping ratio are rejected (`slipstream identify --zeta-min`).
    /// The default −0.25 (−ζ_max) keeps growing modes: a flutter study must see them (the
    /// identify command's −0.01, for undamped structures, rejected the growing 0.61 Hz mode,
    /// ζ = −0.060, of the quick u15.5-6000.aero run of 2026-12-21).
    #[serde(default = "minus_zeta_max")]
    pub zeta_min: f64,
    /// Poles above this frequency (Hz) are rejected (`slipstream identify --max-frequency`):
    /// with growing poles admitted, the band keeps a model's spare poles at forced harmonics
    /// or in the noise out of the modes (default: no limit).
    #[serde(default)]
    pub max_frequency_hz: Option<f64>,
}

fn minus_zeta_max() -> f64 {
    -0.25
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    pub name: String,
    /// Flight speed, m/s: the free stream [speed, 0, 0] (body x aft).
    pub speed: f64,
    /// Propeller speed, rev/min, set on every propeller that has an `rpm`.
    #[serde(default)]
    pub rpm: Option<f64>,
    /// Coupling time step, s.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Values set, by dotted path, in this condition's runs (after the speed, RPM and time
    /// step; a modelling's and a preset's settings come after it).
    #[serde(default)]
    pub set: toml::Table,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Modelling {
    pub name: String,
    /// Whole tables replaced, by dotted path (e.g. "nodes.propeller").
    #[serde(default)]
    pub replace: toml::Table,
    /// Values set, by dotted path.
    #[serde(default)]
    pub set: toml::Table,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// What the preset changes and why (quoted in the report).
    pub description: String,
    /// Another preset this one starts from: its `set`, its modellings' `set` and its `identify`,
    /// each value of this one's taking precedence (resolved when the study file is read).
    #[serde(default)]
    pub extends: Option<String>,
    #[serde(default)]
    pub set: toml::Table,
    /// Values set only in the runs of one modelling (e.g. a setting only its model has):
    /// `[preset.NAME.modelling.MODELLING] set = { ... }`.
    #[serde(default)]
    pub modelling: BTreeMap<String, PresetPart>,
    /// Replaces `[study] identify` (a preset that moves the perturbation moves the window).
    #[serde(default)]
    pub identify: Option<IdentifySettings>,
}

/// The presets with every `extends` resolved: a preset's values laid over its parent's.
fn resolve_extends(presets: &BTreeMap<String, Preset>) -> Result<BTreeMap<String, Preset>> {
    fn resolved(
        name: &str,
        presets: &BTreeMap<String, Preset>,
        seen: &mut Vec<String>,
    ) -> Result<Preset> {
        let p = &presets[name];
        let Some(parent) = &p.extends else {
            return Ok(p.clone());
        };
        if seen.iter().any(|n| n == name) {
            bail!(
                "[preset.{name}] extends itself (through {})",
                seen.join(" -> ")
            );
        }
        if !presets.contains_key(parent) {
            bail!("[preset.{name}] extends `{parent}`, which the study does not have");
        }
        seen.push(name.to_string());
        let mut out = resolved(parent, presets, seen)?;
        out.description = p.description.clone();
        out.extends = None;
        out.set.extend(p.set.clone());
        for (m, part) in &p.modelling {
            out.modelling
                .entry(m.clone())
                .or_insert_with(|| PresetPart {
                    set: toml::Table::new(),
                })
                .set
                .extend(part.set.clone());
        }
        if p.identify.is_some() {
            out.identify = p.identify.clone();
        }
        Ok(out)
    }
    presets
        .keys()
        .map(|name| Ok((name.clone(), resolved(name, presets, &mut Vec::new())?)))
        .collect()
}

/// The part of a preset that applies to one modelling.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetPart {
    #[serde(default)]
    pub set: toml::Table,
}

/// One run of the matrix.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    pub name: String,
    pub condition: Condition,
    pub modelling: String,
    pub case_text: String,
    pub t0: f64,
    pub t_end: f64,
    /// Coupling time step of the run, s.
    pub dt: f64,
    /// Start of the case's first perturbation, s.
    pub perturbation_start: Option<f64>,
    /// The structure's settling phase, (until, β) in s (`nodes.structure.config.settling`).
    pub settling: Option<(f64, f64)>,
}

impl StudyFile {
    pub fn read(path: &Path) -> Result<StudyFile> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read study file {}", path.display()))?;
        let s: StudyFile = toml::from_str(&text).map_err(|e| {
            let (line, col) = e
                .span()
                .map_or((0, 0), |sp| crate::case::line_col(&text, sp.start));
            anyhow::anyhow!(
                "{}:{line}:{col}: {}",
                path.display(),
                e.message().trim_end()
            )
        })?;
        if s.condition.is_empty() || s.modelling.is_empty() {
            bail!(
                "{}: a study needs at least one [[condition]] and one [[modelling]]",
                path.display()
            );
        }
        let mut names: Vec<&str> = s.condition.iter().map(|c| c.name.as_str()).collect();
        names.extend(s.modelling.iter().map(|m| m.name.as_str()));
        for n in &names {
            if n.is_empty()
                || !n
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            {
                bail!(
                    "{}: name `{n}` must be non-empty letters, digits, '-', '_' or '.'",
                    path.display()
                );
            }
        }
        if s.study.parallel == 0 {
            bail!("{}: [study] parallel must be at least 1", path.display());
        }
        let mut s = s;
        s.preset =
            resolve_extends(&s.preset).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        for (name, p) in &s.preset {
            if let Some(n) = p
                .modelling
                .keys()
                .find(|n| !s.modelling.iter().any(|m| &m.name == *n))
            {
                bail!(
                    "{}: [preset.{name}] names modelling `{n}`, which the study does not have",
                    path.display()
                );
            }
        }
        Ok(s)
    }

    /// Every run of the matrix, its case text written out in full.
    pub fn plan(&self, study_path: &Path, preset: Option<&str>) -> Result<Vec<PlannedRun>> {
        let dir = study_path.parent().unwrap_or(Path::new("."));
        let base_path = dir.join(&self.study.base);
        let base_text = std::fs::read_to_string(&base_path)
            .with_context(|| format!("{}: cannot read base case", base_path.display()))?;
        let base: toml::Table = toml::from_str(&base_text)
            .with_context(|| format!("{}: not a TOML case", base_path.display()))?;
        let base_dir = base_path
            .parent()
            .unwrap_or(Path::new("."))
            .canonicalize()
            .with_context(|| format!("{}: cannot resolve its folder", base_path.display()))?;
        let preset = match preset {
            Some(p) => Some(self.preset.get(p).with_context(|| {
                format!(
                    "{}: no [preset.{p}] (presets: {:?})",
                    study_path.display(),
                    self.preset.keys().collect::<Vec<_>>()
                )
            })?),
            None => None,
        };
        let mut runs = Vec::new();
        for c in &self.condition {
            for m in &self.modelling {
                let name = format!("{}.{}", c.name, m.name);
                let what = |e: anyhow::Error| e.context(format!("study run {name}"));
                let mut t = base.clone();
                for (path, v) in &m.replace {
                    set_path(&mut t, path, v.clone(), true).map_err(what)?;
                }
                set_path(
                    &mut t,
                    "environment.freestream",
                    toml::Value::Array(vec![c.speed.into(), 0.0.into(), 0.0.into()]),
                    false,
                )
                .map_err(what)?;
                if let Some(dt) = c.dt {
                    set_path(&mut t, "run.dt", dt.into(), false).map_err(what)?;
                }
                if let Some(t_end) = self.study.t_end {
                    set_path(&mut t, "run.t_end", t_end.into(), false).map_err(what)?;
                }
                set_path(&mut t, "run.name", name.clone().into(), false).map_err(what)?;
                if let Some(rpm) = c.rpm {
                    set_existing(
                        &mut t,
                        "nodes.propeller.config.propellers.*.rpm",
                        rpm.into(),
                    );
                }
                for (path, v) in c.set.iter().chain(&m.set) {
                    set_path(&mut t, path, v.clone(), false).map_err(what)?;
                }
                if let Some(p) = preset {
                    let own = p.modelling.get(&m.name).map(|part| &part.set);
                    for (path, v) in p.set.iter().chain(own.into_iter().flatten()) {
                        set_path(&mut t, path, v.clone(), false).map_err(what)?;
                    }
                }
                absolute_files(&mut t, &base_dir);
                let case_text = toml::to_string(&t)
                    .with_context(|| format!("study run {name}: writing its case"))?;
                let run = t.get("run").and_then(|r| r.as_table());
                let num = |k: &str, d: f64| run.and_then(|r| r.get(k)).and_then(float).unwrap_or(d);
                let perturbation_start = t
                    .get("perturbation")
                    .and_then(|p| p.as_array())
                    .and_then(|a| a.first())
                    .and_then(|p| p.get("start"))
                    .and_then(float);
                let settling = t
                    .get("nodes")
                    .and_then(|v| v.get("structure"))
                    .and_then(|v| v.get("config"))
                    .and_then(|v| v.get("settling"))
                    .and_then(|st| {
                        let f = |k: &str| st.get(k).and_then(float);
                        f("until").zip(f("damping_beta"))
                    });
                runs.push(PlannedRun {
                    name,
                    condition: c.clone(),
                    modelling: m.name.clone(),
                    case_text,
                    t0: num("t0", 0.0),
                    t_end: num("t_end", 0.0),
                    dt: num("dt", 0.0),
                    perturbation_start,
                    settling,
                });
            }
        }
        Ok(runs)
    }
}

/// A TOML number (float or integer) as f64.
fn float(v: &toml::Value) -> Option<f64> {
    v.as_float().or(v.as_integer().map(|i| i as f64))
}

/// Set `value` at the dotted `path` of `t`, creating tables on the way. `*` walks every element
/// of an array. Without `replace`, an existing table is never overwritten by a non-table.
fn set_path(t: &mut toml::Table, path: &str, value: toml::Value, replace: bool) -> Result<()> {
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("`{path}`: empty component in a dotted path");
    }
    set_in(t, &parts, &value, replace, path)
}

fn set_in(
    t: &mut toml::Table,
    parts: &[&str],
    value: &toml::Value,
    replace: bool,
    path: &str,
) -> Result<()> {
    let (head, rest) = (parts[0], &parts[1..]);
    if rest.is_empty() {
        if let Some(old) = t.get(head) {
            if old.is_table() && !value.is_table() && !replace {
                bail!("`{path}`: cannot set a table to a value (use `replace`)");
            }
        }
        t.insert(head.to_string(), value.clone());
        return Ok(());
    }
    if rest[0] == "*" {
        let Some(toml::Value::Array(items)) = t.get_mut(head) else {
            bail!("`{path}`: `{head}` is not an array of tables in the case");
        };
        for item in items.iter_mut() {
            let toml::Value::Table(it) = item else {
                bail!("`{path}`: `{head}` holds a non-table");
            };
            if rest.len() == 1 {
                bail!("`{path}`: `*` must be followed by a key");
            }
            set_in(it, &rest[1..], value, replace, path)?;
        }
        return Ok(());
    }
    let next = t
        .entry(head.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    match next {
        toml::Value::Table(sub) => set_in(sub, rest, value, replace, path),
        _ => bail!("`{path}`: `{head}` is a value, not a table"),
    }
}

/// Like [`set_path`] but only where the last key exists already (no error when the path is absent).
fn set_existing(t: &mut toml::Table, path: &str, value: toml::Value) {
    fn walk(t: &mut toml::Table, parts: &[&str], value: &toml::Value) {
        let (head, rest) = (parts[0], &parts[1..]);
        if rest.is_empty() {
            if let Some(v) = t.get_mut(head) {
                *v = value.clone();
            }
            return;
        }
        match t.get_mut(head) {
            Some(toml::Value::Array(items)) if rest[0] == "*" && rest.len() > 1 => {
                for it in items.iter_mut().filter_map(|i| i.as_table_mut()) {
                    walk(it, &rest[1..], value);
                }
            }
            Some(toml::Value::Table(sub)) => walk(sub, rest, value),
            _ => {}
        }
    }
    let parts: Vec<&str> = path.split('.').collect();
    walk(t, &parts, &value);
}

/// Make every `*_file` string absolute (the generated case lives in the study's output folder).
fn absolute_files(t: &mut toml::Table, base_dir: &Path) {
    for (k, v) in t.iter_mut() {
        match v {
            toml::Value::String(s) if k.ends_with("_file") && Path::new(s).is_relative() => {
                *s = base_dir.join(&*s).display().to_string();
            }
            toml::Value::Table(sub) => absolute_files(sub, base_dir),
            toml::Value::Array(items) => {
                for it in items.iter_mut() {
                    if let toml::Value::Table(sub) = it {
                        absolute_files(sub, base_dir);
                    }
                }
            }
            _ => {}
        }
    }
}

/// Options of `slipstream study`.
#[derive(Debug, Clone, clap::Args)]
pub struct StudyOptions {
    /// Output folder (runs, plots, report.md).
    #[arg(long)]
    pub out: PathBuf,
    /// A `[preset.NAME]` of the study file applied to every run.
    #[arg(long)]
    pub preset: Option<String>,
    /// Rerun runs already identified in the output folder.
    #[arg(long)]
    pub force: bool,
    /// Only write the runs' cases.
    #[arg(long)]
    pub dry_run: bool,
    /// Runs at a time (default: the study file's `parallel`).
    #[arg(long)]
    pub parallel: Option<usize>,
    /// Only this condition (repeatable; default: all).
    #[arg(long = "condition")]
    pub conditions: Vec<String>,
    /// Only this modelling (repeatable; default: all).
    #[arg(long = "modelling")]
    pub modellings: Vec<String>,
    /// Skip the propeller node replay check of the runs (it costs as much as the propeller's
    /// part of the run again); `slipstream replay RECORDING --node propeller` checks one later.
    #[arg(long)]
    pub no_replay: bool,
    /// Only this run, `CONDITION.MODELLING` (repeatable; default: every run the other filters keep).
    #[arg(long = "run")]
    pub runs: Vec<String>,
    /// Identify the kept runs again with the study file's identification settings (those whose
    /// recording is still there), e.g. after changing them; the runs themselves are kept.
    #[arg(long, conflicts_with_all = ["force", "dry_run"])]
    pub reidentify: bool,
}

/// What one run produced.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub run: PlannedRun,
    pub dir: PathBuf,
    /// Error of the run or of its identification.
    pub error: Option<String>,
    /// Wall time of `slipstream run`, s (None when the run was kept from before).
    pub wall_s: Option<f64>,
    /// The commit of the `slipstream` binary that made the run ([`crate::COMMIT`], kept in the
    /// run's folder as `commit`; None for runs made before it was).
    pub commit: Option<String>,
}

impl RunOutcome {
    pub fn recording(&self) -> PathBuf {
        self.dir.join("recording.mcap")
    }
    pub fn identify_json(&self) -> PathBuf {
        self.dir.join("identify.json")
    }
    /// The probe node's histories, read from the recording once ([`kept_history`]).
    pub fn history_json(&self) -> PathBuf {
        self.dir.join("history.json")
    }
    /// `slipstream replay --node propeller --json` of the recording.
    pub fn replay_json(&self) -> PathBuf {
        self.dir.join("replay-propeller.json")
    }
}

/// Run the study: every run (up to `parallel` at once), its identification, then the report.
pub fn run(study_path: &Path, opts: &StudyOptions) -> Result<PathBuf> {
    let mut study = StudyFile::read(study_path)?;
    keep_named(
        &mut study.condition,
        |c| &c.name,
        &opts.conditions,
        "condition",
        study_path,
    )?;
    keep_named(
        &mut study.modelling,
        |m| &m.name,
        &opts.modellings,
        "modelling",
        study_path,
    )?;
    let mut runs = study.plan(study_path, opts.preset.as_deref())?;
    keep_named(&mut runs, |r| &r.name, &opts.runs, "run", study_path)?;
    if let Some(id) = opts
        .preset
        .as_ref()
        .and_then(|p| study.preset.get(p))
        .and_then(|p| p.identify.clone())
    {
        study.study.identify = id;
    }
    std::fs::create_dir_all(opts.out.join("runs"))
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let exe = std::env::current_exe().context("locating the slipstream executable")?;
    let mut outcomes = Vec::new();
    let mut queue: Vec<RunOutcome> = Vec::new();
    for r in runs {
        let dir = opts.out.join("runs").join(&r.name);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        std::fs::write(dir.join("case.toml"), &r.case_text)
            .with_context(|| format!("cannot write {}", dir.join("case.toml").display()))?;
        let o = RunOutcome {
            run: r,
            dir,
            error: None,
            wall_s: None,
            commit: None,
        };
        // A run is done once identified; its recording may have been removed since (the
        // report then has its modes but not its histories).
        if opts.dry_run || (!opts.force && o.identify_json().exists()) {
            outcomes.push(o);
        } else {
            queue.push(o);
        }
    }
    let parallel = opts.parallel.unwrap_or(study.study.parallel).max(1);
    if opts.dry_run {
        let id = &study.study.identify;
        eprintln!(
            "slipstream study: dry run: {} cases written under {} (identification from {} s, {} POD modes, order {})",
            outcomes.len(),
            opts.out.join("runs").display(),
            id.start,
            id.pod,
            id.order
        );
        return Ok(opts.out.clone());
    }
    eprintln!(
        "slipstream study: {} runs to do, {} kept, {parallel} at a time, in {}",
        queue.len(),
        outcomes.len(),
        opts.out.display()
    );
    if opts.reidentify {
        // Every outcome so far is a kept run.
        let kept: Vec<&mut RunOutcome> = outcomes
            .iter_mut()
            .filter(|o| o.recording().exists())
            .collect();
        eprintln!(
            "slipstream study: identifying {} kept runs again",
            kept.len()
        );
        for o in kept {
            if let Err(e) = identify(&exe, o, &study.study.identify) {
                o.error = Some(format!("identification: {e:#}"));
            }
        }
    }
    let mut running: Vec<Slot> = Vec::new();
    queue.reverse();
    while !queue.is_empty() || !running.is_empty() {
        while running.len() < parallel {
            let Some(mut o) = queue.pop() else { break };
            if let Err(why) = room_for(&o, &outcomes, &running, &opts.out) {
                eprintln!("slipstream study: {} not started: {why}", o.run.name);
                o.error = Some(format!("not started: {why}"));
                outcomes.push(o);
                continue;
            }
            let log = std::fs::File::create(o.dir.join("run.log"))
                .with_context(|| format!("cannot write {}", o.dir.join("run.log").display()))?;
            // A rerun's histories are its new recording's.
            let _ = std::fs::remove_file(o.history_json());
            // The run is made by this binary (current_exe).
            std::fs::write(o.dir.join("commit"), format!("{}\n", crate::COMMIT))
                .with_context(|| format!("cannot write {}", o.dir.join("commit").display()))?;
            let child = Command::new(&exe)
                .arg("run")
                .arg(o.dir.join("case.toml"))
                .arg("--out")
                .arg(o.recording())
                .stdin(Stdio::null())
                .stdout(log.try_clone()?)
                .stderr(log)
                .spawn()
                .context("starting slipstream run")?;
            eprintln!("slipstream study: started {}", o.run.name);
            running.push(Slot::Running(Box::new(o), child, Instant::now()));
        }
        std::thread::sleep(Duration::from_millis(200));
        // A run's wall time ends when its process does, whatever the other slots are doing; its
        // identification and replay then run on a thread that keeps the slot until they end.
        let mut i = 0;
        while i < running.len() {
            match &mut running[i] {
                Slot::Running(_, child, _) => {
                    let Some(status) = child.try_wait()? else {
                        i += 1;
                        continue;
                    };
                    let Slot::Running(o, _, t0) = running.swap_remove(i) else {
                        unreachable!()
                    };
                    let mut o = *o;
                    let wall = t0.elapsed().as_secs_f64();
                    std::fs::write(o.dir.join("wall_s"), format!("{wall}\n"))?;
                    o.wall_s = Some(wall);
                    if !status.success() {
                        o.error = Some(format!(
                            "slipstream run exited with {status} (see {})",
                            o.dir.join("run.log").display()
                        ));
                    }
                    let (exe, settings, replay) =
                        (exe.clone(), study.study.identify.clone(), !opts.no_replay);
                    running.push(Slot::Finishing(std::thread::spawn(move || {
                        if o.error.is_none() {
                            if let Err(e) = identify(&exe, &o, &settings) {
                                o.error = Some(format!("identification: {e:#}"));
                            }
                            if replay {
                                replay_propeller(&exe, &o);
                            }
                        }
                        o
                    })));
                }
                Slot::Finishing(h) if h.is_finished() => {
                    let Slot::Finishing(h) = running.swap_remove(i) else {
                        unreachable!()
                    };
                    let o = h
                        .join()
                        .map_err(|_| anyhow::anyhow!("a run's identification thread panicked"))?;
                    eprintln!(
                        "slipstream study: {} {} in {:.1} s",
                        o.run.name,
                        o.error.as_deref().unwrap_or("done"),
                        o.wall_s.unwrap_or(0.0)
                    );
                    outcomes.push(o);
                }
                Slot::Finishing(_) => i += 1,
            }
        }
    }
    // Runs kept from before (recorded and identified) without a replay check get one now.
    for o in outcomes.iter().filter(|o| {
        !opts.no_replay
            && o.identify_json().exists()
            && o.recording().exists()
            && !o.replay_json().exists()
    }) {
        replay_propeller(&exe, o);
    }
    for o in outcomes.iter_mut() {
        if o.wall_s.is_none() {
            o.wall_s = std::fs::read_to_string(o.dir.join("wall_s"))
                .ok()
                .and_then(|s| s.trim().parse().ok());
        }
        o.commit = std::fs::read_to_string(o.dir.join("commit"))
            .ok()
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty());
    }
    let order: Vec<String> = study
        .condition
        .iter()
        .flat_map(|c| {
            study
                .modelling
                .iter()
                .map(move |m| format!("{}.{}", c.name, m.name))
        })
        .collect();
    outcomes.sort_by_key(|o| order.iter().position(|n| *n == o.run.name));
    let path = report::write(study_path, &study, opts, &outcomes)?;
    eprintln!("slipstream study: wrote {}", path.display());
    Ok(path)
}

/// A place among the `parallel` runs at a time: a `slipstream run` in progress (with its start),
/// or its identification and propeller replay on a thread.
enum Slot {
    Running(Box<RunOutcome>, Child, Instant),
    Finishing(std::thread::JoinHandle<RunOutcome>),
}

/// Steps of a run (its recording grows with them).
fn steps(r: &PlannedRun) -> f64 {
    ((r.t_end - r.t0) / r.dt).max(1.0)
}

/// The bytes `o`'s recording is expected to take: the most bytes per step of this study's
/// recordings of the same modelling (done now or kept from before), times its steps; with the
/// run that gave the rate. None before any such recording exists.
fn expected_bytes(o: &RunOutcome, done: &[RunOutcome]) -> Option<(u64, String)> {
    done.iter()
        .filter(|d| d.run.modelling == o.run.modelling && d.error.is_none())
        .filter_map(|d| {
            let size = std::fs::metadata(d.recording()).ok()?.len();
            Some((size as f64 / steps(&d.run), d.run.name.clone()))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(per_step, name)| ((per_step * steps(&o.run)) as u64, name))
}

/// Whether the output folder's disk has room for `o`'s recording beside what the runs in
/// progress will still write (each at its expected size), with 5 % and 1 MB to spare: a run
/// that fills the disk fails hours in (its recording kept up to the last chunk), so it is
/// not started. Unknown sizes or free space let the run start.
fn room_for(
    o: &RunOutcome,
    done: &[RunOutcome],
    running: &[Slot],
    out: &Path,
) -> std::result::Result<(), String> {
    use recordings::disk::{free_bytes, human};
    let (Some((need, like)), Some(free)) = (expected_bytes(o, done), free_bytes(out)) else {
        return Ok(());
    };
    let pending: u64 = running
        .iter()
        .filter_map(|slot| {
            // A finishing run's recording is complete.
            let Slot::Running(r, _, _) = slot else {
                return None;
            };
            let (total, _) = expected_bytes(r, done)?;
            let now = std::fs::metadata(r.recording()).map_or(0, |m| m.len());
            Some(total.saturating_sub(now))
        })
        .sum();
    let want = ((need + pending) as f64 * 1.05) as u64 + 1_000_000;
    if free >= want {
        return Ok(());
    }
    let also = if pending > 0 {
        format!(", and the runs in progress about {} more", human(pending))
    } else {
        String::new()
    };
    Err(format!(
        "{} free on the disk of {}, and its recording would take about {} (at {}'s bytes per step){also}",
        human(free),
        out.display(),
        human(need),
        like
    ))
}

/// Keep the items named in `wanted` (all when it is empty); an unknown name is an error listing
/// the known ones.
fn keep_named<T>(
    items: &mut Vec<T>,
    name: fn(&T) -> &String,
    wanted: &[String],
    what: &str,
    path: &Path,
) -> Result<()> {
    if let Some(n) = wanted.iter().find(|w| !items.iter().any(|i| name(i) == *w)) {
        let known: Vec<&String> = items.iter().map(name).collect();
        bail!(
            "{}: no {what} `{n}` (the study has {known:?})",
            path.display()
        );
    }
    if !wanted.is_empty() {
        items.retain(|i| wanted.contains(name(i)));
    }
    Ok(())
}

/// Node replay of the run's propeller (paper study: every recording must reproduce its
/// propeller node bit for bit): the JSON report goes to `replay-propeller.json`, the messages
/// to `replay.log`. A failure to replay is reported there, not as the run's error.
fn replay_propeller(exe: &Path, o: &RunOutcome) {
    eprintln!(
        "slipstream study: replaying the propeller of {}",
        o.run.name
    );
    let out = Command::new(exe)
        .arg("replay")
        .arg(o.recording())
        .args(["--node", "propeller", "--json"])
        .output();
    let (json, log) = match out {
        Ok(out) => (out.stdout, out.stderr),
        Err(e) => (
            Vec::new(),
            format!("cannot start slipstream replay: {e}").into_bytes(),
        ),
    };
    let json = if json.is_empty() {
        serde_json::json!({ "error": String::from_utf8_lossy(&log).trim() })
            .to_string()
            .into_bytes()
    } else {
        json
    };
    if let Err(e) = std::fs::write(o.replay_json(), json)
        .and_then(|()| std::fs::write(o.dir.join("replay.log"), log))
    {
        eprintln!(
            "slipstream study: cannot write {}: {e}",
            o.replay_json().display()
        );
    }
}

fn identify(exe: &Path, o: &RunOutcome, s: &IdentifySettings) -> Result<()> {
    let mut cmd = Command::new(exe);
    cmd.arg("identify")
        .arg(o.recording())
        .args(["--start", &s.start.to_string()])
        .args(["--pod", &s.pod.to_string()])
        .args(["--order", &s.order.to_string()])
        .args(["--decimate", &s.decimate.to_string()])
        .args(["--zeta-min", &s.zeta_min.to_string()]);
    if let Some(f) = s.max_frequency_hz {
        cmd.args(["--max-frequency", &f.to_string()]);
    }
    let out = cmd
        .arg("--json")
        .arg(o.identify_json())
        .output()
        .context("starting slipstream identify")?;
    std::fs::write(
        o.dir.join("identify.log"),
        [out.stdout, out.stderr].concat(),
    )?;
    if !out.status.success() {
        bail!(
            "slipstream identify exited with {} (see {})",
            out.status,
            o.dir.join("identify.log").display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_preset_extends_another_value_by_value() {
        let s: StudyFile = toml::from_str(
            r#"
[study]
base = "b.toml"
probe_node = 0
identify = { start = 1.0, pod = 2, order = 4 }
[[condition]]
name = "c"
speed = 1.0
[[modelling]]
name = "m"
[preset.quick]
description = "q"
set = { "run.t_end" = 2.5, "a.b" = 1 }
identify = { start = 0.4, pod = 4, order = 18 }
modelling.m.set = { "x.y" = 3 }
[preset.small]
extends = "quick"
description = "s"
set = { "a.b" = 2, "p.f" = 0.1 }
"#,
        )
        .unwrap();
        let r = resolve_extends(&s.preset).unwrap();
        let small = &r["small"];
        assert_eq!(small.description, "s");
        assert_eq!(small.set["run.t_end"].as_float(), Some(2.5));
        assert_eq!(small.set["a.b"].as_integer(), Some(2));
        assert_eq!(small.set["p.f"].as_float(), Some(0.1));
        assert_eq!(small.modelling["m"].set["x.y"].as_integer(), Some(3));
        assert_eq!(small.identify.as_ref().map(|i| i.start), Some(0.4));
        let mut looped = s.preset.clone();
        looped.get_mut("quick").unwrap().extends = Some("small".into());
        let e = resolve_extends(&looped).unwrap_err().to_string();
        assert!(e.contains("extends itself"), "{e}");
        looped.get_mut("quick").unwrap().extends = Some("none".into());
        let e = resolve_extends(&looped).unwrap_err().to_string();
        assert!(e.contains("`none`, which the study does not have"), "{e}");
    }

    #[test]
    fn dotted_paths_set_values_and_every_array_element() {
        let mut t: toml::Table = toml::from_str(
            "[nodes.propeller.config]\ngyroscopic = true\n[[nodes.propeller.config.propellers]]\nrpm = 1.0\n[[nodes.propeller.config.propellers]]\nrpm = 2.0\n",
        )
        .unwrap();
        set_path(
            &mut t,
            "nodes.propeller.config.gyroscopic",
            false.into(),
            false,
        )
        .unwrap();
        set_existing(
            &mut t,
            "nodes.propeller.config.propellers.*.rpm",
            7000.0.into(),
        );
        set_path(&mut t, "nodes.aero.config.uvlm.wake_rows", 40.into(), false).unwrap();
        let p = &t["nodes"]["propeller"]["config"];
        assert_eq!(p["gyroscopic"].as_bool(), Some(false));
        let rpms: Vec<f64> = p["propellers"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["rpm"].as_float().unwrap())
            .collect();
        assert_eq!(rpms, vec![7000.0, 7000.0]);
        assert_eq!(
            t["nodes"]["aero"]["config"]["uvlm"]["wake_rows"].as_integer(),
            Some(40)
        );
        // A table is not overwritten by a value unless replaced.
        assert!(set_path(&mut t, "nodes.propeller", 1.into(), false).is_err());
        assert!(set_path(&mut t, "nodes..x", 1.into(), false).is_err());
    }
}
