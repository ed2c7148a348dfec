//! Fuzz target `frame_processor`: `contactus_core::FrameProcessor::process` on a sequence of
//! arbitrary u8 / u16 / f32 frame views (dimensions from the input, at most 512 rows and a few
//! columns past MAX_COLUMNS, either layout), arbitrary timestamps (NaN, infinite, backwards)
//! and indentation hints, with the paper's parameters or a variant the input picks (localizer,
//! direction, thresholds with hysteresis and debounce, fit width, span).
//!
//! Checks: nothing panics; `FrameView::new` refuses exactly the empty, too wide or wrongly
//! sized views; `process` errs exactly when a pixel or the time is not finite, and then leaves
//! the contact state and sequence number alone; a measurement has the time it was given, the
//! next sequence number, a finite `peak` equal to the largest column sum of a brute-force
//! oracle (exact for integer pixels), the contact state of the documented hysteresis/debounce
//! rule, a localisation only in contact, and a localisation's `a`, `b`, `residual` finite and
//! `theta` within the probe span `[-span/2, span/2]`. The contact-state rule includes the
//! configured localiser's gate: with `onset` or `lowest` a frame without a coupled region counts
//! as a peak of 0. The model lives in `frame_processor_model.rs`, which a normal `cargo test`
//! (`tests/tests/suite/fuzz_corpus.rs`) also runs over `fuzz/corpus/frame_processor/`.
#![no_main]

mod frame_processor_model;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    frame_processor_model::check(data);
});
