//! Bus replay throughput: the committed sample recording republished with
//! `--rate 0` (as fast as possible) to a subscriber in another Zenoh session over
//! TCP on loopback, which counts what arrives. Prints messages/s and MB/s.
//! Run: `cargo bench -p coordinator --bench replay`.

use coordinator::replay::{bus_replay, BusReplayOptions};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use std::time::Instant;
use zenoh::Wait;

fn main() {
    let sample =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../recordings/samples/quickstart-v1.mcap");
    let port = runtime::session::free_port("127.0.0.1").unwrap();
    let ep = format!("tcp/127.0.0.1:{port}");
    let sub_session = runtime::session::open(
        &runtime::session::Endpoints {
            connect: vec![],
            listen: vec![ep.clone()],
        },
        None,
    )
    .unwrap();
    let (count, bytes) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    // Arrival times of the first and the last message of a pass.
    let arrivals: Arc<Mutex<(Option<Instant>, Option<Instant>)>> =
        Arc::new(Mutex::new((None, None)));
    let (c, b, a) = (count.clone(), bytes.clone(), arrivals.clone());
    let _sub = sub_session
        .declare_subscriber("slipstream/bench-replay/**")
        .callback(move |s| {
            let now = Instant::now();
            c.fetch_add(1, Ordering::Relaxed);
            b.fetch_add(s.payload().len() as u64, Ordering::Relaxed);
            if let Ok(mut t) = a.lock() {
                t.0.get_or_insert(now);
                t.1 = Some(now);
            }
        })
        .wait()
        .unwrap();
    let passes = 5;
    let mut rates = Vec::new();
    for _ in 0..passes {
        count.store(0, Ordering::SeqCst);
        bytes.store(0, Ordering::SeqCst);
        *arrivals.lock().unwrap() = (None, None);
        let free = runtime::session::free_port("127.0.0.1").unwrap();
        let s = bus_replay(
            &sample,
            &BusReplayOptions {
                rate: 0.0,
                looping: false,
                topics: None,
                start: None,
                end: None,
                step_by_step: false,
                listen: format!("tcp/127.0.0.1:{free}"),
                connect: vec![ep.clone()],
                run_id: Some("bench-replay".into()),
                wait_for_subscriber: Some(Duration::from_secs(10)),
            },
        )
        .unwrap();
        std::thread::sleep(Duration::from_millis(200));
        let got = count.load(Ordering::SeqCst);
        assert_eq!(
            got, s.messages,
            "every message arrives (CongestionControl::Block)"
        );
        // Delivered throughput: from the first to the last arrival at the subscriber.
        let (first, last) = *arrivals.lock().unwrap();
        let wall = (last.unwrap() - first.unwrap()).as_secs_f64().max(1e-9);
        let n = (got - 1) as f64;
        rates.push((
            n / wall,
            bytes.load(Ordering::SeqCst) as f64 / wall / 1e6,
            s.messages,
            s.bytes,
        ));
    }
    rates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mps, mbps, n, by) = rates[passes / 2];
    println!("bus replay --rate 0 of recordings/samples/quickstart-v1.mcap ({n} messages, {:.2} MB), median of {passes}:", by as f64 / 1e6);
    println!("  {mps:.0} messages/s, {mbps:.1} MB/s delivered to one subscriber over TCP loopback");
}
