//! The verify stage: fixed-point firmware against the floating-point reference in closed loop.
//! Not built yet (issue 5).
