//! Cost of one 512 x 128 frame of each pixel model (a probe pressed 3 mm at 12 deg roll).
//!
//! `cargo bench -p contactus-sim --bench bmode`

use contactus_sim::bmode::{BModeModel, BModeParams, PIXELS, Renderer};
use contactus_sim::bmode_physics::PhysicsParams;
use contactus_sim::phantom::{LINES, line_angle};
use criterion::{Criterion, criterion_group, criterion_main};

fn frames(c: &mut Criterion) {
    let (r, span, d, roll) = (0.050, 48f64.to_radians(), 0.003, 12f64.to_radians());
    let pen: [f64; LINES] = std::array::from_fn(|k| d - r * (1.0 - (line_angle(k, span) - roll).cos()));
    let mut g = c.benchmark_group("bmode_frame");
    for (name, model) in [
        ("simple", BModeModel::Simple),
        ("physics_fast", BModeModel::Physics(PhysicsParams::fast().with_ring(true))),
        ("physics_faithful", BModeModel::Physics(PhysicsParams::faithful().with_ring(true))),
    ] {
        let mut synth = Renderer::new(model, BModeParams::default(), r, span, 1);
        let mut px = vec![0u8; PIXELS];
        g.bench_function(name, |b| b.iter(|| synth.render(std::hint::black_box(&pen), &mut px)));
    }
    g.finish();
}

criterion_group!(benches, frames);
criterion_main!(benches);
