//! The core's fan table (`contactus_core::fan::FanTable`, built into caller-provided tap
//! storage with `libm`'s functions) against the previous formulation of the resampler — the
//! host's `Vec`-owning table built with `std`'s functions, kept below as [`previous`], the
//! oracle — bit for bit, on every frame of the scan-converted test set `fixtures/fan/` with
//! its PLUS geometry and with the generator's, as u8, u16 and f32 pixels, and at the default
//! and two other output sizes; and on pseudo-random images over pseudo-random geometries.

use std::path::Path;

use contactus_core::fan::{FanGeometry, FanPixel, FanTable, Tap, taps_needed};
use contactus_images::image_io::{Pixels, decode_image_limited, read_image_file};
use contactus_tests::{Csv, root};

/// The resampler as the host had it before it moved into the core: a `Vec` of taps computed
/// with `std`'s `sin`, `cos`, `atan2`, `hypot`, `floor` and `round`. Only the arithmetic is
/// kept (the validation is the core's, tested on its own).
mod previous {
    use contactus_core::fan::FanGeometry;

    const ONE: u32 = 1 << 14;

    #[derive(Clone, Copy, Default)]
    pub struct Tap {
        index: u32,
        w: [u16; 4],
    }

    pub struct Table {
        width: usize,
        taps: Vec<Tap>,
        pub inside: usize,
    }

    fn contains(g: &FanGeometry, col: f64, row: f64) -> bool {
        let x = (col - g.apex[0]) * g.spacing_mm[0];
        let z = (row - g.apex[1]) * g.spacing_mm[1];
        let (r, theta) = (x.hypot(z), x.atan2(z).to_degrees());
        let (er, et) = (1e-9 * g.radius_stop_mm, 1e-9 * 90.0);
        r >= g.radius_start_mm - er
            && r <= g.radius_stop_mm + er
            && theta >= g.theta_start_deg - et
            && theta <= g.theta_stop_deg + et
    }

    fn pixel_at(g: &FanGeometry, r: f64, theta: f64) -> [f64; 2] {
        [g.apex[0] + r * theta.sin() / g.spacing_mm[0], g.apex[1] + r * theta.cos() / g.spacing_mm[1]]
    }

    fn weights(fx: f64, fy: f64, inside: [bool; 4]) -> Option<[u16; 4]> {
        let mut exact = [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy];
        for (e, &i) in exact.iter_mut().zip(&inside) {
            if !i {
                *e = 0.0;
            }
        }
        let total: f64 = exact.iter().sum();
        if total <= 1e-9 {
            let near = [(fx + fy), (1.0 - fx + fy), (fx + 1.0 - fy), (2.0 - fx - fy)];
            let k = (0..4).filter(|&k| inside[k]).min_by(|&a, &b| near[a].total_cmp(&near[b]))?;
            let mut w = [0u16; 4];
            w[k] = ONE as u16;
            return Some(w);
        }
        Some(quantise(exact.map(|e| e / total)))
    }

    fn quantise(exact: [f64; 4]) -> [u16; 4] {
        let mut w = exact.map(|e| (e * f64::from(ONE)).round().clamp(0.0, f64::from(ONE)) as u32);
        let sum: u32 = w.iter().sum();
        let largest = (0..4).max_by(|&a, &b| w[a].cmp(&w[b])).unwrap_or(0);
        w[largest] = (w[largest] + ONE).saturating_sub(sum);
        w.map(|v| v as u16)
    }

    pub fn table(g: &FanGeometry, width: usize, height: usize, lines: usize, samples: usize) -> Table {
        let (t0, t1) = (g.theta_start_deg.to_radians(), g.theta_stop_deg.to_radians());
        let (r0, r1) = (g.radius_start_mm, g.radius_stop_mm);
        let (w_max, h_max) = ((width - 1) as f64, (height - 1) as f64);
        let mut taps = Vec::with_capacity(lines * samples);
        let mut inside = 0;
        for j in 0..lines {
            let theta = t0 + (t1 - t0) * j as f64 / (lines - 1) as f64;
            for m in 0..samples {
                let r = r0 + (r1 - r0) * m as f64 / (samples - 1) as f64;
                let [x, y] = pixel_at(g, r, theta);
                if !((0.0..=w_max).contains(&x) && (0.0..=h_max).contains(&y)) {
                    taps.push(Tap::default());
                    continue;
                }
                let (c0, row0) = ((x.floor() as usize).min(width - 2), (y.floor() as usize).min(height - 2));
                let in_fan = [(c0, row0), (c0 + 1, row0), (c0, row0 + 1), (c0 + 1, row0 + 1)]
                    .map(|(c, r)| contains(g, c as f64, r as f64));
                let index = (row0 * width + c0) as u32;
                match weights(x - c0 as f64, y - row0 as f64, in_fan) {
                    Some(w) => {
                        taps.push(Tap { index, w });
                        inside += 1;
                    }
                    None => taps.push(Tap::default()),
                }
            }
        }
        Table { width, taps, inside }
    }

