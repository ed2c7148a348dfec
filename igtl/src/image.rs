//! The `IMAGE` message: 72-byte image header, pixels, and their mapping to a B-mode frame.
//!
//! Image header layout (offsets within the content, big-endian):
//!
//! ```text
//!  0  u16     version      1 (2 accepted)
//!  2  u8      components   1 (scalar)
//!  3  u8      scalar type  2 int8, 3 uint8, 4 int16, 5 uint16, 6 int32, 7 uint32, 10 float32, 11 float64
//!  4  u8      endianness   of the pixels: 1 big, 2 little
//!  5  u8      coordinate   1 RAS, 2 LPS
//!  6  u16x3   size         i, j, k
//! 12  f32x12  matrix       tx ty tz | sx sy sz | nx ny nz (i, j, k axes: direction * spacing)
//!                          | px py pz (world position of the image CENTRE, not the origin)
//! 60  u16x3   sub-volume offset (i, j, k)
//! 66  u16x3   sub-volume size   (i, j, k)
//! 72  pixels, i fastest, then j, then k
//! ```
//!
//! Frame mapping: a B-mode image from PLUS has `i` along the image width (lateral, the `N`
//! scan lines) and `j` along the depth (the `M` axial samples), `k = 1`. Pixels are stored
//! `i` fastest, so the data is `M` rows of `N` pixels: row-major with `rows = size[1]`,
//! `cols = size[0]` (`contactus_core::Layout::RowMajor`).

use crate::crc::crc64;
use crate::error::Error;
use crate::header::{
    self, Body, EXTENDED_HEADER_SIZE, ExtendedHeader, HEADER_SIZE, HEADER_VERSION_1, HEADER_VERSION_2,
    Header, Limits, Timestamp,
};
use crate::header::{array, be_u16};

/// Size of the image header at the start of `IMAGE` content.
pub const IMAGE_HEADER_SIZE: usize = 72;
/// The `TYPE` of an image message.
pub const IMAGE_TYPE: &str = "IMAGE";

/// OpenIGTLink scalar types (image header byte 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ScalarType {
    /// 2
    Int8 = 2,
    /// 3 (accepted)
    Uint8 = 3,
    /// 4
    Int16 = 4,
    /// 5 (accepted)
    Uint16 = 5,
    /// 6
    Int32 = 6,
    /// 7
    Uint32 = 7,
    /// 10 (accepted)
    Float32 = 10,
    /// 11
    Float64 = 11,
}

impl ScalarType {
    /// From the wire byte; `None` for a value OpenIGTLink does not define.
    #[must_use]
    pub fn from_u8(v: u8) -> Option<Self> {
        Some(match v {
            2 => Self::Int8,
            3 => Self::Uint8,
            4 => Self::Int16,
            5 => Self::Uint16,
            6 => Self::Int32,
            7 => Self::Uint32,
            10 => Self::Float32,
            11 => Self::Float64,
            _ => return None,
        })
    }

    /// Bytes per scalar.
    #[must_use]
    pub fn size(self) -> usize {
        match self {
            Self::Int8 | Self::Uint8 => 1,
            Self::Int16 | Self::Uint16 => 2,
            Self::Int32 | Self::Uint32 | Self::Float32 => 4,
            Self::Float64 => 8,
        }
    }

    /// True for the types a [`Frame`] can hold: uint8, uint16, float32.
    #[must_use]
    pub fn is_supported(self) -> bool {
        matches!(self, Self::Uint8 | Self::Uint16 | Self::Float32)
    }
}

/// Byte order of the pixel data (image header byte 4). Header fields are always big-endian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Endianness {
    /// 1
    Big = 1,
    /// 2
    Little = 2,
}

/// World coordinate system (image header byte 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Coordinate {
    /// 1: right, anterior, superior.
    Ras = 1,
    /// 2: left, posterior, superior.
    Lps = 2,
}

