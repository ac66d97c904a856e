//! `slipstream study`: a 2 × 2 matrix on the quickstart wing (tests/cases/study.toml), run over
//! the bus, identified, and reported.

use slipstream_tests::{slipstream, stderr, workspace, Scratch, Tmpfs};

fn least_damping(json: &std::path::Path) -> f64 {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).expect("identify.json")).unwrap();
    v["modes"]
        .as_array()
        .expect("modes")
        .iter()
        .map(|m| m["damping_ratio"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min)
}

/// Two speeds either side of the quickstart wing's flutter boundary. With its quasi-steady strip
/// theory this wing is stable at 20 m/s and unstable at 22 m/s (cases/quickstart.toml), so each
/// modelling's least-damped mode must be damped at 18 m/s and growing at 22 m/s, and the report
/// must put the flutter speed between them; the two modellings differ only in the propeller's
/// torque reaction, whose effect on the flutter speed is small (|Δ| < 0.5 m/s).
#[test]
fn a_study_runs_identifies_and_reports_its_matrix() {
    let s = Scratch::new("study");
    let study = workspace().join("tests/cases/study.toml");
    let out = s.path("out");
    let run_study = || {
        let o = slipstream(&[
            "study",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    run_study();
    let runs = out.join("runs");
    for m in ["thrust", "thrust-torque"] {
        let stable = least_damping(&runs.join(format!("u18.{m}/identify.json")));
        let growing = least_damping(&runs.join(format!("u22.{m}/identify.json")));
        assert!(stable > 0.0, "{m}: ζ_min = {stable} at 18 m/s");
        assert!(growing < 0.0, "{m}: ζ_min = {growing} at 22 m/s");
    }
    // The modelling's change reaches its case, and only that one's.
    let case = |r: &str| std::fs::read_to_string(runs.join(r).join("case.toml")).unwrap();
    assert!(case("u18.thrust").contains("torque = false"));
    assert!(!case("u18.thrust-torque").contains("torque = false"));
    assert!(case("u22.thrust").contains("freestream = [22.0, 0.0, 0.0]"));
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    let speeds: Vec<f64> = report
        .lines()
        .filter_map(|l| l.split("→ flutter speed ").nth(1))
        .filter_map(|t| t.trim_end_matches(" m/s").parse().ok())
        .collect();
    assert_eq!(speeds.len(), 2, "{report}");
    assert!(
        speeds.iter().all(|u| (18.0..22.0).contains(u)),
        "{speeds:?}"
    );
    assert!((speeds[0] - speeds[1]).abs() < 0.5, "{speeds:?}");
    for f in ["u18-tip.svg", "u22-tip.svg", "u22-roots.svg"] {
        assert!(out.join("plots").join(f).exists(), "{f}");
        assert!(
            report.contains(&format!("plots/{f}")),
            "{f} not in the report"
        );
    }
    // The phase line pairs the tip's extrema after the perturbation (paper Fig. 7's growing
    // phase difference): at 22 m/s the growing oscillation has them.
    let lag_lines: Vec<&str> = report
        .lines()
        .filter(|l| l.contains("lag of `thrust-torque` behind `thrust` at the extrema"))
        .collect();
    assert_eq!(lag_lines.len(), 2, "{report}");
    assert!(
        lag_lines[1].starts_with("- u22:") && lag_lines[1].matches("peak at ").count() >= 3,
        "{lag_lines:?}"
    );
    // The tip's decay at 22 m/s grows (negative ζ from the logarithmic decrement), as the
    // identified modes say, in both modellings.
    let decay_22: Vec<f64> = report
        .lines()
        .filter(|l| l.contains(" extrema)"))
        .filter_map(|l| l.split("22 m/s: ").nth(1))
        .filter_map(|t| t.split("ζ = ").nth(1)?.split(' ').next()?.parse().ok())
        .collect();
    assert_eq!(decay_22.len(), 2, "{report}");
    assert!(decay_22.iter().all(|z| *z < 0.0), "{decay_22:?}");
    // The tip's mode line names the tip's frequency at 22 m/s, where the tip oscillates at
    // about 4.3 Hz (extrema 0.234 s apart), and the identified growing mode there: 4.19 Hz,
    // ζ = −0.030 (rejected, and the line "not identified", while the study identified with the
    // identify command's ζ > −0.01). The 18 m/s response is too damped for extrema.
    let tip_mode: Vec<&str> = report
        .lines()
        .filter(|l| l.contains(", tip's mode: "))
        .collect();
    assert_eq!(tip_mode.len(), 2, "{report}");
    assert!(
        tip_mode.iter().all(|l| l.contains("22 m/s: 4.19")),
        "{tip_mode:?}"
    );
    let tip_zeta: Vec<f64> = tip_mode
        .iter()
        .filter_map(|l| l.split("ζ = ").nth(1)?.split(' ').next()?.parse().ok())
        .collect();
    assert!(
        tip_zeta.len() == 2 && tip_zeta.iter().all(|z| *z < 0.0),
        "{tip_mode:?}"
    );
    // Each run's identified modes come with the model's fits to its record, which on this
    // wing's step responses are well above 0 % on the first (largest) POD coefficient.
    let first_fits: Vec<f64> = report
        .lines()
        .filter(|l| l.starts_with("- **u"))
        .filter_map(|l| l.split(" (fit ").nth(1)?.split(',').next()?.parse().ok())
        .collect();
    assert_eq!(first_fits.len(), 4, "{report}");
    assert!(first_fits.iter().all(|f| *f > 50.0), "{first_fits:?}");
    // Every run's propeller node replays bit for bit (issue 8), said in the runs table.
    assert_eq!(
        report.matches("| bit for bit (700 steps) |").count(),
        4,
        "{report}"
    );
    // Each run names the binary that made it: in its folder, in the runs table and in its
    // recording's metadata (the report may be written by a later binary from kept runs).
    let commit = std::fs::read_to_string(runs.join("u18.thrust/commit")).expect("commit file");
    let commit = commit.trim();
    assert!(!commit.is_empty());
    assert_eq!(
        report.matches(&format!("| {commit} |")).count(),
        4,
        "{report}"
    );
    let info = slipstream(&[
        "info",
        runs.join("u18.thrust/recording.mcap").to_str().unwrap(),
    ]);
    let info = String::from_utf8_lossy(&info.stdout).to_string();
    assert!(info.contains(&format!("commit     {commit} ")), "{info}");
    // Run again: every run is kept, the report rewritten.
    let again = run_study();
    assert!(again.contains("0 runs to do, 4 kept"), "{again}");
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(
        report.contains("of the poles with -0.25 < ζ < 0.25."),
        "{report}"
    );
    // The identification changed (a band below 5 Hz) and applied to the kept runs without
    // running them again: every mode of every run is then below 5 Hz, and the 22 m/s runs keep
    // their growing 4.2 Hz mode.
    let banded = workspace()
        .join("tests/cases")
        .join(format!("study-band-{}.toml", std::process::id()));
    std::fs::write(
        &banded,
        std::fs::read_to_string(&study).unwrap().replace(
            "identify = { start = 1.4, pod = 3, order = 8 }",
            "identify = { start = 1.4, pod = 3, order = 8, max_frequency_hz = 5.0 }",
        ),
    )
    .unwrap();
    let o = slipstream(&[
        "study",
        banded.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--reidentify",
    ]);
    let _ = std::fs::remove_file(&banded);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("0 runs to do, 4 kept")
            && stderr(&o).contains("identifying 4 kept runs again"),
        "{}",
        stderr(&o)
    );
    for r in [
        "u18.thrust",
        "u18.thrust-torque",
        "u22.thrust",
        "u22.thrust-torque",
    ] {
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(runs.join(r).join("identify.json")).unwrap(),
        )
        .unwrap();
        let f: Vec<f64> = v["modes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["frequency_hz"].as_f64().unwrap())
            .collect();
        assert!(f.iter().all(|f| *f <= 5.0), "{r}: {f:?}");
        assert!(
            !r.starts_with("u22") || f.iter().any(|f| (4.0..4.4).contains(f)),
            "{r}: {f:?}"
        );
    }
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(report.contains("< ζ < 0.25 below 5 Hz."), "{report}");
    run_study();
    let with_recordings = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    // A run whose recording was removed (they are large) stays done: its modes stay in the
    // report and the flutter speeds are still interpolated; its histories were kept beside it
    // (history.json), so the report still has its tip's decay, trim and plots, and differs
    // from the one written with the recording only in the recording's size.
    std::fs::remove_file(runs.join("u22.thrust/recording.mcap")).unwrap();
    let pruned = run_study();
    assert!(pruned.contains("0 runs to do, 4 kept"), "{pruned}");
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(report.contains("| not kept |"), "{report}");
    assert!(!report.contains("recordings were not kept"), "{report}");
    let differing: Vec<(&str, &str)> = with_recordings
        .lines()
        .zip(report.lines())
        .filter(|(a, b)| a != b)
        .collect();
    assert!(
        differing.len() == 1 && differing[0].1.starts_with("| u22.thrust |"),
        "{differing:?}"
    );
    assert_eq!(with_recordings.lines().count(), report.lines().count());
    // Without either, the report says which runs it has no histories of.
    std::fs::remove_file(runs.join("u22.thrust/history.json")).unwrap();
    run_study();
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(
        report.contains("(their recordings were not kept): u22.thrust."),
        "{report}"
    );
    assert_eq!(report.matches("→ flutter speed ").count(), 2, "{report}");
}

#[test]
fn a_bad_study_file_names_file_line_and_column() {
    let s = Scratch::new("study-bad");
    let text = std::fs::read_to_string(workspace().join("tests/cases/study.toml"))
        .unwrap()
        .replace("probe_node = 20", "probe_node = 20\nprobe_nod = 3");
    let bad = s.write("bad.toml", &text);
    let o = slipstream(&[
        "study",
        bad.to_str().unwrap(),
        "--out",
        s.path("o").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("bad.toml:") && e.contains("probe_nod"), "{e}");
    // A preset that does not exist.
    let o = slipstream(&[
        "study",
        workspace().join("tests/cases/study.toml").to_str().unwrap(),
        "--out",
        s.path("o2").to_str().unwrap(),
        "--preset",
        "nope",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no [preset.nope]"), "{}", stderr(&o));
    // A preset's part for one modelling reaches that modelling's cases only.
    let o = slipstream(&[
        "study",
        workspace().join("tests/cases/study.toml").to_str().unwrap(),
        "--out",
        s.path("o4").to_str().unwrap(),
        "--preset",
        "short",
        "--dry-run",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The preset's identification window replaces the study's.
    assert!(
        stderr(&o).contains("identification from 1.45 s, 2 POD modes, order 6"),
        "{}",
        stderr(&o)
    );
    let case = |r: &str| {
        std::fs::read_to_string(s.path("o4").join("runs").join(r).join("case.toml")).unwrap()
    };
    assert!(case("u18.thrust").contains("step_timeout_s = 11.0"));
    assert!(case("u18.thrust-torque").contains("step_timeout_s = 10.0"));
    assert!(case("u18.thrust-torque").contains("t_end = 2.5"));
    // A condition's setting reaches that condition's cases; a modelling's (here the preset's
    // for `thrust`) comes after it.
    assert!(case("u22.thrust-torque").contains("step_timeout_s = 9.0"));
    assert!(case("u22.thrust").contains("step_timeout_s = 11.0"));
    // A preset part for a modelling the study does not have.
    let bad = s.write(
        "bad-preset.toml",
        &std::fs::read_to_string(workspace().join("tests/cases/study.toml"))
            .unwrap()
            .replace("modelling.thrust.set", "modelling.thrus.set")
            .replace(
                "base = \"../../cases/quickstart.toml\"",
                &format!(
                    "base = \"{}\"",
                    workspace().join("cases/quickstart.toml").display()
                ),
            ),
    );
    let o = slipstream(&[
        "study",
        bad.to_str().unwrap(),
        "--out",
        s.path("o5").to_str().unwrap(),
        "--dry-run",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("[preset.short] names modelling `thrus`"),
        "{}",
        stderr(&o)
    );
    // One run by name; a run that does not exist, named with those that do.
    let o = slipstream(&[
        "study",
        workspace().join("tests/cases/study.toml").to_str().unwrap(),
        "--out",
        s.path("o6").to_str().unwrap(),
        "--run",
        "u18.thrust",
        "--dry-run",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let written: Vec<_> = std::fs::read_dir(s.path("o6").join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(written, ["u18.thrust"]);
    let o = slipstream(&[
        "study",
        workspace().join("tests/cases/study.toml").to_str().unwrap(),
        "--out",
        s.path("o7").to_str().unwrap(),
        "--run",
        "u18.nope",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("no run `u18.nope`") && e.contains("u18.thrust-torque"),
        "{e}"
    );
    // A modelling that does not exist, named with those that do.
    let o = slipstream(&[
        "study",
        workspace().join("tests/cases/study.toml").to_str().unwrap(),
        "--out",
        s.path("o3").to_str().unwrap(),
        "--modelling",
        "nope",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("no modelling `nope`") && e.contains("thrust-torque"),
        "{e}"
    );
}

/// A study whose next run's recording would not fit on the disk left (a 5 MB tmpfs, after a
/// first run of about 3.1 MB of the same modelling) does not start it: the report and the
/// message give the free space and the expected size, from the first recording's bytes per
/// step (the same steps here: within 10 % of its size).
#[test]
fn a_run_that_would_not_fit_on_the_disk_is_not_started() {
    let s = Scratch::new("study-disk");
    let disk = Tmpfs::mount(s.path("tiny"), "5M");
    let out = disk.0.join("out");
    let study = workspace().join("tests/cases/study.toml");
    let o = slipstream(&[
        "study",
        study.to_str().unwrap(),
        "--modelling",
        "thrust",
        "--parallel",
        "1",
        "--no-replay",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    let runs = out.join("runs");
    let first = std::fs::metadata(runs.join("u18.thrust/recording.mcap"))
        .expect("the first run recorded")
        .len() as f64;
    assert!(runs.join("u18.thrust/identify.json").exists(), "{err}");
    assert!(!runs.join("u22.thrust/recording.mcap").exists(), "{err}");
    let line = err
        .lines()
        .find(|l| l.contains("u22.thrust not started"))
        .unwrap_or_else(|| panic!("no refusal: {err}"));
    assert!(line.contains("free on the disk of"), "{line}");
    assert!(line.contains("u18.thrust's bytes per step"), "{line}");
    let mb: f64 = line
        .split("would take about ")
        .nth(1)
        .and_then(|t| t.split(" MB").next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no size in MB: {line}"));
    assert!(
        (mb * 1e6 - first).abs() < 0.1 * first,
        "expected {mb} MB against the first recording's {first} bytes"
    );
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(report.contains("not started"), "{report}");
}
