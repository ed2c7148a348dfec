//! Why a message was rejected, and the counters a receiver keeps per reason.

use core::fmt;

/// Why an OpenIGTLink message was rejected.
///
/// Every variant is payload-free so it can be counted (see [`Stats`]); [`Error::name`] is a
/// stable identifier for logs and test vectors. [`Error::loses_framing`] says whether the
/// byte stream can still be trusted after this error (see `docs/openigtlink.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Error {
    /// Header `VERSION` is neither 1 (OpenIGTLink 1 and 2) nor 2 (OpenIGTLink 3).
    UnsupportedHeaderVersion,
    /// Header `TYPE` is empty, holds a byte outside printable ASCII, or has non-NUL bytes
    /// after its terminating NUL.
    BadTypeName,
    /// Header `BODY_SIZE` exceeds [`crate::Limits::max_body`]; nothing was allocated or read.
    BodyTooLarge,
    /// The stream or slice ended before the header or the announced body was complete.
    Truncated,
    /// A body slice longer than the header's `BODY_SIZE` was handed to the decoder.
    BodySizeMismatch,
    /// Header `CRC` is non-zero and differs from the CRC-64 of the body.
    BadCrc,
    /// Version-2 header: the body is shorter than the 12-byte extended header, or the extended
    /// header announces a size below 12 or beyond the body.
    BadExtendedHeader,
    /// Version-2 header: metadata header + metadata sizes do not fit in the body after the
    /// extended header.
    BadMetadataSize,
    /// The metadata block does not parse (index count or entry sizes overrun it, bad text).
    BadMetadata,
    /// Message `TYPE` is not `IMAGE`. Not fatal: the body is read, discarded and counted.
    UnknownMessageType,
    /// `IMAGE` content is shorter than the 72-byte image header.
    ImageHeaderTruncated,
    /// Image header version is neither 1 nor 2.
    UnsupportedImageHeaderVersion,
    /// Number of components is not 1 (RGB or vector images are not B-mode frames).
    UnsupportedComponents,
    /// Scalar type is defined by OpenIGTLink (int8 2, int16 4, int32 6, uint32 7, float64 11)
    /// but not accepted here: only uint8 (3), uint16 (5) and float32 (10) are.
    UnsupportedScalarType,
    /// Scalar type is not one OpenIGTLink defines.
    UnknownScalarType,
    /// Pixel endianness is neither 1 (big) nor 2 (little).
    BadPixelEndianness,
    /// Coordinate system is neither 1 (RAS) nor 2 (LPS).
    BadCoordinateSystem,
    /// Image size is not a 2-D frame: `k != 1`, or `i` or `j` is 0.
    NotA2dFrame,
    /// Sub-volume offset + size exceeds the image size on some axis.
    SubVolumeOutOfBounds,
    /// A consistent sub-volume that is not the whole frame (partial updates are not accepted).
    PartialSubVolume,
    /// Pixel bytes after the image header differ from `i * j * bytes_per_scalar`.
    PixelSizeMismatch,
}

impl Error {
    /// Number of variants; the length of [`Stats`]' per-reason table.
    pub const COUNT: usize = 21;

    /// Every variant, in declaration order (index = [`Error::index`]).
    pub const ALL: [Error; Error::COUNT] = [
        Error::UnsupportedHeaderVersion,
        Error::BadTypeName,
        Error::BodyTooLarge,
        Error::Truncated,
        Error::BodySizeMismatch,
        Error::BadCrc,
        Error::BadExtendedHeader,
        Error::BadMetadataSize,
        Error::BadMetadata,
        Error::UnknownMessageType,
        Error::ImageHeaderTruncated,
        Error::UnsupportedImageHeaderVersion,
        Error::UnsupportedComponents,
        Error::UnsupportedScalarType,
        Error::UnknownScalarType,
        Error::BadPixelEndianness,
        Error::BadCoordinateSystem,
        Error::NotA2dFrame,
        Error::SubVolumeOutOfBounds,
        Error::PartialSubVolume,
        Error::PixelSizeMismatch,
    ];

    /// Position in [`Error::ALL`].
    #[must_use]
    pub fn index(self) -> usize {
        self as usize
    }

