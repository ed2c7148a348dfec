//! estimator (being written).
