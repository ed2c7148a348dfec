//! Replays `fixtures/sim-rolling/` (written by `contactus fixtures`) through `contactus-core`
//! and requires bit-identical outputs: every frame's measurement for every estimator, and
//! every cycle's torques and contact point from a fresh controller fed the recorded inputs.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use contactus_core::config::Localizer;
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use contactus_core::{
    Controller, FrameProcessor, FrameView, Layout, Measurement, Params, Reference, RobotInput,
};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/sim-rolling")
}

/// A CSV file as header -> column index and rows of fields.
fn csv(path: &Path) -> (HashMap<String, usize>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header = lines.next().expect("header");
    let idx = header.split(',').enumerate().map(|(i, h)| (h.to_string(), i)).collect();
    let rows = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    (idx, rows)
}

fn num(row: &[String], idx: &HashMap<String, usize>, name: &str) -> f64 {
    let s = &row[*idx.get(name).unwrap_or_else(|| panic!("column {name}"))];
    s.parse().unwrap_or_else(|e| panic!("{name} = {s:?}: {e}"))
}

fn nums<const N: usize>(row: &[String], idx: &HashMap<String, usize>, prefix: &str) -> [f64; N] {
    std::array::from_fn(|i| num(row, idx, &format!("{prefix}{i}")))
}

/// Decodes an 8-bit binary PGM into (width, height, row-major pixels).
fn pgm(bytes: &[u8]) -> (usize, usize, Vec<u8>) {
    let mut fields = Vec::new();
    let mut pos = 2;
    assert_eq!(&bytes[..2], b"P5");
    while fields.len() < 3 {
        while bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        fields
            .push(std::str::from_utf8(&bytes[start..pos]).expect("ascii").parse::<usize>().expect("number"));
    }
    pos += 1;
    assert_eq!(fields[2], 255);
    let (w, h) = (fields[0], fields[1]);
    assert_eq!(bytes.len() - pos, w * h, "raster size");
    (w, h, bytes[pos..].to_vec())
}

fn params() -> Params {
    let text = std::fs::read_to_string(dir().join("params.json")).expect("params.json");
    serde_json::from_str(&text).expect("params")
}

fn same(a: f64, b: f64, what: &str) {
    assert_eq!(a.to_bits(), b.to_bits(), "{what}: replayed {a:?}, fixture {b:?}");
}

fn check_measurement(m: &Measurement, row: &[String], idx: &HashMap<String, usize>, name: &str, what: &str) {
    same(m.peak, num(row, idx, &format!("{name}_peak")), &format!("{what} peak"));
    assert_eq!(u8::from(m.contact).to_string(), row[idx[&format!("{name}_contact")]], "{what} contact");
    let theta_field = &row[idx[&format!("{name}_theta_rad")]];
    match m.loc {
        Some(l) => {
            same(l.a, num(row, idx, &format!("{name}_a")), &format!("{what} a"));
            same(l.b, num(row, idx, &format!("{name}_b")), &format!("{what} b"));
            same(l.residual, num(row, idx, &format!("{name}_residual")), &format!("{what} residual"));
            assert_eq!(l.valid.to_string(), row[idx[&format!("{name}_valid")]], "{what} valid");
            same(l.theta, num(row, idx, &format!("{name}_theta_rad")), &format!("{what} theta"));
        }
        None => {
            assert!(theta_field.is_empty(), "{what}: no localisation replayed, fixture has {theta_field}")
        }
    }
}

/// Replays the frames; returns the parabola measurements in frame order.
fn replay_frames() -> Vec<Option<Measurement>> {
    let p = params();
    let (idx, rows) = csv(&dir().join("frames.csv"));
    assert_eq!(rows.len(), 20, "frames in the fixture");
    let mut out = Vec::new();
    for (name, l) in [("parabola", Localizer::Parabola), ("edges", Localizer::Edges)] {
        let mut params = p;
        params.image.localizer = l;
        let mut proc = FrameProcessor::new(&params);
        for row in &rows {
            let bytes = std::fs::read(dir().join(&row[idx["file"]])).expect("frame file");
            let (w, h, px) = pgm(&bytes);
            let view = FrameView::new(&px, h, w, Layout::RowMajor).expect("frame shape");
            let m = proc.process(&view, num(row, &idx, "t_acq_s")).expect("finite frame");
            check_measurement(&m, row, &idx, name, &format!("{name} frame {}", row[0]));
            if l == Localizer::Parabola {
                out.push(Some(m));
            }
        }
    }
    out
}

