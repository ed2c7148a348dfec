//! Frame-shape guard: the first frame's shape (rows x columns) is the stream's, and frames of
//! another shape are refused.
//!
//! The contact threshold `mu_c` (a column sum, P2) and the column-to-angle map (L5: `N`
//! columns over `Psi_p`) hold for one frame shape only. A scanner whose depth or line density
//! is changed mid-run sends frames of another shape; processing them would compare their
//! column sums against a threshold calibrated for the first shape. [`ShapeGuard`] locks the
//! shape of the first frame it sees, refuses every other shape with a [`ShapeRefused`]
//! naming both, and reports when frames of the locked shape arrive again
//! ([`ShapeCheck::Recovered`]), so that an edge can log the change and the return once each.

/// A frame's shape: `rows` axial samples (`M`) by `cols` scan lines (`N`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct FrameShape {
    /// Axial samples `M`.
    pub rows: usize,
    /// Scan lines `N`.
    pub cols: usize,
}

/// An accepted frame, and what it changed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeCheck {
    /// The first frame: its shape is now locked.
    Locked,
    /// A frame of the locked shape, after frames of the same shape.
    Accepted,
    /// A frame of the locked shape after one or more refused frames: the stream is back.
    Recovered,
}

/// A frame refused for its shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShapeRefused {
    /// The locked shape (the first frame's).
    pub locked: FrameShape,
    /// The refused frame's shape.
    pub found: FrameShape,
}

impl core::fmt::Display for ShapeRefused {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "frame size changed from {}x{} to {}x{} (rows x columns)",
            self.locked.rows, self.locked.cols, self.found.rows, self.found.cols
        )
    }
}

impl core::error::Error for ShapeRefused {}

/// Locks the first frame's shape and refuses the others (module docs). `Copy`, no allocation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ShapeGuard {
    locked: Option<FrameShape>,
    refusing: bool,
}

impl ShapeGuard {
    /// A guard that has seen no frame yet.
    #[must_use]
    pub const fn new() -> Self {
        Self { locked: None, refusing: false }
    }

    /// The locked shape (`None` before the first frame).
    #[must_use]
    pub fn locked(&self) -> Option<FrameShape> {
        self.locked
    }

    /// True while the last frame checked was refused.
    #[must_use]
    pub fn refusing(&self) -> bool {
        self.refusing
    }

    /// Checks one frame of `rows x cols`: the first locks its shape; later ones must have it.
    ///
    /// # Errors
    /// [`ShapeRefused`] for a frame of another shape than the first.
    pub fn check(&mut self, rows: usize, cols: usize) -> Result<ShapeCheck, ShapeRefused> {
        let found = FrameShape { rows, cols };
        let Some(locked) = self.locked else {
            self.locked = Some(found);
            return Ok(ShapeCheck::Locked);
        };
        if found != locked {
            self.refusing = true;
            return Err(ShapeRefused { locked, found });
        }
        if core::mem::take(&mut self.refusing) { Ok(ShapeCheck::Recovered) } else { Ok(ShapeCheck::Accepted) }
    }
}
