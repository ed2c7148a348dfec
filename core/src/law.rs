//! law (being written).