/// The 72-byte image header, fields as on the wire (validated by [`decode_frame`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageHeader {
    /// Image header version (1).
    pub version: u16,
    /// Components per pixel (1).
    pub components: u8,
    /// [`ScalarType`] as a byte.
    pub scalar_type: u8,
    /// [`Endianness`] as a byte.
    pub endianness: u8,
    /// [`Coordinate`] as a byte.
    pub coordinate: u8,
    /// Image size `(i, j, k)` in pixels.
    pub size: [u16; 3],
    /// `tx ty tz sx sy sz nx ny nz px py pz`: columns of direction * spacing for the `i`, `j`,
    /// `k` axes (world units per pixel, normally mm), then the world position of the image
    /// centre (the point at ijk `((size - 1) / 2)`).
    pub matrix: [f32; 12],
    /// Sub-volume offset `(i, j, k)`.
    pub subvolume_offset: [u16; 3],
    /// Sub-volume size `(i, j, k)`.
    pub subvolume_size: [u16; 3],
}

impl ImageHeader {
    /// A full 2-D frame of `cols` (i, scan lines) by `rows` (j, samples), `k = 1`, with
    /// `spacing = (lateral, axial)` on the identity directions, centred as pyigtl centres an
    /// image whose ijk-to-world matrix has its origin at 0: centre = `((cols - 1) / 2 *
    /// spacing.0, (rows - 1) / 2 * spacing.1, 0)`. Coordinate LPS (pyigtl's default).
    #[must_use]
    pub fn frame_2d(
        cols: u16,
        rows: u16,
        scalar: ScalarType,
        endianness: Endianness,
        spacing: (f32, f32),
    ) -> Self {
        let centre_i = (f64::from(cols) - 1.0) / 2.0 * f64::from(spacing.0);
        let centre_j = (f64::from(rows) - 1.0) / 2.0 * f64::from(spacing.1);
        Self {
            version: 1,
            components: 1,
            scalar_type: scalar as u8,
            endianness: endianness as u8,
            coordinate: Coordinate::Lps as u8,
            size: [cols, rows, 1],
            matrix: [
                spacing.0,
                0.0,
                0.0,
                0.0,
                spacing.1,
                0.0,
                0.0,
                0.0,
                1.0,
                centre_i as f32,
                centre_j as f32,
                0.0,
            ],
            subvolume_offset: [0, 0, 0],
            subvolume_size: [cols, rows, 1],
        }
    }

    /// Reads the first 72 bytes of `content` without validating the values.
    ///
    /// # Errors
    /// [`Error::ImageHeaderTruncated`] if `content` is shorter than 72 bytes.
    pub fn parse(content: &[u8]) -> Result<Self, Error> {
        let b = content.get(..IMAGE_HEADER_SIZE).ok_or(Error::ImageHeaderTruncated)?;
        let t = Error::ImageHeaderTruncated;
        let u16x3 = |at: usize| -> Result<[u16; 3], Error> {
            Ok([be_u16(b, at).ok_or(t)?, be_u16(b, at + 2).ok_or(t)?, be_u16(b, at + 4).ok_or(t)?])
        };
        let mut matrix = [0f32; 12];
        for (n, m) in matrix.iter_mut().enumerate() {
            *m = f32::from_be_bytes(array(b, 12 + 4 * n).ok_or(t)?);
        }
        let byte = |at: usize| b.get(at).copied().ok_or(t);
        Ok(Self {
            version: be_u16(b, 0).ok_or(t)?,
            components: byte(2)?,
            scalar_type: byte(3)?,
            endianness: byte(4)?,
            coordinate: byte(5)?,
            size: u16x3(6)?,
            matrix,
            subvolume_offset: u16x3(60)?,
            subvolume_size: u16x3(66)?,
        })
    }

    /// The 72 wire bytes.
    #[must_use]
    pub fn to_bytes(&self) -> [u8; IMAGE_HEADER_SIZE] {
        let mut v = Vec::with_capacity(IMAGE_HEADER_SIZE);
        v.extend_from_slice(&self.version.to_be_bytes());
        v.extend_from_slice(&[self.components, self.scalar_type, self.endianness, self.coordinate]);
        for s in self.size {
            v.extend_from_slice(&s.to_be_bytes());
        }
        for m in self.matrix {
            v.extend_from_slice(&m.to_be_bytes());
        }
        for s in self.subvolume_offset.iter().chain(&self.subvolume_size) {
            v.extend_from_slice(&s.to_be_bytes());
        }
        let mut out = [0u8; IMAGE_HEADER_SIZE];
        out.copy_from_slice(&v);
        out
    }

