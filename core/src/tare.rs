//! tare (being written).