#[test]
fn every_fixture_frame_gives_bit_identical_measurements_for_every_estimator() {
    let m = replay_frames();
    // The sequence is a real rolling contact: in contact throughout and theta_C spanning
    // both sides.
    let thetas: Vec<f64> = m.iter().flatten().filter_map(|m| m.loc.map(|l| l.theta)).collect();
    assert!(thetas.len() >= 18, "{} frames localised", thetas.len());
    assert!(thetas.iter().any(|&t| t > 0.1) && thetas.iter().any(|&t| t < -0.1), "{thetas:?}");
}

#[test]
fn a_fresh_controller_fed_the_fixture_inputs_gives_bit_identical_step_outputs() {
    let params = params();
    let measurements = replay_frames();
    let mut ctl = Controller::<1024>::new(&params).expect("params");
    let (sidx, srows) = csv(&dir().join("surface.csv"));
    for r in &srows {
        let p = [num(r, &sidx, "x_m"), num(r, &sidx, "y_m"), num(r, &sidx, "z_m")];
        ctl.surface_mut().push(p).expect("surface capacity");
    }
    let (idx, rows) = csv(&dir().join("steps.csv"));
    assert_eq!(rows.len(), 200, "cycles in the fixture");
    let mut accepted = 0;
    for row in &rows {
        for i in row[idx["frames"]].split_whitespace() {
            let i: usize = i.parse().expect("frame index");
            if let Some(m) = measurements[i] {
                ctl.accept(&m);
                accepted += 1;
            }
        }
        let input = RobotInput {
            t: num(row, &idx, "t"),
            q: Vec7::from(nums::<7>(row, &idx, "q")),
            dq: Vec7::from(nums::<7>(row, &idx, "dq")),
            o_p_e: Vec3::from(nums::<3>(row, &idx, "o_p_e")),
            o_r_e: Mat3::from_column_slice(&nums::<9>(row, &idx, "o_r_e")),
            j_e: Jac::from_column_slice(&nums::<42>(row, &idx, "j_e")),
            o_f_ext: Vec6::from(nums::<6>(row, &idx, "o_f_ext")),
            coriolis: Vec7::from(nums::<7>(row, &idx, "coriolis")),
        };
        let reference = Reference {
            o_p_d: Vec3::from(nums::<3>(row, &idx, "o_p_d")),
            o_r_d: Mat3::from_column_slice(&nums::<9>(row, &idx, "o_r_d")),
            o_twist_d: Vec6::from(nums::<6>(row, &idx, "o_twist_d")),
        };
        let out = ctl.step(&input, &reference);
        let k = &row[0];
        for (i, (a, b)) in out.tau.iter().zip(nums::<7>(row, &idx, "tau")).enumerate() {
            same(*a, b, &format!("cycle {k} tau{i}"));
        }
        for (i, (a, b)) in out.diag.o_p_c.iter().zip(nums::<3>(row, &idx, "o_p_c")).enumerate() {
            same(*a, b, &format!("cycle {k} o_p_c{i}"));
        }
        same(out.diag.theta, num(row, &idx, "theta"), &format!("cycle {k} theta"));
        same(out.diag.theta_dot, num(row, &idx, "theta_dot"), &format!("cycle {k} theta_dot"));
        same(out.diag.estimate.weight, num(row, &idx, "weight"), &format!("cycle {k} weight"));
        let fault = out.diag.fault.map(|f| format!("{f:?}")).unwrap_or_default();
        assert_eq!(fault, row[idx["fault"]], "cycle {k} fault");
    }
    assert!(accepted >= 1, "the window holds at least one frame delivery");
}
