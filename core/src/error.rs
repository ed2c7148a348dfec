//! The crate's error type: small, `Copy`, payload-free. The edges add context.

use core::fmt;

/// The result of a fallible operation of the core: [`Error`] unless said otherwise.
pub type Result<T, E = Error> = core::result::Result<T, E>;

/// Why an operation of the core could not produce a result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[non_exhaustive]
pub enum Error {
    /// The frame has zero rows or zero columns.
    EmptyFrame,
    /// The frame has more columns than [`crate::frame::MAX_COLUMNS`].
    TooManyColumns,
    /// The pixel buffer length is not rows x columns.
    SizeMismatch,
    /// A floating-point pixel is NaN or infinite.
    NonFinitePixel,
    /// The column profile has a non-positive or non-finite peak: nothing to normalise by.
    NoSignal,
    /// A parameter is out of its documented range (see [`crate::config::Params::validate`]).
    InvalidParameter(crate::config::ParamId),
    /// A value that must be finite is not.
    NonFinite,
    /// The surface point set is full.
    SurfaceFull,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::EmptyFrame => f.write_str("frame has no rows or no columns"),
            Error::TooManyColumns => f.write_str("frame has more columns than MAX_COLUMNS"),
            Error::SizeMismatch => f.write_str("pixel buffer length is not rows x columns"),
            Error::NonFinitePixel => f.write_str("frame contains a NaN or infinite pixel"),
            Error::NoSignal => f.write_str("column profile peak is zero or not finite"),
            Error::InvalidParameter(id) => write!(f, "parameter out of range: {}", id.name()),
            Error::NonFinite => f.write_str("value is NaN or infinite"),
            Error::SurfaceFull => f.write_str("surface point set is full"),
        }
    }
}

impl core::error::Error for Error {}