    /// What the previous `FanPixel::blend` computed.
    pub trait Blend: Copy + Default {
        fn blend(p: [Self; 4], w: [u16; 4]) -> Self;
    }
    fn blend_int<P: Copy + Into<u32>>(p: [P; 4], w: [u16; 4]) -> u32 {
        let s: u32 = p.iter().zip(w).map(|(&p, w)| u32::from(w) * p.into()).sum();
        (s + ONE / 2) >> 14
    }
    impl Blend for u8 {
        fn blend(p: [Self; 4], w: [u16; 4]) -> Self {
            blend_int(p, w) as u8
        }
    }
    impl Blend for u16 {
        fn blend(p: [Self; 4], w: [u16; 4]) -> Self {
            blend_int(p, w) as u16
        }
    }
    impl Blend for f32 {
        fn blend(p: [Self; 4], w: [u16; 4]) -> Self {
            let s = f32::from(w[0]) * p[0]
                + f32::from(w[1]) * p[1]
                + f32::from(w[2]) * p[2]
                + f32::from(w[3]) * p[3];
            s * (1.0 / ONE as f32)
        }
    }

    pub fn convert<P: Blend>(t: &Table, image: &[P]) -> Vec<P> {
        t.taps
            .iter()
            .map(|tap| {
                let i = tap.index as usize;
                P::blend([image[i], image[i + 1], image[i + t.width], image[i + t.width + 1]], tap.w)
            })
            .collect()
    }
}

/// Bit patterns, so that f32 outputs compare bit for bit (and NaN would not hide).
trait Bits: Copy {
    fn bits(self) -> u32;
}
impl Bits for u8 {
    fn bits(self) -> u32 {
        u32::from(self)
    }
}
impl Bits for u16 {
    fn bits(self) -> u32 {
        u32::from(self)
    }
}
impl Bits for f32 {
    fn bits(self) -> u32 {
        self.to_bits()
    }
}

fn core_table(g: &FanGeometry, w: usize, h: usize, lines: usize, samples: usize) -> FanTable<Vec<Tap>> {
    let n = taps_needed(lines, samples).unwrap();
    FanTable::build(g, w, h, lines, samples, vec![Tap::EMPTY; n]).unwrap()
}

/// Every output sample of the core's table equals the previous one's, bit for bit; returns
/// the number of non-zero samples (so that a test can check it compared something).
fn assert_bit_identical<P: FanPixel + previous::Blend + Bits>(
    what: &str,
    core: &FanTable<Vec<Tap>>,
    old: &previous::Table,
    image: &[P],
) -> usize {
    let mut out = vec![P::default(); core.lines() * core.samples()];
    core.convert(image, &mut out).unwrap();
    let expected = previous::convert(old, image);
    assert_eq!(out.len(), expected.len(), "{what}");
    let differ: Vec<usize> = (0..out.len()).filter(|&i| out[i].bits() != expected[i].bits()).collect();
    assert!(
        differ.is_empty(),
        "{what}: {} of {} samples differ, the first at {} (line {}, sample {})",
        differ.len(),
        out.len(),
        differ[0],
        differ[0] / core.samples(),
        differ[0] % core.samples()
    );
    out.iter().filter(|v| v.bits() != 0).count()
}

fn image(path: &Path) -> (Vec<u8>, usize, usize) {
    let bytes = read_image_file(path).unwrap();
    let f = decode_image_limited(&bytes, 8192, 8192).unwrap();
    let Pixels::U8(p) = &f.pixels else { panic!("{}: not 8-bit", path.display()) };
    (p.to_vec(), f.cols, f.rows)
}