    /// Pixel spacing along `i`, `j`, `k`: the lengths of the three matrix columns.
    #[must_use]
    pub fn spacing(&self) -> [f32; 3] {
        let m = &self.matrix;
        let norm = |a: f32, b: f32, c: f32| (a * a + b * b + c * c).sqrt();
        [norm(m[0], m[1], m[2]), norm(m[3], m[4], m[5]), norm(m[6], m[7], m[8])]
    }

    /// World position of the image centre `(px, py, pz)`.
    #[must_use]
    pub fn centre(&self) -> [f32; 3] {
        [self.matrix[9], self.matrix[10], self.matrix[11]]
    }

    /// World position of the first pixel's centre (ijk `(0, 0, 0)`): the centre minus
    /// `(size - 1) / 2` steps along each axis (`t`, `s`, `n` are direction x spacing).
    #[must_use]
    pub fn origin(&self) -> [f64; 3] {
        let [tx, ty, tz, sx, sy, sz, nx, ny, nz, px, py, pz] = self.matrix.map(f64::from);
        let [hi, hj, hk] = self.size.map(|n| (f64::from(n) - 1.0) / 2.0);
        [px - hi * tx - hj * sx - hk * nx, py - hi * ty - hj * sy - hk * ny, pz - hi * tz - hj * sz - hk * nz]
    }

    /// The in-plane spacing `[i, j]` (mm per pixel along a row and down a column) when the
    /// sender filled it: every matrix entry finite, both spacings positive, and not the
    /// placeholder many senders leave (identity directions with unit spacing, as pyigtl and
    /// a default `igtl::ImageMessage` write).
    ///
    /// # Errors
    /// Why the header's spacing is not physical.
    pub fn physical_spacing(&self) -> Result<[f64; 2], SpacingIgnored> {
        if self.matrix.iter().any(|v| !v.is_finite()) {
            return Err(SpacingIgnored::NonFinite);
        }
        let s = self.spacing();
        if !(s[0] > 0.0 && s[1] > 0.0) {
            return Err(SpacingIgnored::NotPositive);
        }
        const IDENTITY: [f32; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        if self.matrix[..9] == IDENTITY {
            return Err(SpacingIgnored::Placeholder);
        }
        Ok([f64::from(s[0]), f64::from(s[1])])
    }
}

/// Why [`ImageHeader::physical_spacing`] does not use the header's spacing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpacingIgnored {
    /// A matrix entry is NaN or infinite.
    NonFinite,
    /// An in-plane spacing is zero.
    NotPositive,
    /// Identity directions with unit spacing: what a sender writes when it knows no spacing.
    Placeholder,
}

impl core::fmt::Display for SpacingIgnored {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::NonFinite => "its matrix is not finite",
            Self::NotPositive => "a spacing is zero",
            Self::Placeholder => "identity directions with unit spacing (a placeholder)",
        })
    }
}

/// Decoded pixels in host byte order.
#[derive(Debug, Clone, PartialEq)]
pub enum Pixels {
    /// Scalar type 3.
    U8(Vec<u8>),
    /// Scalar type 5.
    U16(Vec<u16>),
    /// Scalar type 10.
    F32(Vec<f32>),
}

impl Pixels {
    /// Number of pixels.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Pixels::U8(v) => v.len(),
            Pixels::U16(v) => v.len(),
            Pixels::F32(v) => v.len(),
        }
    }

    /// True when there are no pixels.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The OpenIGTLink scalar type of these pixels.
    #[must_use]
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            Pixels::U8(_) => ScalarType::Uint8,
            Pixels::U16(_) => ScalarType::Uint16,
            Pixels::F32(_) => ScalarType::Float32,
        }
    }

    /// The pixel bytes in `endianness`.
    #[must_use]
    pub fn to_bytes(&self, endianness: Endianness) -> Vec<u8> {
        let big = endianness == Endianness::Big;
        match self {
            Pixels::U8(v) => v.clone(),
            Pixels::U16(v) => {
                v.iter().flat_map(|p| if big { p.to_be_bytes() } else { p.to_le_bytes() }).collect()
            }
            Pixels::F32(v) => {
                v.iter().flat_map(|p| if big { p.to_be_bytes() } else { p.to_le_bytes() }).collect()
            }
        }
    }

    fn decode(scalar: ScalarType, big: bool, data: &[u8]) -> Result<Self, Error> {
        Ok(match scalar {
            ScalarType::Uint8 => Pixels::U8(data.to_vec()),
            ScalarType::Uint16 => Pixels::U16(
                data.chunks_exact(2)
                    .map(|c| {
                        let b = [c.first().copied().unwrap_or(0), c.get(1).copied().unwrap_or(0)];
                        if big { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) }
                    })
                    .collect(),
            ),
            ScalarType::Float32 => Pixels::F32(
                data.chunks_exact(4)
                    .map(|c| {
                        let b: [u8; 4] = c.try_into().unwrap_or([0; 4]);
                        if big { f32::from_be_bytes(b) } else { f32::from_le_bytes(b) }
                    })
                    .collect(),
            ),
            _ => return Err(Error::UnsupportedScalarType),
        })
    }
}

