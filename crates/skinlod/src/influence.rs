//! influence (being written)
