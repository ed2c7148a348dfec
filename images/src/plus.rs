//! PLUS device-set configuration files: the fan geometry of a curvilinear probe read from
//! the `ScanConversion` element of `vtkPlusUsScanConvertCurvilinear`, instead of typed.
//!
//! PLUS (the toolkit behind most OpenIGTLink ultrasound streams) describes how it scan-converts
//! a curvilinear probe's lines in its XML configuration:
//!
//! ```xml
//! <PlusConfiguration>
//!   <DataCollection>
//!     <Device Id="VideoDevice" ...>
//!       <OutputChannels><OutputChannel Id="VideoStream"><RfProcessing>
//!         <ScanConversion TransducerGeometry="CURVILINEAR"
//!           RadiusStartMm="50" RadiusStopMm="150" ThetaStartDeg="-24" ThetaStopDeg="24"
//!           OutputImageSizePixel="640 480" OutputImageSpacingMmPerPixel="0.3 0.3"
//!           TransducerCenterPixel="320 166.667" />
//!       </RfProcessing></OutputChannel></OutputChannels>
//!     </Device>
//!   </DataCollection>
//! </PlusConfiguration>
//! ```
//!
//! The element may sit anywhere in the document (`.../RfProcessing/ScanConversion`,
//! `.../ImageProcessingOperations/ScanConversion`); exactly one must be there. The keys map
//! onto [`FanGeometry`] as tabled in [`crate::fan`] ([`FanGeometry::from_plus`]:
//! `TransducerCenterPixel`'s y is the arc centre's row plus `RadiusStartMm / sy`, its x half a
//! pixel right of the arc centre's column). Every refusal names the file and the key.

use std::fmt;
use std::io::Read;
use std::path::Path;

use crate::fan::{FanGeometry, MAX_FAN_SIDE};

/// Largest PLUS configuration file read, bytes (1 MiB; real ones are a few tens of KiB).
pub const MAX_PLUS_CONFIG_BYTES: u64 = 1 << 20;

/// A fan read from a PLUS configuration: its geometry and the output image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlusFan {
    /// The geometry in our convention (apex, not `TransducerCenterPixel`).
    pub geometry: FanGeometry,
    /// `OutputImageSizePixel`'s width, pixels.
    pub width: usize,
    /// `OutputImageSizePixel`'s height, pixels.
    pub height: usize,
}

/// Why a PLUS configuration gives no fan: the file, the key (an attribute of
/// `ScanConversion`, the element itself, or empty for the file as a whole) and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlusError {
    /// The file, as given.
    pub file: String,
    /// The attribute or element at fault (`RadiusStopMm`, `ScanConversion`), or empty.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for PlusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "PLUS configuration {}: {}", self.file, self.message)
        } else {
            write!(f, "PLUS configuration {}: {}: {}", self.file, self.key, self.message)
        }
    }
}

impl std::error::Error for PlusError {}

/// Reads a PLUS configuration file (at most [`MAX_PLUS_CONFIG_BYTES`]) and parses it with
/// [`parse`].
///
/// # Errors
/// [`PlusError`]: the file cannot be read, is too large, is not XML, or its `ScanConversion`
/// element is missing, repeated or wrong (the key named).
pub fn read(path: &Path) -> Result<PlusFan, PlusError> {
    let file = path.display().to_string();
    let fail = |message: String| PlusError { file: file.clone(), key: String::new(), message };
    let f = std::fs::File::open(path).map_err(|e| fail(format!("cannot read: {e}")))?;
    let mut bytes = Vec::new();
    f.take(MAX_PLUS_CONFIG_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(format!("cannot read: {e}")))?;
    if bytes.len() as u64 > MAX_PLUS_CONFIG_BYTES {
        return Err(fail(format!(
            "larger than {} KiB: not a PLUS device-set configuration",
            MAX_PLUS_CONFIG_BYTES / 1024
        )));
    }
    let text = String::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8 text: {e}")))?;
    parse(&text, &file)
}