/// A decoded B-mode frame: `rows` axial samples (image `j`) by `cols` scan lines (image `i`),
/// row-major (`pixels[r * cols + c]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Header `DEVICE_NAME`.
    pub device_name: String,
    /// Header `TIMESTAMP` as sent (zero when the sender put none).
    pub timestamp: Timestamp,
    /// Header version the frame arrived with (1 or 2).
    pub header_version: u16,
    /// Extended header (header version 2 only).
    pub extended: Option<ExtendedHeader>,
    /// Metadata block (metadata header + keys and values), empty for version 1; parse with
    /// [`Frame::metadata`].
    pub metadata_raw: Vec<u8>,
    /// The image header as received.
    pub image: ImageHeader,
    /// `M`: axial samples = image `j` size.
    pub rows: usize,
    /// `N`: scan lines = image `i` size.
    pub cols: usize,
    /// `rows * cols` pixels, row-major.
    pub pixels: Pixels,
}

/// Metadata keys read as the pixel spacing, compared without case: senders that stream
/// fixed-size frames put the real spacing there and leave the image header's matrix at a
/// default.
pub const SPACING_KEYS: [&str; 3] = ["Spacing", "ImageSpacing", "PixelSpacing"];

/// Where [`Frame::spacing`] took the spacing from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SpacingSource {
    /// A metadata entry (its key as sent).
    Metadata(String),
    /// The image header's matrix (the column norms).
    ImageHeader,
}

/// Parses a spacing value: two or three finite, positive numbers (mm) separated by spaces,
/// commas or semicolons; a missing third is `k`.
fn parse_spacing(v: &str, k: f64) -> Option<[f64; 3]> {
    let nums: Vec<f64> = v
        .split(|c: char| c.is_whitespace() || c == ',' || c == ';')
        .filter(|s| !s.is_empty())
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()
        .ok()?;
    let s = match nums.as_slice() {
        [i, j] => [*i, *j, k],
        [i, j, kk] => [*i, *j, *kk],
        _ => return None,
    };
    s.iter().all(|x| x.is_finite() && *x > 0.0).then_some(s)
}

impl Frame {
    /// Pixel spacing `(i, j, k)` in mm (i: along a row, across scan lines; j: down a column)
    /// and where it came from: a metadata entry named in [`SPACING_KEYS`] with two or three
    /// positive numbers when there is one (a two-number value keeps the header's `k`), else the
    /// image header's matrix. A metadata block that does not parse or an unreadable value
    /// falls back to the header.
    #[must_use]
    pub fn spacing(&self) -> ([f64; 3], SpacingSource) {
        let h = self.image.spacing();
        let header = [f64::from(h[0]), f64::from(h[1]), f64::from(h[2])];
        for (k, v) in self.metadata().unwrap_or_default() {
            if SPACING_KEYS.iter().any(|s| s.eq_ignore_ascii_case(&k))
                && let Some(n) = parse_spacing(&v, header[2])
            {
                return (n, SpacingSource::Metadata(k));
            }
        }
        (header, SpacingSource::ImageHeader)
    }

    /// Parsed metadata `(key, value)` pairs (empty for version 1).
    ///
    /// # Errors
    /// [`Error::BadMetadata`] if the block does not parse.
    pub fn metadata(&self) -> Result<Vec<(String, String)>, Error> {
        let mh = self.extended.map_or(0, |e| e.metadata_header_size);
        header::parse_metadata(&self.metadata_raw, mh)
    }
}

