//! End-to-end tests of the s2es binaries live in tests/.