/// Parses PLUS configuration XML (`file` names it in errors): the one `ScanConversion`
/// element, `TransducerGeometry="CURVILINEAR"`, its seven numeric keys, checked.
///
/// # Errors
/// [`PlusError`] naming the key.
pub fn parse(text: &str, file: &str) -> Result<PlusFan, PlusError> {
    let fail =
        |key: &str, message: String| PlusError { file: file.to_string(), key: key.to_string(), message };
    let doc = roxmltree::Document::parse(text).map_err(|e| fail("", format!("not well-formed XML: {e}")))?;
    let found: Vec<roxmltree::Node<'_, '_>> =
        doc.descendants().filter(|n| n.is_element() && n.tag_name().name() == "ScanConversion").collect();
    let line = |n: &roxmltree::Node<'_, '_>| doc.text_pos_at(n.range().start).row;
    let el = match found.as_slice() {
        [] => {
            return Err(fail(
                "ScanConversion",
                "no ScanConversion element (expected one of vtkPlusUsScanConvertCurvilinear, e.g. under Device/OutputChannels/OutputChannel/RfProcessing)".into(),
            ));
        }
        [one] => *one,
        [a, b, ..] => {
            return Err(fail(
                "ScanConversion",
                format!(
                    "{} ScanConversion elements (lines {} and {}{}): which fan the frames have is ambiguous; keep one",
                    found.len(),
                    line(a),
                    line(b),
                    if found.len() > 2 { ", ..." } else { "" }
                ),
            ));
        }
    };
    let attr = |key: &str| {
        el.attribute(key).ok_or_else(|| fail(key, format!("missing (ScanConversion at line {})", line(&el))))
    };
    match attr("TransducerGeometry")?.trim() {
        "CURVILINEAR" => {}
        "LINEAR" => {
            return Err(fail(
                "TransducerGeometry",
                "\"LINEAR\": a linear probe's image is not a fan (vtkPlusUsScanConvertLinear); only CURVILINEAR is read".into(),
            ));
        }
        other => return Err(fail("TransducerGeometry", format!("{other:?}: expected \"CURVILINEAR\""))),
    }
    let numbers = |key: &str, n: usize| -> Result<Vec<f64>, PlusError> {
        let v = attr(key)?;
        let parts: Vec<&str> = v.split_whitespace().collect();
        if parts.len() != n {
            return Err(fail(key, format!("{v:?}: expected {n} number{}", if n == 1 { "" } else { "s" })));
        }
        parts
            .iter()
            .map(|p| match p.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                Ok(_) => Err(fail(key, format!("{v:?}: {p} is not finite"))),
                Err(_) => Err(fail(key, format!("{v:?}: {p} is not a number"))),
            })
            .collect()
    };
    let one = |key: &str| numbers(key, 1).map(|v| v[0]);
    let two = |key: &str| numbers(key, 2).map(|v| [v[0], v[1]]);
    let r0 = one("RadiusStartMm")?;
    let r1 = one("RadiusStopMm")?;
    let t0 = one("ThetaStartDeg")?;
    let t1 = one("ThetaStopDeg")?;
    let size = two("OutputImageSizePixel")?;
    let spacing = two("OutputImageSpacingMmPerPixel")?;
    let centre = two("TransducerCenterPixel")?;
    if r0 < 0.0 {
        return Err(fail("RadiusStartMm", format!("{r0}: must not be negative")));
    }
    if r1 <= r0 {
        return Err(fail("RadiusStopMm", format!("{r1} mm: must be larger than RadiusStartMm ({r0} mm)")));
    }
    if !(-90.0..=90.0).contains(&t0) {
        return Err(fail("ThetaStartDeg", format!("{t0}: must be within -90 ..= 90 deg")));
    }
    if !(-90.0..=90.0).contains(&t1) || t1 <= t0 {
        return Err(fail(
            "ThetaStopDeg",
            format!("{t1} deg: must be larger than ThetaStartDeg ({t0} deg) and at most 90"),
        ));
    }
    let side = |v: f64| v.fract() == 0.0 && (2.0..=MAX_FAN_SIDE as f64).contains(&v);
    if !(side(size[0]) && side(size[1])) {
        return Err(fail(
            "OutputImageSizePixel",
            format!("{} {}: expected two whole numbers of pixels, 2 ..= {MAX_FAN_SIDE}", size[0], size[1]),
        ));
    }
    if !(spacing[0] > 0.0 && spacing[1] > 0.0) {
        return Err(fail(
            "OutputImageSpacingMmPerPixel",
            format!("{} {}: both must be positive (mm per pixel)", spacing[0], spacing[1]),
        ));
    }
    let (width, height) = (size[0] as usize, size[1] as usize);
    let geometry = FanGeometry::from_plus(centre, spacing, [r0, r1], [t0, t1]);
    geometry.validate_for(width, height).map_err(|e| {
        fail(
            "TransducerCenterPixel",
            format!(
                "{} {}: gives the arc centre at ({:.3}, {:.3}) px: {e}",
                centre[0], centre[1], geometry.apex[0], geometry.apex[1]
            ),
        )
    })?;
    // Most of the fan must be in the image: a spacing in the wrong unit shows here.
    crate::fan::FanTable::new(&geometry, width, height, 32, 64).map_err(|e| {
        fail("OutputImageSpacingMmPerPixel", format!("{} {} with these radii: {e}", spacing[0], spacing[1]))
    })?;
    Ok(PlusFan { geometry, width, height })
}

impl PlusFan {
    /// Checks the fan's angular span `ThetaStopDeg - ThetaStartDeg` against `span` (rad,
    /// `probe.span`), within [`crate::fan::FAN_SPAN_TOLERANCE`].
    ///
    /// # Errors
    /// A message naming `ThetaStartDeg`/`ThetaStopDeg`.
    pub fn check_span(&self, span: f64) -> Result<(), String> {
        let g = &self.geometry;
        if (g.span() - span).abs() > crate::fan::FAN_SPAN_TOLERANCE {
            return Err(format!(
                "ThetaStopDeg - ThetaStartDeg = {} deg but probe.span = {} deg: the scan lines are spread over probe.span, so they must agree; set probe.span = {:.6} (rad)",
                g.theta_stop_deg - g.theta_start_deg,
                span.to_degrees(),
                g.span()
            ));
        }
        Ok(())
    }

