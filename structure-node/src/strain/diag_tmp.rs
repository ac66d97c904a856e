use super::*;
use nalgebra::{DMatrix, Vector3};
use super::dense::Lu;

fn sys_loads() -> (StrainSystem, Loads) {
    let sys = super::verification::case_system("xhale-identify.toml");
    let loads = Loads {
        nodal: vec![NodalLoad { node: 32, force: Vector3::new(1.0, 0.0, 1.0), moment: Vector3::new(0.0, 5.0, 0.0), frame: LoadFrame::Body, kind: LoadKind::Dead }],
        ..Default::default()
    };
    (sys, loads)
}

#[test]
fn diag_newton() {
    let (sys, loads) = sys_loads();
    let n = sys.dof();
    let dt = 0.01;
    let mut st = sys.initial_state(0.0, vec![0.0; n], vec![0.0; n], &loads).unwrap();
    for _ in 0..15 { st = sys.step(&st, &loads, dt).unwrap().0; }
    let (g, b) = (0.5, 0.25);
    let (e0, v0, a0) = (st.strain.clone(), st.rate.clone(), st.accel.clone());
    let res = |eps: &[f64]| -> Vec<f64> {
        let acc: Vec<f64> = (0..n).map(|i| (eps[i] - e0[i] - dt * v0[i]) / (b * dt * dt) - (0.5 / b - 1.0) * a0[i]).collect();
        let rate: Vec<f64> = (0..n).map(|i| v0[i] + dt * ((1.0 - g) * a0[i] + g * acc[i])).collect();
        sys.dynamic_residual(eps, &rate, &acc, &loads).0
    };
    let eps_p: Vec<f64> = (0..n).map(|i| e0[i] + dt * v0[i]).collect();
    let fdjac = |eps: &[f64]| -> DMatrix<f64> {
        let mut j = DMatrix::zeros(n, n);
        let mut e = eps.to_vec();
        for c in 0..n {
            let h = 1e-7;
            e[c] = eps[c] + h; let rp = res(&e);
            e[c] = eps[c] - h; let rm = res(&e);
            e[c] = eps[c];
            for r in 0..n { j[(r, c)] = (rp[r] - rm[r]) / (2.0 * h); }
        }
        j
    };
    let top = |v: &[f64], what: &str| {
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|&a, &bb| v[bb].abs().total_cmp(&v[a].abs()));
        println!("{what}: {:?}", &idx[..8].iter().map(|&i| (i/4, i%4, v[i])).collect::<Vec<_>>());
    };
    top(&e0, "e0"); top(&v0, "v0"); top(&a0, "a0");
    let kin = super::kinematics::Kinematics::evaluate(&sys.beam, &eps_p);
    let m = super::inertia::MassPoints::new(&sys.beam, &kin).generalised_mass(&sys.beam, &kin);
    let tmod = &m / (b * dt * dt) + &sys.stiffness;
    let jfull = fdjac(&eps_p);
    if true { let lu = Lu::new(&tmod, "t").unwrap(); let r = res(&eps_p); let dx = lu.solve(&r, "t").unwrap(); top(&dx, "dx0"); top(&r, "r0"); let mut e=eps_p.clone(); for it in 0..6 { let r=res(&e); let dx=Lu::new(&fdjac(&e),"j").unwrap().solve(&r,"j").unwrap(); for (a,d) in e.iter_mut().zip(&dx) {*a-=d;} } let d: Vec<f64> = e.iter().zip(&eps_p).map(|(a,b)| a-b).collect(); top(&d, "sol-pred"); return; }
    let diff = &jfull - &tmod;
    println!("|Tmod| {:.3e} |J| {:.3e} |J-Tmod| {:.3e}", tmod.amax(), jfull.amax(), diff.amax());
    // iteration matrix spectral radius estimate: power iteration on I - Tmod^-1 J
    let lu = Lu::new(&tmod, "t").unwrap();
    let mut x: Vec<f64> = (0..n).map(|i| ((i as f64)*0.37).sin()).collect();
    for k in 0..60 {
        let jx = &jfull * super::dense::col(&x);
        let y = lu.solve(jx.as_slice(), "t").unwrap();
        let z: Vec<f64> = x.iter().zip(&y).map(|(a, b)| a - b).collect();
        let nz = super::dense::norm(&z); let nx = super::dense::norm(&x);
        if k % 10 == 9 { println!("power it {k}: rho ≈ {:.4}", nz / nx); }
        x = z.iter().map(|v| v / nz).collect();
    }
    // which dofs dominate
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &bb| x[bb].abs().total_cmp(&x[a].abs()));
    println!("dominant dofs of the divergent mode: {:?}", &idx[..12].iter().map(|&i| (i/4, i%4, x[i])).collect::<Vec<_>>());
    // full Newton from predictor with FD jacobian
    for mode in 0..3 {
        let mut eps = eps_p.clone();
        let luf = Lu::new(&jfull, "j").unwrap();
        for it in 0..12 {
            let r = res(&eps);
            let dx = match mode { 0 => lu.solve(&r, "t").unwrap(), 1 => luf.solve(&r, "j").unwrap(), _ => Lu::new(&fdjac(&eps), "j").unwrap().solve(&r, "j").unwrap() };
            if it == 0 { top(&dx, "dx0"); top(&r, "r0"); }
            let dm = dx.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            for (e, d) in eps.iter_mut().zip(&dx) { *e -= d; }
            let em = eps.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            println!("mode {mode} it {it}: |r| {:.3e} rel inc {:.3e}", super::dense::norm(&r), dm / em);
        }
    }
}
