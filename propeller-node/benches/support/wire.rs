//! What the benches read off the wire.

use schemas::v1;

/// Positions, strengths and cores of a `ParticleField`.
pub type Field = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<f64>);

/// The particles of `p` as positions, strengths and cores.
pub fn particle_field(p: &v1::ParticleField) -> Field {
    let n = p.count as usize;
    let v3 = |a: &[f64], i: usize| [a[3 * i], a[3 * i + 1], a[3 * i + 2]];
    (
        (0..n).map(|i| v3(&p.position, i)).collect(),
        (0..n).map(|i| v3(&p.strength, i)).collect(),
        p.sigma.clone(),
    )
}
