//! The probe thread's fan stage (`[image.fan]`): scan-converted fan images in, scan-line
//! frames out, through `contactus_images::fan::FanTable` (see `FanStage`).

use super::probe::{FrameData, PixelsRef};
use crate::config::FanSection;
use contactus_core::Layout;
use contactus_images::fan::FanTable;

/// The probe thread's fan stage (`[image.fan]`): fan images in, scan-line frames out. The
/// table and the output buffers are made once, for the configured size or else the first
/// frame's; after that a frame costs the resampling and no allocation. A frame of another
/// size, or one for which no table can be built, is refused with an event.
pub(crate) struct FanStage {
    section: FanSection,
    table: Option<FanTable>,
    /// The frame size for which building the table failed, and why (not retried).
    unusable: Option<((usize, usize), String)>,
    out_u8: Vec<u8>,
    out_u16: Vec<u16>,
    out_f32: Vec<f32>,
    /// The stream's physical spacing (OpenIGTLink IMAGE header or metadata), mm per pixel:
    /// fills `spacing_mm` when the configuration leaves it unset.
    stream_spacing: Option<[f64; 2]>,
}

impl FanStage {
    pub(crate) fn new(section: FanSection) -> Self {
        let mut stage = Self {
            section,
            table: None,
            unusable: None,
            out_u8: Vec::new(),
            out_u16: Vec::new(),
            out_f32: Vec::new(),
            stream_spacing: None,
        };
        if let (Some(w), Some(h)) = (section.width, section.height) {
            // Checked when the configuration was loaded; an error here is reported per frame.
            let _ = stage.build(w, h);
        }
        stage
    }

    fn build(&mut self, width: usize, height: usize) -> Result<(), String> {
        let s = &self.section;
        let geometry = match (s.spacing_mm, self.stream_spacing) {
            (Some(v), _) => s.geometry_with_spacing(v.xz()),
            (None, Some(v)) => s.geometry_with_spacing(v),
            // Not remembered as unusable: a later frame may carry the spacing.
            (None, None) => {
                return Err("image.fan.spacing_mm is not set and the frames carry no physical spacing (OpenIGTLink IMAGE header or metadata): set spacing_mm".into());
            }
        };
        match FanTable::new(&geometry, width, height, s.lines, s.samples) {
            Ok(t) => {
                let n = s.lines * s.samples;
                (self.out_u8, self.out_u16, self.out_f32) = (vec![0; n], vec![0; n], vec![0.0; n]);
                self.table = Some(t);
                Ok(())
            }
            Err(e) => {
                let why = format!("image.fan does not fit the {width}x{height} frames: {e}");
                self.unusable = Some(((width, height), why.clone()));
                Err(why)
            }
        }
    }

    /// What the stage makes of the stream's spacing (`Ok`: physical, mm per pixel; `Err`: why
    /// not), as an event line `(level, message)`; `from` says where it was read. Before the
    /// table is built, a physical spacing fills an unset `spacing_mm`.
    pub(crate) fn stream_spacing(
        &mut self,
        spacing: Result<[f64; 2], String>,
        from: &str,
        origin: [f64; 3],
    ) -> (&'static str, String) {
        let configured = self.section.spacing_mm.map(crate::config::SpacingValue::xz);
        let origin = format!("first pixel at ({:.3}, {:.3}, {:.3}) mm", origin[0], origin[1], origin[2]);
        match (configured, spacing) {
            (None, Ok(v)) if self.table.is_none() => {
                self.stream_spacing = Some(v);
                (
                    "info",
                    format!("image.fan: spacing {v:?} mm from {from} used (spacing_mm not set); {origin}"),
                )
            }
            (None, Ok(v)) => (
                "warn",
                format!(
                    "image.fan: spacing {v:?} mm from {from} ignored: the table was built with {:?} mm",
                    self.stream_spacing
                ),
            ),
            (None, Err(why)) => (
                "warn",
                format!(
                    "image.fan: the spacing from {from} is ignored: {why}; frames are refused until image.fan.spacing_mm is set"
                ),
            ),
            (Some(c), Ok(v)) if v.iter().zip(&c).all(|(a, b)| (a - b).abs() <= 0.01 * b) => (
                "info",
                format!(
                    "image.fan: spacing {v:?} mm from {from} agrees with spacing_mm {c:?} (used); {origin}"
                ),
            ),
            (Some(c), Ok(v)) => (
                "warn",
                format!(
                    "image.fan: spacing {v:?} mm from {from} differs from spacing_mm {c:?}; the configuration's is used"
                ),
            ),
            (Some(c), Err(why)) => (
                "info",
                format!("image.fan: the spacing from {from} is ignored: {why}; spacing_mm {c:?} used"),
            ),
        }
    }