    /// Stable name, equal to the variant's identifier.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Error::UnsupportedHeaderVersion => "UnsupportedHeaderVersion",
            Error::BadTypeName => "BadTypeName",
            Error::BodyTooLarge => "BodyTooLarge",
            Error::Truncated => "Truncated",
            Error::BodySizeMismatch => "BodySizeMismatch",
            Error::BadCrc => "BadCrc",
            Error::BadExtendedHeader => "BadExtendedHeader",
            Error::BadMetadataSize => "BadMetadataSize",
            Error::BadMetadata => "BadMetadata",
            Error::UnknownMessageType => "UnknownMessageType",
            Error::ImageHeaderTruncated => "ImageHeaderTruncated",
            Error::UnsupportedImageHeaderVersion => "UnsupportedImageHeaderVersion",
            Error::UnsupportedComponents => "UnsupportedComponents",
            Error::UnsupportedScalarType => "UnsupportedScalarType",
            Error::UnknownScalarType => "UnknownScalarType",
            Error::BadPixelEndianness => "BadPixelEndianness",
            Error::BadCoordinateSystem => "BadCoordinateSystem",
            Error::NotA2dFrame => "NotA2dFrame",
            Error::SubVolumeOutOfBounds => "SubVolumeOutOfBounds",
            Error::PartialSubVolume => "PartialSubVolume",
            Error::PixelSizeMismatch => "PixelSizeMismatch",
        }
    }

    /// Looks a variant up by [`Error::name`].
    #[must_use]
    pub fn from_name(name: &str) -> Option<Error> {
        Error::ALL.into_iter().find(|e| e.name() == name)
    }

    /// True when the 58-byte header itself cannot be trusted (or its body cannot be read in
    /// full), so there is no framing left to find the next message: the receiver drops the
    /// connection and reconnects. False for body-level errors after a sane header, where the
    /// whole body has been consumed and the next message starts right after it.
    #[must_use]
    pub fn loses_framing(self) -> bool {
        matches!(
            self,
            Error::UnsupportedHeaderVersion | Error::BadTypeName | Error::BodyTooLarge | Error::Truncated
        )
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = match self {
            Error::UnsupportedHeaderVersion => "header version is not 1 or 2",
            Error::BadTypeName => "message type name is not NUL-padded printable ASCII",
            Error::BodyTooLarge => "body size exceeds the configured limit",
            Error::Truncated => "message truncated",
            Error::BodySizeMismatch => "body longer than the header's body size",
            Error::BadCrc => "CRC-64 of the body does not match the header",
            Error::BadExtendedHeader => "extended header size is invalid",
            Error::BadMetadataSize => "metadata sizes do not fit in the body",
            Error::BadMetadata => "metadata block does not parse",
            Error::UnknownMessageType => "message type is not IMAGE",
            Error::ImageHeaderTruncated => "IMAGE content shorter than its 72-byte header",
            Error::UnsupportedImageHeaderVersion => "image header version is not 1 or 2",
            Error::UnsupportedComponents => "image has more than one component",
            Error::UnsupportedScalarType => "scalar type is not uint8, uint16 or float32",
            Error::UnknownScalarType => "scalar type is not defined by OpenIGTLink",
            Error::BadPixelEndianness => "pixel endianness is not 1 (big) or 2 (little)",
            Error::BadCoordinateSystem => "coordinate system is not 1 (RAS) or 2 (LPS)",
            Error::NotA2dFrame => "image size is not a 2-D frame (k = 1, i and j > 0)",
            Error::SubVolumeOutOfBounds => "sub-volume exceeds the image",
            Error::PartialSubVolume => "sub-volume is not the whole frame",
            Error::PixelSizeMismatch => "pixel byte count does not match the image size",
        };
        write!(f, "{text} ({})", self.name())
    }
}

impl std::error::Error for Error {}

/// Counters a receiver keeps: frames, rejections by [`Error`] reason, connection events.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Stats {
    /// Frames decoded and handed on.
    pub frames: u64,
    /// Frames handed on that the consumer had not taken before the queue overflowed (the
    /// oldest is dropped).
    pub dropped_frames: u64,
    /// Bytes read from the wire, headers included.
    pub bytes: u64,
    /// Successful TCP connections, the first included.
    pub connects: u64,
    /// Successful TCP connections after the first (re-established after a loss).
    pub reconnects: u64,
    /// Failed connection attempts.
    pub connect_failures: u64,
    /// Connections ended by the peer (EOF at a message boundary), an I/O error, an idle
    /// timeout, or a framing error.
    pub disconnects: u64,
    /// Connections dropped because no byte arrived within the idle timeout.
    pub idle_timeouts: u64,
    /// I/O errors other than timeouts.
    pub io_errors: u64,
    rejected: [u64; Error::COUNT],
}

impl Stats {
    /// Counts one rejected message.
    pub fn record(&mut self, reason: Error) {
        if let Some(slot) = self.rejected.get_mut(reason.index()) {
            *slot = slot.saturating_add(1);
        }
    }

    /// Messages rejected for `reason`.
    #[must_use]
    pub fn rejected(&self, reason: Error) -> u64 {
        self.rejected.get(reason.index()).copied().unwrap_or(0)
    }

    /// Messages rejected for any reason.
    #[must_use]
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// `(reason, count)` for every reason with a non-zero count.
    pub fn rejected_by_reason(&self) -> impl Iterator<Item = (Error, u64)> + '_ {
        Error::ALL.into_iter().zip(self.rejected.iter().copied()).filter(|&(_, n)| n > 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_lists_every_variant_at_its_index_with_a_unique_name() {
        for (i, e) in Error::ALL.into_iter().enumerate() {
            assert_eq!(e.index(), i);
            assert_eq!(Error::from_name(e.name()), Some(e));
            assert!(format!("{e}").contains(e.name()));
        }
    }

    #[test]
    fn stats_count_rejections_by_reason() {
        let mut s = Stats::default();
        s.record(Error::BadCrc);
        s.record(Error::BadCrc);
        s.record(Error::UnknownMessageType);
        assert_eq!(s.rejected(Error::BadCrc), 2);
        assert_eq!(s.rejected(Error::Truncated), 0);
        assert_eq!(s.rejected_total(), 3);
        let listed: Vec<_> = s.rejected_by_reason().collect();
        assert_eq!(listed, vec![(Error::BadCrc, 2), (Error::UnknownMessageType, 1)]);
    }
}
