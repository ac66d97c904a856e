use aero_node::beam::{BeamGeometry, BeamMotion};
use aero_node::config::AeroConfig;
use aero_node::uvlm::UvlmModel;
use nalgebra::Vector3;
fn main() {
    let g = BeamGeometry::from_points(&[Vector3::new(0.0,-5.0,0.0), Vector3::new(0.0,5.0,0.0)]);
    let cfg = AeroConfig::from_toml("[[surfaces]]\nname=\"w\"\nnodes=[0,1]\nchord=1.0\nchordwise_panels=1\n[uvlm]\nstart=\"steady\"\nwake_rows=5").unwrap();
    let mut m = UvlmModel::new(&cfg, g.clone(), Vector3::new(10.0,0.0,0.2), 1.0, 0.1, &|_| unreachable!()).unwrap();
    let r = m.initial(&BeamMotion::at_rest(&g), &Default::default()).unwrap();
    println!("gamma {:?} wake {:?}", m.state.gamma, m.state.wakes[0]);
    println!("total {:?}", r.total_force);
    let st = m.lattices[0].state(&g, &BeamMotion::at_rest(&g));
    let kutta = vec![vec![[st.vertices[2], st.vertices[3], st.vertices[3]+Vector3::new(1000.0,0.0,0.0), st.vertices[2]+Vector3::new(1000.0,0.0,0.0)]]];
    let geo = aero_node::uvlm::aic::SolveGeometry { lattices: &m.lattices, states: &[st.clone()], kutta_rings: &kutta, core: 1e-4 };
    println!("A = {:?}", geo.matrix());
}