    /// Resamples a fan frame of `cols x rows` (row-major) into the stage's buffers.
    pub(crate) fn convert(
        &mut self,
        pixels: PixelsRef<'_>,
        rows: usize,
        cols: usize,
    ) -> Result<FrameData<'_>, String> {
        if self.table.is_none() {
            match &self.unusable {
                Some((size, why)) if *size == (cols, rows) => return Err(why.clone()),
                _ => self.build(cols, rows)?,
            }
        }
        let Some(table) = &self.table else { return Err("image.fan: no table".into()) };
        table.check_size(cols, rows).map_err(|e| format!("frame refused: {e}"))?;
        let r = match pixels {
            PixelsRef::U8(p) => table.convert(p, &mut self.out_u8).map(|()| PixelsRef::U8(&self.out_u8)),
            PixelsRef::U16(p) => table.convert(p, &mut self.out_u16).map(|()| PixelsRef::U16(&self.out_u16)),
            PixelsRef::F32(p) => table.convert(p, &mut self.out_f32).map(|()| PixelsRef::F32(&self.out_f32)),
        };
        let pixels = r.map_err(|e| format!("frame refused: {e}"))?;
        Ok(FrameData { pixels, rows: table.samples(), cols: table.lines(), layout: Layout::ScanLineMajor })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config;
    use std::path::Path;

    #[test]
    fn fan_stage_takes_a_physical_stream_spacing_only_when_spacing_mm_is_unset() {
        let text = "[image.fan]\napex = [319.5, -150.0]\nradius_start_mm = 50\nradius_stop_mm = 150\n\
                    theta_start_deg = -24\ntheta_stop_deg = 24\n";
        let section = config::parse(text, Path::new(".")).unwrap().fan.unwrap();
        assert_eq!(section.spacing_mm, None);
        let pixels = vec![0u8; 640 * 480];
        // No spacing yet: frames are refused, saying what to set.
        let mut stage = FanStage::new(section);
        let e = stage.convert(PixelsRef::U8(&pixels), 480, 640).err().unwrap();
        assert!(e.contains("image.fan.spacing_mm is not set"), "{e}");
        // A placeholder is ignored (a warning), a physical spacing is used.
        let (level, m) = stage.stream_spacing(Err("a placeholder".into()), "the IMAGE header", [0.0; 3]);
        assert_eq!(level, "warn");
        assert!(m.contains("ignored: a placeholder"), "{m}");
        let (level, m) = stage.stream_spacing(Ok([0.3, 0.3]), "the IMAGE header", [1.0, 2.0, 3.0]);
        assert_eq!(level, "info");
        assert!(
            m.contains("spacing [0.3, 0.3] mm from the IMAGE header used")
                && m.contains("(1.000, 2.000, 3.000)"),
            "{m}"
        );
        assert!(stage.convert(PixelsRef::U8(&pixels), 480, 640).is_ok());
        // With spacing_mm given, the configuration's wins and a disagreeing header is a warning.
        let given = config::parse(&format!("{text}spacing_mm = 0.3\n"), Path::new(".")).unwrap().fan.unwrap();
        let mut stage = FanStage::new(given);
        let (level, m) = stage.stream_spacing(Ok([0.25, 0.25]), "the IMAGE header", [0.0; 3]);
        assert_eq!(level, "warn");
        assert!(m.contains("differs from spacing_mm [0.3, 0.3]"), "{m}");
        assert_eq!(stage.stream_spacing(Ok([0.3, 0.3]), "the IMAGE header", [0.0; 3]).0, "info");
    }
}
