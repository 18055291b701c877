//! metric (being written)
