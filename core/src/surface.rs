//! surface (being written).