/// Validates the image header of `content` and decodes it as a 2-D frame's header.
fn check_image_header(content: &[u8]) -> Result<(ImageHeader, ScalarType, bool), Error> {
    let ih = ImageHeader::parse(content)?;
    if ih.version != 1 && ih.version != 2 {
        return Err(Error::UnsupportedImageHeaderVersion);
    }
    if ih.components != 1 {
        return Err(Error::UnsupportedComponents);
    }
    let scalar = ScalarType::from_u8(ih.scalar_type).ok_or(Error::UnknownScalarType)?;
    if !scalar.is_supported() {
        return Err(Error::UnsupportedScalarType);
    }
    let big = match ih.endianness {
        1 => true,
        2 => false,
        _ => return Err(Error::BadPixelEndianness),
    };
    if ih.coordinate != Coordinate::Ras as u8 && ih.coordinate != Coordinate::Lps as u8 {
        return Err(Error::BadCoordinateSystem);
    }
    let [i, j, k] = ih.size;
    if i == 0 || j == 0 || k != 1 {
        return Err(Error::NotA2dFrame);
    }
    for axis in 0..3 {
        let off = u32::from(ih.subvolume_offset.get(axis).copied().unwrap_or(0));
        let len = u32::from(ih.subvolume_size.get(axis).copied().unwrap_or(0));
        if off + len > u32::from(ih.size.get(axis).copied().unwrap_or(0)) {
            return Err(Error::SubVolumeOutOfBounds);
        }
    }
    if ih.subvolume_offset != [0, 0, 0] || ih.subvolume_size != ih.size {
        return Err(Error::PartialSubVolume);
    }
    Ok((ih, scalar, big))
}

/// Decodes an `IMAGE` message from its header and body (exactly `header.body_size` bytes).
///
/// # Errors
/// [`Error::UnknownMessageType`] for any other `TYPE`; the errors of [`header::split_body`];
/// then image header checks in this order: [`Error::ImageHeaderTruncated`],
/// [`Error::UnsupportedImageHeaderVersion`], [`Error::UnsupportedComponents`],
/// [`Error::UnknownScalarType`], [`Error::UnsupportedScalarType`],
/// [`Error::BadPixelEndianness`], [`Error::BadCoordinateSystem`], [`Error::NotA2dFrame`],
/// [`Error::SubVolumeOutOfBounds`], [`Error::PartialSubVolume`], [`Error::PixelSizeMismatch`].
pub fn decode_frame(header: &Header, body: &[u8]) -> Result<Frame, Error> {
    if header.type_str() != IMAGE_TYPE {
        return Err(Error::UnknownMessageType);
    }
    let Body { extended, content, metadata } = header::split_body(header, body)?;
    let (image, scalar, big) = check_image_header(content)?;
    let cols = usize::from(image.size[0]);
    let rows = usize::from(image.size[1]);
    let data = content.get(IMAGE_HEADER_SIZE..).ok_or(Error::ImageHeaderTruncated)?;
    if data.len() != rows * cols * scalar.size() {
        return Err(Error::PixelSizeMismatch);
    }
    let pixels = Pixels::decode(scalar, big, data)?;
    Ok(Frame {
        device_name: header.device_name(),
        timestamp: header.timestamp,
        header_version: header.version,
        extended,
        metadata_raw: metadata.to_vec(),
        image,
        rows,
        cols,
        pixels,
    })
}

/// Decodes one whole message at the start of `bytes`; returns the frame and the number of
/// bytes the message occupied.
///
/// # Errors
/// [`Error::Truncated`] if `bytes` ends before the message does; otherwise as
/// [`Header::parse`] and [`decode_frame`].
pub fn decode_message(bytes: &[u8], limits: &Limits) -> Result<(Frame, usize), Error> {
    let head: &[u8; HEADER_SIZE] =
        bytes.get(..HEADER_SIZE).and_then(|h| h.try_into().ok()).ok_or(Error::Truncated)?;
    let header = Header::parse(head, limits)?;
    let body_len = usize::try_from(header.body_size).map_err(|_| Error::BodyTooLarge)?;
    let end = HEADER_SIZE.checked_add(body_len).ok_or(Error::BodyTooLarge)?;
    let body = bytes.get(HEADER_SIZE..end).ok_or(Error::Truncated)?;
    Ok((decode_frame(&header, body)?, end))
}

