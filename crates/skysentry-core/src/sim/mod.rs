//! Software-in-the-loop simulator of seed 001 (issue 4).
