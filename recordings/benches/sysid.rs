//! Speed of the identification (issue 7 targets): 5 POD coefficients × 10⁴ snapshots at order 18 in under
//! 2 s, and a stabilisation diagram over orders 2..40 in under 10 s. Data: the 5-DOF shear frame of
//! `shared/reference/sysid.md` §3 (5 force inputs, 5 % output noise), Δt = 0.01 s.
//!
//! Run: `cargo bench -p recordings --bench sysid`.

use std::time::{Duration, Instant};

use recordings::sysid::verification::ShearFrame;
use recordings::sysid::{
    identify, stabilisation, IdentifyOptions, ModalOptions, N4sidOptions, PodOptions, PodRank,
    PodReference, StabilisationOptions,
};

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut best = Duration::MAX;
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        let out = f();
        best = best.min(t.elapsed());
        last = Some(out);
    }
    (best, last.expect("at least one run"))
}

fn main() {
    let samples = 10_000;
    let data = match ShearFrame::default().simulate(samples, 0.01, 12345, 0.05, 987654321) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("simulation failed: {e}");
            std::process::exit(1);
        }
    };
    let truth = ShearFrame::default().modes().ok();
    let opts = |order: usize, horizon: Option<usize>| IdentifyOptions {
        pod: Some(PodOptions {
            reference: PodReference::First,
            rank: PodRank::Modes(5),
            warn_energy: 1e-3,
        }),
        n4sid: N4sidOptions {
            order,
            horizon,
            ..Default::default()
        },
        modal: ModalOptions::default(),
    };
    println!("sysid bench: {samples} snapshots, 5 inputs, 5 POD coefficients");
    for horizon in [None, Some(20)] {
        let o = opts(18, horizon);
        let (t, id) = time(3, || identify(&data, &o, truth.as_ref()));
        match id {
            Ok(id) => {
                let f: Vec<String> = id
                    .modes
                    .iter()
                    .map(|m| format!("{:.4}", m.frequency_hz))
                    .collect();
                println!(
                    "identify order 18, horizon {:>2}: {:>8.3} s (target < 2 s) [{}]; f = {} Hz",
                    id.horizon,
                    t.as_secs_f64(),
                    if t.as_secs_f64() < 2.0 {
                        "met"
                    } else {
                        "NOT met"
                    },
                    f.join(", ")
                );
            }
            Err(e) => println!("identify order 18, horizon {horizon:?}: error {e}"),
        }
    }
    for horizon in [None, Some(20)] {
        let o = opts(40, horizon);
        let (t, st) = time(1, || {
            stabilisation(
                &data,
                2..=40,
                &o,
                &StabilisationOptions::default(),
                truth.as_ref(),
            )
        });
        match st {
            Ok(st) => {
                let f: Vec<String> = st
                    .modes
                    .iter()
                    .map(|m| format!("{:.4}", m.frequency_hz))
                    .collect();
                println!(
                    "stabilisation orders 2..=40, horizon {:>2}: {:>8.3} s (target < 10 s) [{}]; stable modes {} Hz",
                    st.horizon,
                    t.as_secs_f64(),
                    if t.as_secs_f64() < 10.0 { "met" } else { "NOT met" },
                    f.join(", ")
                );
            }
            Err(e) => println!("stabilisation, horizon {horizon:?}: error {e}"),
        }
    }
}
