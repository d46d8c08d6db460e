//! Shared helpers of the integration tests: proptest configuration and oracles.

#![allow(missing_docs)]
