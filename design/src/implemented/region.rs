//! Region of attraction of the implemented loop.
