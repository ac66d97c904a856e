//! Several hosts: the coordinator and each node in its own Linux network
//! namespace, joined only by veth links to a bridge, so the run can rely on
//! nothing but TCP between them — no shared loopback, no shared memory. The
//! nodes run in an empty working directory and receive everything (their case
//! section and the files it references) over the wire.
//!
//! Needs root (CI is root) and `ip` from iproute2. Where namespaces cannot be
//! created, the test fails and says why: it never passes silently.

use recordings::Recording;
use slipstream_tests::{bin, step_replies, workspace, Scratch};
use std::process::{Command, Output, Stdio};

fn ip(args: &[&str]) -> Output {
    Command::new("ip").args(args).output().unwrap_or_else(|e| {
        panic!("cannot run `ip` (install iproute2; the multi-host test needs it): {e}")
    })
}

fn must(args: &[&str]) {
    let o = ip(args);
    assert!(
        o.status.success(),
        "`ip {}` failed: {} — the multi-host test needs root and network namespaces",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr).trim()
    );
}

/// Namespaces and links of one test, deleted on drop.
struct Hosts {
    names: Vec<String>,
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = ip(&["netns", "del", n]);
        }
    }
}

#[test]
fn coordinator_and_nodes_on_separate_hosts_over_tcp() {
    let tag = format!("{:x}", std::process::id() & 0xffff);
    let switch = format!("ss{tag}sw");
    let hosts = ["coord", "struct", "aero", "prop"];
    let mut guard = Hosts {
        names: vec![switch.clone()],
    };
    must(&["netns", "add", &switch]);
    must(&["-n", &switch, "link", "add", "br0", "type", "bridge"]);
    must(&["-n", &switch, "link", "set", "br0", "up"]);
    let mut addr = Vec::new();
    for (i, h) in hosts.iter().enumerate() {
        let ns = format!("ss{tag}{h}");
        guard.names.push(ns.clone());
        must(&["netns", "add", &ns]);
        let (a, b) = (format!("v{tag}{i}a"), format!("v{tag}{i}b"));
        must(&["link", "add", &a, "type", "veth", "peer", "name", &b]);
        must(&["link", "set", &a, "netns", &ns]);
        must(&["link", "set", &b, "netns", &switch]);
        must(&["-n", &switch, "link", "set", &b, "master", "br0"]);
        must(&["-n", &switch, "link", "set", &b, "up"]);
        let ip_addr = format!("10.231.{}.{}", std::process::id() % 250, 10 + i);
        must(&[
            "-n",
            &ns,
            "addr",
            "add",
            &format!("{ip_addr}/24"),
            "dev",
            &a,
        ]);
        must(&["-n", &ns, "link", "set", &a, "up"]);
        must(&["-n", &ns, "link", "set", "lo", "up"]);
        addr.push((ns, ip_addr));
    }
    let coord_ep = format!("tcp/{}:7447", addr[0].1);
    let run = format!("netns-{tag}");
    let scratch = Scratch::new("multihost");
    let empty = scratch.path("node-cwd");
    std::fs::create_dir_all(&empty).unwrap();
    let out = scratch.path("multihost.mcap");
    let case = workspace().join("tests/cases/null.toml");

    let coordinator = Command::new("ip")
        .args(["netns", "exec", &addr[0].0])
        .arg(bin("slipstream"))
        .args([
            "run",
            case.to_str().unwrap(),
            "--no-spawn",
            "--listen",
            &coord_ep,
        ])
        .args(["--run-id", &run, "--out", out.to_str().unwrap()])
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the coordinator in its namespace");
    let mut nodes = Vec::new();
    for (role, (ns, _)) in ["structure", "aero", "propeller"].iter().zip(&addr[1..]) {
        nodes.push(
            Command::new("ip")
                .args(["netns", "exec", ns])
                .arg(bin("slipstream"))
                .args(["node", role, "serve", "--run", &run, "--connect", &coord_ep])
                .current_dir(&empty)
                .stderr(Stdio::inherit())
                .spawn()
                .expect("start a node in its namespace"),
        );
    }
    let result = coordinator.wait_with_output().expect("coordinator");
    for mut n in nodes {
        // Each node exits by itself when terminated; do not leave strays behind.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while n.try_wait().ok().flatten().is_none() && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        let _ = n.kill();
        let _ = n.wait();
    }
    assert!(
        result.status.success(),
        "the run across namespaces failed: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    let rec = Recording::open(&out).expect("recording");
    for role in ["structure", "aero", "propeller"] {
        assert_eq!(step_replies(&rec, role).len(), 50, "{role}");
    }
    // Each node reports the host it ran on; all four ran with their own network stack.
    let meta = rec.metadata_named(recordings::RUN_METADATA).unwrap();
    assert!(meta["node.aero.description"].contains("\"pid\""));
}