    /// Checks a frame's size against `OutputImageSizePixel`.
    ///
    /// # Errors
    /// A message naming `OutputImageSizePixel`.
    pub fn check_size(&self, width: usize, height: usize) -> Result<(), String> {
        if (width, height) == (self.width, self.height) {
            Ok(())
        } else {
            Err(format!(
                "fan image of {width}x{height} pixels but OutputImageSizePixel is {} {}",
                self.width, self.height
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xml(attrs: &str) -> String {
        format!(
            "<PlusConfiguration version=\"2.1\"><DataCollection StartupDelaySec=\"1\">\
             <Device Id=\"VideoDevice\" Type=\"SavedDataSource\"><OutputChannels>\
             <OutputChannel Id=\"VideoStream\"><RfProcessing>\
             <ScanConversion {attrs} />\
             </RfProcessing></OutputChannel></OutputChannels></Device></DataCollection></PlusConfiguration>"
        )
    }

    const GOOD: &str = "TransducerName=\"C5-2\" TransducerGeometry=\"CURVILINEAR\" RadiusStartMm=\"50\" \
        RadiusStopMm=\"150\" ThetaStartDeg=\"-24\" ThetaStopDeg=\"24\" OutputImageSizePixel=\"640 480\" \
        OutputImageSpacingMmPerPixel=\"0.3 0.3\" TransducerCenterPixel=\"320 16.666666666666664\"";

    #[test]
    fn a_good_element_gives_the_apex_through_plus_conventions() {
        let f = parse(&xml(GOOD), "t.xml").unwrap();
        assert_eq!((f.width, f.height), (640, 480));
        let g = f.geometry;
        assert_eq!(g.apex[0], 319.5);
        assert!((g.apex[1] + 150.0).abs() < 1e-9, "{g:?}");
        assert_eq!((g.radius_start_mm, g.radius_stop_mm), (50.0, 150.0));
        assert!(f.check_span(48f64.to_radians()).is_ok());
        assert!(f.check_span(60f64.to_radians()).unwrap_err().contains("ThetaStopDeg - ThetaStartDeg"));
        assert!(f.check_size(640, 480).is_ok());
        assert!(f.check_size(640, 481).unwrap_err().contains("OutputImageSizePixel"));
    }

    #[test]
    fn a_bad_element_is_refused_naming_the_key() {
        let cases = [
            (GOOD.replace(" RadiusStopMm=\"150\"", ""), "RadiusStopMm: missing"),
            (GOOD.replace("CURVILINEAR", "LINEAR"), "TransducerGeometry: \"LINEAR\""),
            (GOOD.replace("\"-24\"", "\"minus24\""), "ThetaStartDeg: \"minus24\": minus24 is not a number"),
            (
                GOOD.replace("\"0.3 0.3\"", "\"0.3 NaN\""),
                "OutputImageSpacingMmPerPixel: \"0.3 NaN\": NaN is not finite",
            ),
            (
                GOOD.replace("\"0.3 0.3\"", "\"-0.3 0.3\""),
                "OutputImageSpacingMmPerPixel: -0.3 0.3: both must be positive",
            ),
            (GOOD.replace("\"150\"", "\"40\""), "RadiusStopMm: 40 mm: must be larger"),
            (GOOD.replace("\"640 480\"", "\"640\""), "OutputImageSizePixel: \"640\": expected 2 numbers"),
            (GOOD.replace("\"640 480\"", "\"640.5 480\""), "OutputImageSizePixel: 640.5 480"),
            (GOOD.replace("\"320 16.666666666666664\"", "\"900 16\""), "TransducerCenterPixel: 900 16"),
            (
                GOOD.replace("\"0.3 0.3\"", "\"0.0003 0.0003\""),
                "OutputImageSpacingMmPerPixel: 0.0003 0.0003 with",
            ),
        ];
        for (attrs, says) in cases {
            let e = parse(&xml(&attrs), "bad.xml").unwrap_err().to_string();
            assert!(e.starts_with("PLUS configuration bad.xml: "), "{e}");
            assert!(e.contains(says), "{attrs}: {e}");
        }
        let two = xml(GOOD).replace("</RfProcessing>", &format!("<ScanConversion {GOOD} /></RfProcessing>"));
        let e = parse(&two, "two.xml").unwrap_err().to_string();
        assert!(e.contains("ScanConversion: 2 ScanConversion elements"), "{e}");
        let e = parse("<PlusConfiguration/>", "none.xml").unwrap_err().to_string();
        assert!(e.contains("ScanConversion: no ScanConversion element"), "{e}");
        let e = parse("<PlusConfiguration>", "cut.xml").unwrap_err().to_string();
        assert!(e.contains("not well-formed XML"), "{e}");
    }
}
