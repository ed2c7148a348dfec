//! Renders frames of each pixel model for a pressed probe and writes them as 8-bit PNGs
//! (128 columns x 512 rows, row-major, as `tools/simus_frames.py` writes its references).
//!
//! ```text
//! cargo run --release -p contactus-sim --example bmode_frames -- OUTDIR d_mm roll_deg [seed]
//! ```
//!
//! Writes `simple.png`, `fast.png`, `fast_ring.png`, `faithful.png`, `faithful_ring.png`.

use contactus_sim::bmode::{BModeModel, BModeParams, PIXELS, ROWS, Renderer};
use contactus_sim::bmode_physics::PhysicsParams;
use contactus_sim::phantom::{LINES, line_angle};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = std::path::PathBuf::from(args.get(1).ok_or("usage: OUTDIR d_mm roll_deg [seed]")?);
    let d: f64 = args.get(2).ok_or("d_mm")?.parse::<f64>()? * 1e-3;
    let roll: f64 = args.get(3).ok_or("roll_deg")?.parse::<f64>()?.to_radians();
    let seed: u64 = args.get(4).map_or(Ok(1), |s| s.parse())?;
    let (r, span) = (0.050, 48f64.to_radians());
    // The arc pressed `d` into a flat surface whose normal is tilted by `roll` (the lowest arc
    // point at arc angle `roll`).
    let pen: [f64; LINES] = std::array::from_fn(|k| d - r * (1.0 - (line_angle(k, span) - roll).cos()));
    std::fs::create_dir_all(&out)?;
    let models = [
        ("simple", BModeModel::Simple),
        ("fast", BModeModel::Physics(PhysicsParams::fast())),
        ("fast_ring", BModeModel::Physics(PhysicsParams::fast().with_ring(true))),
        ("faithful", BModeModel::Physics(PhysicsParams::faithful())),
        ("faithful_ring", BModeModel::Physics(PhysicsParams::faithful().with_ring(true))),
    ];
    for (name, model) in models {
        let mut synth = Renderer::new(model, BModeParams::default(), r, span, seed);
        let mut px = vec![0u8; PIXELS];
        let t0 = std::time::Instant::now();
        synth.render(&pen, &mut px);
        let dt = t0.elapsed();
        // Scan-line-major to row-major.
        let rows: Vec<u8> =
            (0..ROWS).flat_map(|m| (0..LINES).map(move |j| (m, j))).map(|(m, j)| px[j * ROWS + m]).collect();
        let file = std::fs::File::create(out.join(format!("{name}.png")))?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), LINES as u32, ROWS as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header()?.write_image_data(&rows)?;
        println!("{name}: {:.2} ms", dt.as_secs_f64() * 1e3);
    }
    Ok(())
}