/// Whether the encoder writes the CRC-64 of the body or 0 ("not computed").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CrcMode {
    /// Write the CRC-64 of the body (what pyigtl and the reference library do).
    #[default]
    Compute,
    /// Write 0, as many senders do.
    Zero,
}

/// Why an image could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// Device name longer than 20 bytes or containing NUL.
    DeviceNameTooLong,
    /// Header version is not 1 or 2.
    UnsupportedHeaderVersion,
    /// Number of pixels differs from the image header's sub-volume size product.
    PixelCountMismatch,
    /// Pixel type differs from the image header's scalar type.
    ScalarTypeMismatch,
    /// Endianness byte of the image header is not 1 or 2.
    BadPixelEndianness,
    /// Metadata sizes overflow their fields.
    MetadataTooLarge,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        core::fmt::Debug::fmt(self, f)
    }
}

impl std::error::Error for EncodeError {}

/// Everything needed to encode an `IMAGE` message besides the pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageMessageSpec<'a> {
    /// 1 (no extended header) or 2 (extended header, metadata block).
    pub header_version: u16,
    /// At most 20 bytes.
    pub device_name: &'a str,
    /// Header timestamp.
    pub timestamp: Timestamp,
    /// Version 2 only: the extended header's message id.
    pub message_id: u32,
    /// Version 2 only: metadata entries (an empty list is still written as a 2-byte count, as
    /// pyigtl does). Ignored for version 1.
    pub metadata: &'a [(&'a str, &'a str)],
    /// CRC written in the header.
    pub crc: CrcMode,
    /// The image header; its scalar type and endianness decide how `pixels` are written.
    pub image: ImageHeader,
}