#[test]
fn every_test_set_frame_resamples_bit_identically_to_the_previous_formulation() {
    let dir = root().join("fixtures/fan");
    assert!(
        dir.join("manifest.csv").is_file(),
        "fixtures/fan/manifest.csv is missing: see fixtures/fan/README.md (tools/fan_testset.py)"
    );
    let csv = Csv::read(&dir.join("manifest.csv"));
    let f = |k: &str| csv.f64s(k);
    let (ax, ay, sx, sy) = (f("apex_x"), f("apex_y"), f("sx"), f("sy"));
    let (r0, r1, t0, t1) =
        (f("radius_start_mm"), f("radius_stop_mm"), f("theta_start_deg"), f("theta_stop_deg"));
    let (mut frames, mut lit) = (0, 0);
    for (i, (set, files)) in csv.col("set").iter().zip(csv.col("files")).enumerate() {
        let plus = contactus_images::plus::read(&dir.join(csv.col("plus")[i])).unwrap();
        let truth = FanGeometry {
            apex: [ax[i], ay[i]],
            spacing_mm: [sx[i], sy[i]],
            radius_start_mm: r0[i],
            radius_stop_mm: r1[i],
            theta_start_deg: t0[i],
            theta_stop_deg: t1[i],
        };
        let (_, w, h) = image(&dir.join(files.split(';').next().unwrap()));
        for (name, g) in [("PLUS", plus.geometry), ("generator", truth)] {
            for (lines, samples) in [(128, 512), (64, 256), (200, 333)] {
                let core = core_table(&g, w, h, lines, samples);
                let old = previous::table(&g, w, h, lines, samples);
                assert_eq!(core.inside(), old.inside, "{set} {name} {lines}x{samples}: samples inside");
                for file in files.split(';') {
                    let (px, fw, fh) = image(&dir.join(file));
                    assert_eq!((fw, fh), (w, h), "{file}");
                    let what = format!("{file} ({name} geometry, {lines}x{samples})");
                    lit += assert_bit_identical(&format!("{what} u8"), &core, &old, &px);
                    let px16: Vec<u16> = px.iter().map(|&v| u16::from(v) * 257).collect();
                    assert_bit_identical(&format!("{what} u16"), &core, &old, &px16);
                    let pxf: Vec<f32> = px.iter().map(|&v| f32::from(v) / 7.0).collect();
                    assert_bit_identical(&format!("{what} f32"), &core, &old, &pxf);
                    frames += 1;
                }
            }
        }
    }
    // Every file of the manifest, each under two geometries and three output sizes.
    let files: usize = csv.col("files").iter().map(|f| f.split(';').count()).sum();
    assert!(files >= 50, "{files} files in the manifest");
    assert_eq!(frames, files * 6, "frames compared");
    assert!(lit > frames * 1000, "only {lit} non-zero samples over {frames} frames");
}

/// A small deterministic generator (SplitMix64) for images and geometries.
struct Mix(u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn random_geometries_and_images_resample_bit_identically_to_the_previous_formulation() {
    let mut rng = Mix(0x00C0_FFEE);
    let mut built = 0;
    for _ in 0..40 {
        let (w, h) = (200 + (rng.next() % 500) as usize, 150 + (rng.next() % 400) as usize);
        let s = rng.uniform(0.05, 0.5);
        let aniso = if rng.next().is_multiple_of(3) { rng.uniform(0.7, 1.4) } else { 1.0 };
        let half = rng.uniform(10.0, 45.0);
        let skew = rng.uniform(-8.0, 8.0);
        let r_start = rng.uniform(5.0, 60.0);
        let g = FanGeometry {
            apex: [rng.uniform(0.3, 0.7) * (w - 1) as f64, rng.uniform(-1.0, 0.0) * r_start / (s * aniso)],
            spacing_mm: [s, s * aniso],
            radius_start_mm: r_start,
            radius_stop_mm: r_start + rng.uniform(0.6, 1.1) * h as f64 * s * aniso,
            theta_start_deg: -half + skew,
            theta_stop_deg: half + skew,
        };
        let (lines, samples) = (2 + (rng.next() % 255) as usize, 2 + (rng.next() % 700) as usize);
        let n = taps_needed(lines, samples).unwrap();
        let Ok(core) = FanTable::build(&g, w, h, lines, samples, vec![Tap::EMPTY; n]) else { continue };
        let old = previous::table(&g, w, h, lines, samples);
        assert_eq!(core.inside(), old.inside, "{g:?}");
        let px: Vec<u8> = (0..w * h).map(|_| rng.next() as u8).collect();
        assert!(assert_bit_identical(&format!("{g:?} u8"), &core, &old, &px) > 0);
        let pxf: Vec<f32> = (0..w * h).map(|_| rng.uniform(-1e3, 1e3) as f32).collect();
        assert_bit_identical(&format!("{g:?} f32"), &core, &old, &pxf);
        built += 1;
    }
    assert!(built >= 30, "only {built} of 40 random geometries built a table");
}

#[test]
fn a_table_in_fixed_storage_equals_one_in_a_vec_and_short_storage_is_refused() {
    let g = FanGeometry {
        apex: [99.5, -40.0],
        spacing_mm: [0.5, 0.5],
        radius_start_mm: 20.0,
        radius_stop_mm: 90.0,
        theta_start_deg: -30.0,
        theta_stop_deg: 30.0,
    };
    let (w, h) = (200, 150);
    let px: Vec<u8> = (0..w * h).map(|i| (i * 7 % 251) as u8).collect();
    let vec = core_table(&g, w, h, 32, 64);
    // A board's storage: an array larger than the table, the rest unused.
    let fixed = FanTable::build(&g, w, h, 32, 64, [Tap::EMPTY; 32 * 64 + 5]).unwrap();
    let (mut a, mut b) = (vec![0u8; 32 * 64], vec![0u8; 32 * 64]);
    vec.convert(&px, &mut a).unwrap();
    fixed.convert(&px, &mut b).unwrap();
    assert_eq!(a, b);
    assert!(a.iter().any(|&v| v != 0));
    let short = FanTable::build(&g, w, h, 32, 64, [Tap::EMPTY; 32 * 64 - 1]).unwrap_err();
    assert_eq!(short.to_string(), "fan table storage of 2047 taps where 2048 are needed");
}
