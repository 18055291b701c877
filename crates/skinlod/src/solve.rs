//! solve (being written)
