//! quadric (being written)
