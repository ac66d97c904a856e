use aero_node::beam::{BeamGeometry, BeamMotion};
use aero_node::config::AeroConfig;
use aero_node::uvlm::UvlmModel;
use nalgebra::Vector3;
fn main() {
    for (mc, unst) in [(4usize, true), (8, true), (16, true), (8, false)] {
        let n = 4;
        let pts: Vec<Vector3<f64>> = (0..=n).map(|k| Vector3::new(0.0, -5000.0 + 10000.0 * k as f64 / n as f64, 0.0)).collect();
        let g = BeamGeometry::from_points(&pts);
        let uinf = 10.0; let c = 1.0;
        let dt = c / (mc as f64 * uinf);
        let steps = (20.0 * c / (2.0 * uinf * dt)).ceil() as usize;
        let cfg = AeroConfig::from_toml(&format!("[uvlm]\nstart=\"impulsive\"\nunsteady_loads={unst}\nwake_rows={}\n[[surfaces]]\nname=\"w\"\nnodes=[0,1,2,3,4]\nchord=1.0\nchordwise_panels={mc}\n", steps+2)).unwrap();
        let al = 1f64.to_radians();
        let u = Vector3::new(al.cos(), 0.0, al.sin()) * uinf;
        let mut m = UvlmModel::new(&cfg, g.clone(), u, 1.0, dt, &|_| unreachable!()).unwrap();
        let rest = BeamMotion::at_rest(&g);
        m.initial(&rest, &Default::default()).unwrap();
        let mut line = format!("M={mc} unsteady={unst}: ");
        for k in 0..steps {
            let r = m.step(&rest, k as f64 * dt, dt, &Default::default()).unwrap();
            let l = r.total_force.z * al.cos() - r.total_force.x * al.sin();
            let ratio = l / (0.5 * 100.0 * 1e4) / (2.0 * std::f64::consts::PI * al);
            let s = 2.0 * uinf * (k + 1) as f64 * dt / c;
            if (s - s.round()).abs() < 1e-9 && (s as i64) % 2 == 0 { line += &format!("s{}={:.4} ", s, ratio); }
        }
        println!("{line}");
    }
    let w = |s: f64| 1.0 - 0.165 * (-0.0455 * s).exp() - 0.335 * (-0.3 * s).exp();
    println!("wagner: {}", (1..=10).map(|k| format!("s{}={:.4}", 2*k, w(2.0*k as f64))).collect::<Vec<_>>().join(" "));
}
