//! The integration and property tests of firsthit.
