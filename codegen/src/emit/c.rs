//! A compiled module as C99 (in progress).