/// Encodes an `IMAGE` message (header + body).
///
/// # Errors
/// See [`EncodeError`].
pub fn encode_image(spec: &ImageMessageSpec<'_>, pixels: &Pixels) -> Result<Vec<u8>, EncodeError> {
    if spec.header_version != HEADER_VERSION_1 && spec.header_version != HEADER_VERSION_2 {
        return Err(EncodeError::UnsupportedHeaderVersion);
    }
    let device_name = header::name_field(spec.device_name).ok_or(EncodeError::DeviceNameTooLong)?;
    if pixels.scalar_type() as u8 != spec.image.scalar_type {
        return Err(EncodeError::ScalarTypeMismatch);
    }
    let endianness = match spec.image.endianness {
        1 => Endianness::Big,
        2 => Endianness::Little,
        _ => return Err(EncodeError::BadPixelEndianness),
    };
    let count: usize = spec.image.subvolume_size.iter().map(|&s| usize::from(s)).product();
    if count * usize::from(spec.image.components) != pixels.len() {
        return Err(EncodeError::PixelCountMismatch);
    }
    let mut body = Vec::with_capacity(EXTENDED_HEADER_SIZE + IMAGE_HEADER_SIZE + pixels.len() * 4);
    let mut metadata = Vec::new();
    if spec.header_version == HEADER_VERSION_2 {
        let (block, mh) = header::encode_metadata(spec.metadata).ok_or(EncodeError::MetadataTooLarge)?;
        let ext = ExtendedHeader {
            extended_header_size: EXTENDED_HEADER_SIZE as u16,
            metadata_header_size: mh,
            metadata_size: u32::try_from(block.len() - usize::from(mh))
                .map_err(|_| EncodeError::MetadataTooLarge)?,
            message_id: spec.message_id,
        };
        body.extend_from_slice(&ext.to_bytes());
        metadata = block;
    }
    body.extend_from_slice(&spec.image.to_bytes());
    body.extend_from_slice(&pixels.to_bytes(endianness));
    body.extend_from_slice(&metadata);
    let header = Header {
        version: spec.header_version,
        type_name: header::name_field(IMAGE_TYPE).unwrap_or([0; 12]),
        device_name,
        timestamp: spec.timestamp,
        body_size: body.len() as u64,
        crc: match spec.crc {
            CrcMode::Compute => crc64(&body),
            CrcMode::Zero => 0,
        },
    };
    let mut out = Vec::with_capacity(HEADER_SIZE + body.len());
    out.extend_from_slice(&header.to_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

/// Encodes an arbitrary message with `type_name` and `body` (version 1 header, CRC computed).
/// For tests and simulators that need non-`IMAGE` traffic.
///
/// # Errors
/// [`EncodeError::DeviceNameTooLong`] if a name does not fit its field.
pub fn encode_raw(
    type_name: &str,
    device_name: &str,
    timestamp: Timestamp,
    body: &[u8],
) -> Result<Vec<u8>, EncodeError> {
    let header = Header {
        version: HEADER_VERSION_1,
        type_name: header::name_field(type_name).ok_or(EncodeError::DeviceNameTooLong)?,
        device_name: header::name_field(device_name).ok_or(EncodeError::DeviceNameTooLong)?,
        timestamp,
        body_size: body.len() as u64,
        crc: crc64(body),
    };
    let mut out = header.to_bytes().to_vec();
    out.extend_from_slice(body);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(image: ImageHeader, version: u16) -> ImageMessageSpec<'static> {
        ImageMessageSpec {
            header_version: version,
            device_name: "Probe",
            timestamp: Timestamp { seconds: 1_700_000_000, fraction: 0x8000_0000 },
            message_id: 3,
            metadata: &[],
            crc: CrcMode::Compute,
            image,
        }
    }

    #[test]
    fn encoded_frames_decode_to_the_same_pixels_in_every_type_endianness_and_version() {
        let (cols, rows) = (5usize, 3usize);
        let sets = [
            Pixels::U8((0..15).collect()),
            Pixels::U16((0..15).map(|v| 0x0102 * v + 7).collect()),
            Pixels::F32((0..15).map(|v| v as f32 * -0.5).collect()),
        ];
        for pixels in sets {
            for endianness in [Endianness::Big, Endianness::Little] {
                for version in [1, 2] {
                    let ih = ImageHeader::frame_2d(
                        cols as u16,
                        rows as u16,
                        pixels.scalar_type(),
                        endianness,
                        (0.3, 0.2),
                    );
                    let bytes = encode_image(&spec(ih, version), &pixels).unwrap();
                    let (frame, used) = decode_message(&bytes, &Limits::default()).unwrap();
                    assert_eq!(used, bytes.len());
                    assert_eq!((frame.rows, frame.cols), (rows, cols));
                    assert_eq!(frame.pixels, pixels);
                    assert_eq!(frame.image, ih);
                    assert_eq!(frame.header_version, version);
                }
            }
        }
    }

    #[test]
    fn physical_spacing_refuses_placeholders_and_the_origin_is_the_first_pixel() {
        let unit = ImageHeader::frame_2d(8, 4, ScalarType::Uint8, Endianness::Little, (1.0, 1.0));
        assert_eq!(unit.physical_spacing(), Err(SpacingIgnored::Placeholder));
        let h = ImageHeader::frame_2d(640, 480, ScalarType::Uint8, Endianness::Little, (0.25, 0.125));
        assert_eq!(h.physical_spacing(), Ok([0.25, 0.125]));
        assert_eq!(h.origin(), [0.0, 0.0, 0.0]);
        let mut moved = h;
        moved.matrix[9] += 10.0;
        assert_eq!(moved.origin(), [10.0, 0.0, 0.0]);
        let mut bad = h;
        bad.matrix[4] = f32::NAN;
        assert_eq!(bad.physical_spacing(), Err(SpacingIgnored::NonFinite));
        bad.matrix[4] = 0.0;
        assert_eq!(bad.physical_spacing(), Err(SpacingIgnored::NotPositive));
    }

    #[test]
    fn spacing_comes_from_metadata_when_a_sender_puts_it_there_else_from_the_header() {
        let ih = ImageHeader::frame_2d(4, 2, ScalarType::Uint8, Endianness::Little, (0.3, 0.2));
        let decode = |version: u16, md: &[(&str, &str)]| {
            let bytes = encode_image(
                &ImageMessageSpec { metadata: md, ..spec(ih, version) },
                &Pixels::U8(vec![1; 8]),
            )
            .unwrap();
            decode_message(&bytes, &Limits::default()).unwrap().0.spacing()
        };
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        // Header only (version 1, or version 2 without a spacing key).
        for (v, md) in [(1, &[][..]), (2, &[("Probe", "C5-2")][..])] {
            let (s, src) = decode(v, md);
            assert!(close(s, [0.3, 0.2, 1.0]), "{s:?}");
            assert_eq!(src, SpacingSource::ImageHeader);
        }
        // Metadata wins, any of the keys, any case, two or three numbers.
        let (s, src) = decode(2, &[("Probe", "C5-2"), ("imagespacing", "0.25 0.125")]);
        assert!(close(s, [0.25, 0.125, 1.0]), "{s:?}");
        assert_eq!(src, SpacingSource::Metadata("imagespacing".into()));
        let (s, _) = decode(2, &[("Spacing", "0.5,0.4,2")]);
        assert!(close(s, [0.5, 0.4, 2.0]), "{s:?}");
        // Unreadable values fall back to the header.
        for bad in ["0.5", "a b", "0.5 -1", "0.5 0.4 1 1", "nan 1", ""] {
            let (s, src) = decode(2, &[("PixelSpacing", bad)]);
            assert!(close(s, [0.3, 0.2, 1.0]) && src == SpacingSource::ImageHeader, "{bad}: {s:?}");
        }
    }

    #[test]
    fn a_128_by_512_uint8_frame_is_65608_body_bytes_and_65666_on_the_wire() {
        let ih = ImageHeader::frame_2d(128, 512, ScalarType::Uint8, Endianness::Little, (1.0, 1.0));
        let bytes = encode_image(&spec(ih, 1), &Pixels::U8(vec![0; 128 * 512])).unwrap();
        assert_eq!(bytes.len(), 65_666);
        assert_eq!(u64::from_be_bytes(bytes[42..50].try_into().unwrap()), 65_608);
    }

    #[test]
    fn image_header_problems_are_named() {
        let ih = ImageHeader::frame_2d(4, 2, ScalarType::Uint8, Endianness::Little, (1.0, 1.0));
        let good =
            encode_image(&ImageMessageSpec { crc: CrcMode::Zero, ..spec(ih, 1) }, &Pixels::U8(vec![1; 8]))
                .unwrap();
        let cases: [(usize, u8, Error); 9] = [
            (58 + 1, 9, Error::UnsupportedImageHeaderVersion),
            (58 + 2, 3, Error::UnsupportedComponents),
            (58 + 3, 4, Error::UnsupportedScalarType),
            (58 + 3, 99, Error::UnknownScalarType),
            (58 + 4, 0, Error::BadPixelEndianness),
            (58 + 5, 7, Error::BadCoordinateSystem),
            (58 + 11, 2, Error::NotA2dFrame),
            (58 + 61, 1, Error::SubVolumeOutOfBounds),
            (58 + 67, 1, Error::PartialSubVolume),
        ];
        for (at, value, expected) in cases {
            let mut bad = good.clone();
            bad[at] = value;
            assert_eq!(
                decode_message(&bad, &Limits::default()).map(|_| ()),
                Err(expected),
                "byte {at} = {value}"
            );
        }
        let mut short = good.clone();
        short.pop();
        short[49] -= 1; // body size one less: pixel bytes no longer match 4 x 2
        assert_eq!(decode_message(&short, &Limits::default()).map(|_| ()), Err(Error::PixelSizeMismatch));
        let other = encode_raw("STATUS", "Probe", Timestamp::ZERO, &[0; 30]).unwrap();
        assert_eq!(decode_message(&other, &Limits::default()).map(|_| ()), Err(Error::UnknownMessageType));
    }

    #[test]
    fn encoder_refuses_inconsistent_input() {
        let ih = ImageHeader::frame_2d(4, 2, ScalarType::Uint8, Endianness::Little, (1.0, 1.0));
        assert_eq!(encode_image(&spec(ih, 1), &Pixels::U8(vec![0; 7])), Err(EncodeError::PixelCountMismatch));
        assert_eq!(
            encode_image(&spec(ih, 1), &Pixels::U16(vec![0; 8])),
            Err(EncodeError::ScalarTypeMismatch)
        );
        assert_eq!(
            encode_image(&spec(ih, 3), &Pixels::U8(vec![0; 8])),
            Err(EncodeError::UnsupportedHeaderVersion)
        );
        let long = ImageMessageSpec { device_name: "a device name that is too long", ..spec(ih, 1) };
        assert_eq!(encode_image(&long, &Pixels::U8(vec![0; 8])), Err(EncodeError::DeviceNameTooLong));
    }
}
