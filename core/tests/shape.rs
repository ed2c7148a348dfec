//! The frame-shape guard against a sequence written out by hand: the first frame locks its
//! shape, every other shape is refused naming both, and the return to the locked shape is
//! reported once.

use contactus_core::shape::{FrameShape, ShapeCheck, ShapeGuard, ShapeRefused};

const FIRST: FrameShape = FrameShape { rows: 512, cols: 128 };

#[test]
fn the_first_frame_locks_its_shape_and_other_shapes_are_refused_until_it_returns() {
    let mut g = ShapeGuard::new();
    assert_eq!(g.locked(), None);
    assert_eq!(g.check(512, 128), Ok(ShapeCheck::Locked));
    assert_eq!(g.check(512, 128), Ok(ShapeCheck::Accepted));
    // The scanner's depth changes: 640 samples per line.
    let deeper = FrameShape { rows: 640, cols: 128 };
    assert_eq!(g.check(640, 128), Err(ShapeRefused { locked: FIRST, found: deeper }));
    assert!(g.refusing());
    // Rows and columns swapped is another shape too.
    assert_eq!(
        g.check(128, 512),
        Err(ShapeRefused { locked: FIRST, found: FrameShape { rows: 128, cols: 512 } })
    );
    assert_eq!(g.check(512, 128), Ok(ShapeCheck::Recovered));
    assert!(!g.refusing());
    assert_eq!(g.check(512, 128), Ok(ShapeCheck::Accepted));
    assert_eq!(g.locked(), Some(FIRST));
}

#[test]
fn a_refusal_names_both_shapes() {
    let mut g = ShapeGuard::new();
    let _ = g.check(512, 128);
    let e = g.check(400, 96).unwrap_err();
    assert_eq!(e.to_string(), "frame size changed from 512x128 to 400x96 (rows x columns)");
}

#[test]
fn the_lock_is_never_moved_by_refused_frames_whatever_the_sequence() {
    // Every sequence over three shapes: the guard accepts exactly the frames of the first
    // shape, and reports a recovery exactly after a refused frame (the oracle: a direct
    // restatement over the whole sequence).
    let shapes = [(512, 128), (640, 128), (512, 64)];
    for code in 0..3usize.pow(7) {
        let seq: Vec<(usize, usize)> = (0..7).map(|k| shapes[code / 3usize.pow(k) % 3]).collect();
        let mut g = ShapeGuard::new();
        for (i, &(r, c)) in seq.iter().enumerate() {
            let got = g.check(r, c);
            let expected = if i == 0 {
                Ok(ShapeCheck::Locked)
            } else if (r, c) != seq[0] {
                Err(ShapeRefused {
                    locked: FrameShape { rows: seq[0].0, cols: seq[0].1 },
                    found: FrameShape { rows: r, cols: c },
                })
            } else if seq[i - 1] != seq[0] {
                Ok(ShapeCheck::Recovered)
            } else {
                Ok(ShapeCheck::Accepted)
            };
            assert_eq!(got, expected, "{seq:?} at {i}");
        }
    }
}
