//! Bin-clearing episodes (in progress).
