//! The fixed-point compiler (being written).
